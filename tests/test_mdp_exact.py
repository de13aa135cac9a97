"""The exact core (lecture §9.3): Theorem 9.1 == autograd == central differences; published numbers."""

import math

import pytest
import torch

from pglab.mdp import (
    J,
    aliased_gridworld,
    compatible_critic_weights,
    compatible_gradient,
    garnet,
    grad_autograd,
    grad_central_differences,
    grad_pgt,
    natural_gradient,
    score,
    short_corridor,
    solve,
)
from pglab.mdp.tabular import TabularMDP

MDPS = {
    "short_corridor_T50": lambda: short_corridor(horizon=50),
    "short_corridor_inf": lambda: short_corridor(horizon=None),
    "aliased_gridworld": lambda: aliased_gridworld(horizon=20),
    "aliased_gridworld_inf_discounted": lambda: __import__("dataclasses").replace(
        aliased_gridworld(horizon=None), gamma=0.9
    ),
    "garnet": lambda: garnet(n_states=12, n_actions=3, branching=3, n_features=5, gamma=0.9, horizon=25, seed=3),
    "garnet_inf": lambda: garnet(n_states=12, n_actions=3, n_features=5, gamma=0.9, horizon=None, seed=4),
}


@pytest.mark.parametrize("name", MDPS)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_pgt_equals_autograd_equals_central_differences(name, seed):
    mdp = MDPS[name]()
    theta = torch.randn(mdp.n_features, generator=torch.Generator().manual_seed(seed), dtype=torch.float64)
    g_pgt = grad_pgt(mdp, theta)
    g_auto = grad_autograd(mdp, theta)
    g_fd = grad_central_differences(mdp, theta, delta=1e-5)
    assert torch.allclose(g_pgt, g_auto, atol=1e-8, rtol=0)
    # Central differences carry O(delta^2) truncation and O(eps/delta) rounding error: ~1e-9 here.
    assert torch.allclose(g_pgt, g_fd, atol=1e-6 * max(1.0, float(g_pgt.abs().max())), rtol=0)
    assert float(g_pgt.norm()) > 0


def _corridor_value(p: float) -> float:
    return float(J(short_corridor(), torch.tensor([math.log(p / (1 - p)), 0.0], dtype=torch.float64)))


def test_short_corridor_published_numbers():
    # Sutton & Barto Example 13.1: v(p) = (2p - 4) / (p (1 - p)).
    for p in (0.1, 0.3, 0.5, 0.9):
        assert _corridor_value(p) == pytest.approx((2 * p - 4) / (p * (1 - p)), rel=1e-12)
    from pglab.studies.gradient import short_corridor_exact

    ex = short_corridor_exact()
    assert ex["best_p"] == pytest.approx(2 - math.sqrt(2), abs=1e-6)
    assert ex["v_star"] == pytest.approx(-11.657, abs=5e-4)
    assert ex["eps_greedy_right"] == pytest.approx(-44.21, abs=5e-3)
    assert ex["eps_greedy_left"] == pytest.approx(-82.11, abs=5e-3)


def test_finite_horizon_converges_to_stationary():
    theta = torch.tensor([0.3, -0.2], dtype=torch.float64)
    inf = J(short_corridor(horizon=None), theta)
    assert abs(float(J(short_corridor(horizon=400), theta) - inf)) < 1e-6
    assert float(J(short_corridor(horizon=5), theta)) > float(inf)  # a cut episode pays fewer -1 steps


def test_aliasing_is_real():
    mdp = aliased_gridworld()
    assert mdp.aliased_groups() == [[1, 3]]
    pi = solve(mdp, torch.randn(16, dtype=torch.float64)).pi
    assert torch.equal(pi[1], pi[3])


def test_score_matches_autograd_of_log_pi():
    mdp = garnet(n_states=6, n_actions=3, n_features=4, seed=1)
    theta = torch.randn(4, dtype=torch.float64, requires_grad=True)
    psi = score(mdp.phi, theta.detach())
    for s in range(3):
        for a in range(3):
            logp = torch.log_softmax(mdp.phi[s] @ theta, -1)[a]
            (g,) = torch.autograd.grad(logp, theta)
            assert torch.allclose(g, psi[s, a], atol=1e-12)


def compatible_fit_by_least_squares(mdp, theta, weighting="visitation"):
    """Theorem 9.2's critic fitted directly: argmin_w sum_t,s,a rho(t, s, a) (Q_t(s, a) - psi(s, a)^T w)^2.

    A computation apart from the library's Fisher route (F^+ grad J with einsums): the compatible features
    psi = grad log pi by autograd of the log-softmax (not ``score``), the rows of the weighted design
    sqrt(rho) psi solved by SVD least squares (``torch.linalg.lstsq``, gelsd: the minimum-norm solution,
    as ``pinv`` gives). rho(t, s, a) = w_t(s) pi(a|s), the discounted visitation of Theorem 9.1, or 1 for
    every (t, s, a) with ``weighting="uniform"`` (the wrong weighting, to show the check can fail).
    Returns (w, the gradient the fitted critic gives: sum_t,s,a w_t(s) pi(a|s) psi(s, a) psi(s, a)^T w).
    """
    theta = theta.detach()
    sol = solve(mdp, theta)
    psi = torch.autograd.functional.jacobian(lambda th: torch.log_softmax(mdp.phi @ th, -1), theta)  # [S, A, d]
    T = sol.Q.shape[0]
    rho = sol.w[:, :, None] * sol.pi[None] if weighting == "visitation" else torch.ones_like(sol.Q)
    keep = rho > 0
    rows = torch.sqrt(rho[keep])[:, None] * psi.expand(T, -1, -1, -1)[keep]
    targets = torch.sqrt(rho[keep]) * sol.Q[keep]
    w = torch.linalg.lstsq(rows, targets[:, None], driver="gelsd").solution[:, 0]
    visitation = sol.w[:, :, None] * sol.pi[None]  # [T, S, A]
    return w, torch.einsum("tsa,sad,sa->d", visitation, psi, psi @ w)


@pytest.mark.parametrize(
    "name", ["short_corridor_T50", "aliased_gridworld", "garnet", "garnet_inf", "aliased_gridworld_inf_discounted"]
)
def test_theorem_9_2_by_least_squares_on_the_exact_q(name):
    """The compatible critic fitted by weighted least squares on the exact Q^pi gives grad J exactly (Theorem 9.2).

    The gradient is compared with autograd's (the derivative of the exact J, not Theorem 9.1's sum), and the
    weights with the library's ``compatible_critic_weights`` and ``natural_gradient`` (F^+ grad J): three
    computations that share only the exact solution of the MDP.
    """
    mdp = MDPS[name]()
    theta = torch.randn(mdp.n_features, generator=torch.Generator().manual_seed(7), dtype=torch.float64)
    w, gradient = compatible_fit_by_least_squares(mdp, theta)
    exact = grad_autograd(mdp, theta)
    scale = exact.norm()
    assert torch.allclose(gradient, exact, atol=1e-8 * scale, rtol=1e-8)  # Theorem 9.2
    assert torch.allclose(w, compatible_critic_weights(mdp, theta), atol=1e-7 * w.norm(), rtol=1e-7)
    assert torch.allclose(w, natural_gradient(mdp, theta), atol=1e-7 * w.norm(), rtol=1e-7)
    assert torch.allclose(compatible_gradient(mdp, theta), exact, atol=1e-8 * scale, rtol=1e-8)
    # the visitation weighting is what makes it exact: the same fit with equal weights misses grad J
    _, unweighted = compatible_fit_by_least_squares(mdp, theta, weighting="uniform")
    assert (unweighted - exact).norm() > 0.1 * scale  # measured: 0.69 to 2.5 of |grad J| on these MDPs


def test_bad_mdp_arrays_are_rejected_with_a_message():
    P = torch.ones(2, 1, 2, dtype=torch.float64)  # rows sum to 2
    with pytest.raises(ValueError, match="probability distribution"):
        TabularMDP(P, torch.zeros(2, 1), torch.tensor([1.0, 0.0]), torch.tensor([False, True]), torch.zeros(2, 1, 1))


def test_episodes_cannot_start_in_a_terminal_state():
    P = torch.zeros(2, 1, 2, dtype=torch.float64)
    P[:, 0, 1] = 1
    with pytest.raises(ValueError, match="rho0 puts mass on a terminal state"):
        TabularMDP(P, torch.ones(2, 1), torch.tensor([0.5, 0.5]), torch.tensor([False, True]), torch.zeros(2, 1, 1))


def test_the_blockwise_pseudo_inverse_is_the_pseudo_inverse():
    """pinv_psd on a PSD matrix whose blocks interleave, each of rank |A| - 1 as a state's Fisher block is (the
    score sums to zero over actions), with one block left zero (a state never visited): the pseudo-inverse built
    from each block's known eigenvectors and eigenvalues, as torch's pinv of the whole matrix gives it."""
    from pglab.mdp.exact import pinv_psd

    generator = torch.Generator().manual_seed(11)
    size, block = 24, 4
    order = torch.randperm(size, generator=generator)  # block k holds the indices order[4k : 4k + 4]
    matrix = torch.zeros(size, size, dtype=torch.float64)
    known = torch.zeros(size, size, dtype=torch.float64)
    for start in range(0, size - block, block):
        vectors, _ = torch.linalg.qr(torch.randn(block, block, generator=generator, dtype=torch.float64))
        values = torch.tensor([0.5, 1.0, 3.0, 0.0], dtype=torch.float64) * (1 + start)
        inverted = torch.tensor([1 / v if v else 0.0 for v in values.tolist()], dtype=torch.float64)
        index = order[start : start + block].unsqueeze(1), order[start : start + block].unsqueeze(0)
        matrix[index] = vectors @ torch.diag(values) @ vectors.T
        known[index] = vectors @ torch.diag(inverted) @ vectors.T
    inverse = pinv_psd(matrix)
    assert torch.allclose(inverse, known, atol=1e-12, rtol=1e-10)
    assert torch.allclose(torch.linalg.pinv(matrix, hermitian=True), known, atol=1e-12, rtol=1e-10)
    assert inverse[order[-block:]].abs().max() == 0.0


def test_the_natural_gradient_of_a_one_hot_policy_is_its_compatible_fit():
    """Frozen Lake's one-hot (s, a) features make F block diagonal (one block per state): the blockwise F^+ grad J
    is the compatible critic fitted by weighted least squares on the exact Q (Theorem 9.2)."""
    from pglab.mdp import library

    mdp = library.MDPS["frozen_lake_4x4"]()
    theta = torch.randn(mdp.n_features, generator=torch.Generator().manual_seed(7), dtype=torch.float64)
    w, _ = compatible_fit_by_least_squares(mdp, theta)
    natural = natural_gradient(mdp, theta)
    assert torch.allclose(w, natural, atol=1e-7 * w.norm(), rtol=1e-7)
