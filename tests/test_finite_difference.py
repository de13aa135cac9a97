"""Finite-difference estimators against exact gradients (lecture §9.2.1, §9.5.1).

Tolerances come from Taylor's theorem on an objective with known bounded
derivatives, not from tuning:

    J(θ) = Σ_i sin θ_i + ½ θᵀ C θ,  C symmetric with zero diagonal,
    ∂_i J = cos θ_i + (Cθ)_i,  ∂²_i J = -sin θ_i,  ∂³_i J = -cos θ_i.
"""

import math

import pytest
import torch

from pglab.estimators.finite_difference import (
    fd_central,
    fd_forward,
    fd_kohl_stone,
    fd_lstsq,
    fd_lstsq_joint,
    normalised_step,
)

D = 5
ROUNDOFF = 1e-12  # > float64 rounding of a difference of J values here (2 * 2.2e-16 * |J|, |J| < 20)


def _problem():
    g = torch.Generator().manual_seed(0)
    C = torch.randn(D, D, generator=g, dtype=torch.float64)
    C = 0.5 * (C + C.T)
    C.fill_diagonal_(0.0)
    theta = torch.randn(D, generator=g, dtype=torch.float64)

    def J(thetas):
        return torch.sin(thetas).sum(1) + 0.5 * torch.einsum("ni,ij,nj->n", thetas, C, thetas)

    grad = torch.cos(theta) + C @ theta
    return J, theta, grad, C


@pytest.mark.parametrize("delta", [1e-1, 1e-2, 1e-3])
def test_forward_error_is_half_delta_times_curvature(delta):
    J, theta, grad, _ = _problem()
    est = fd_forward(J, theta, delta)
    assert est.evaluations == D + 1
    # f(θ+δ) - f(θ) = δ f' + δ²/2 f'' + δ³/6 f'''(ξ): error = δ/2 f''(θ) + O(δ²/6)
    predicted = delta / 2 * (-torch.sin(theta))
    assert torch.all((est.gradient - grad - predicted).abs() <= delta**2 / 6 + ROUNDOFF / delta)


@pytest.mark.parametrize("delta", [1e-1, 1e-2, 1e-3])
def test_central_error_is_order_delta_squared(delta):
    J, theta, grad, _ = _problem()
    est = fd_central(J, theta, delta)
    assert est.evaluations == 2 * D
    # quadratic terms cancel exactly; the sine's error is δ²/6 f'''(ξ), |f'''| <= 1
    assert torch.all((est.gradient - grad).abs() <= delta**2 / 6 + ROUNDOFF / delta)


def test_central_per_coordinate_delta():
    J, theta, grad, _ = _problem()
    delta = torch.tensor([1e-1, 1e-2, 1e-3, 1e-2, 1e-1], dtype=torch.float64)
    est = fd_central(J, theta, delta)
    assert torch.all((est.gradient - grad).abs() <= delta**2 / 6 + ROUNDOFF / delta)


def _residual_bound(delta_theta, C):
    # |r_k| = ½ |Δθ_kᵀ H(ξ_k) Δθ_k| <= ½ ‖Δθ_k‖² ‖H‖₂,  ‖H‖₂ <= max|sin| + ‖C‖₂ <= 1 + ‖C‖₂
    h_norm = 1.0 + torch.linalg.matrix_norm(C, ord=2)
    return 0.5 * h_norm * (delta_theta**2).sum(1)


@pytest.mark.parametrize("delta", [1e-1, 1e-2, 1e-3])
def test_lstsq_error_bounded_by_pseudoinverse_times_residual(delta):
    J, theta, grad, C = _problem()
    gen = torch.Generator().manual_seed(1)
    est = fd_lstsq(J, theta, delta, n_directions=3 * D, generator=gen)
    assert est.evaluations == 3 * D + 1
    dT = est.extras["delta_theta"]
    sigma_min = torch.linalg.svdvals(dT).min()
    bound = torch.linalg.vector_norm(_residual_bound(dT, C)) / sigma_min
    assert torch.linalg.vector_norm(est.gradient - grad) <= bound + 1e-9
    assert torch.allclose(est.value, J(theta[None])[0])


@pytest.mark.parametrize("delta", [1e-1, 1e-2, 1e-3])
def test_lstsq_joint_recovers_value_and_gradient(delta):
    J, theta, grad, C = _problem()
    gen = torch.Generator().manual_seed(2)
    est = fd_lstsq_joint(J, theta, delta, n_directions=3 * D, generator=gen)
    assert est.evaluations == 3 * D
    dT = est.extras["delta_theta"]
    M = torch.cat([torch.ones(dT.shape[0], 1, dtype=dT.dtype), dT], 1)
    bound = torch.linalg.vector_norm(_residual_bound(dT, C)) / torch.linalg.svdvals(M).min()
    x_err = torch.cat([(est.value - J(theta[None])[0]).reshape(1), est.gradient - grad])
    assert torch.linalg.vector_norm(x_err) <= bound + 1e-9


def test_lstsq_exact_on_linear_objective():
    g_true = torch.tensor([1.0, -2.0, 0.5], dtype=torch.float64)
    J = lambda th: th @ g_true + 3.0  # noqa: E731  (a one-line J)
    theta = torch.zeros(3, dtype=torch.float64)
    gen = torch.Generator().manual_seed(0)
    assert torch.allclose(fd_lstsq(J, theta, 0.1, 4, gen).gradient, g_true, atol=1e-10)
    joint = fd_lstsq_joint(J, theta, 0.1, 4, gen)
    assert torch.allclose(joint.gradient, g_true, atol=1e-10)
    assert abs(float(joint.value) - 3.0) < 1e-10


def test_kohl_stone_hand_computed_example():
    # J = 2θ0 - θ1 - 4(θ2 - 1)² at θ = (1, 1, 1), ε = (0.1, 0.2, 0.5):
    # J_k = 1 + 0.2 z0 - 0.2 z1 - z2²  ->  scores 0.2, 0.6, 0.2, 1.4, -0.2, -0.2
    J = lambda th: 2 * th[:, 0] - th[:, 1] - 4 * (th[:, 2] - 1) ** 2  # noqa: E731  (a one-line J)
    theta = torch.ones(3, dtype=torch.float64)
    eps = torch.tensor([0.1, 0.2, 0.5], dtype=torch.float64)
    signs = torch.tensor([[1, 0, 1], [-1, 1, 0], [0, -1, -1], [1, -1, 0], [-1, 0, 1], [0, 1, -1]], dtype=torch.float64)
    est = fd_kohl_stone(J, theta, eps, signs=signs)
    ex = est.extras
    assert torch.allclose(ex["scores"], torch.tensor([0.2, 0.6, 0.2, 1.4, -0.2, -0.2], dtype=torch.float64))
    # θ0: avg(+) = (0.2+1.4)/2, avg(-) = (0.6-0.2)/2, avg(0) = 0   -> A0 = 0.8 - 0.2
    # θ1: avg(+) = (0.6-0.2)/2, avg(-) = (0.2+1.4)/2, avg(0) = 0   -> A1 = 0.2 - 0.8
    # θ2: avg(+) = 0, avg(-) = 0, avg(0) = (0.6+1.4)/2 is best    -> A2 = 0
    assert torch.allclose(ex["avg_plus"], torch.tensor([0.8, 0.2, 0.0], dtype=torch.float64))
    assert torch.allclose(ex["avg_minus"], torch.tensor([0.2, 0.8, 0.0], dtype=torch.float64))
    assert torch.allclose(ex["avg_zero"], torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64))
    A = torch.tensor([0.6, -0.6, 0.0], dtype=torch.float64)
    assert torch.allclose(ex["A"], A)
    assert torch.allclose(est.gradient, A / (2 * eps))
    assert est.evaluations == 6
    # θ ← θ + η A/‖A‖ with η = 2: (1 + √2, 1 - √2, 1); in ε-units: θ + 2 ε ⊙ A/‖A‖
    r2 = math.sqrt(2.0)
    step = normalised_step(theta, ex["A"], eta=2.0)
    assert torch.allclose(step, torch.tensor([1 + r2, 1 - r2, 1.0], dtype=torch.float64))
    step_eps = normalised_step(theta, ex["A"], eta=2.0, scale=eps)
    assert torch.allclose(step_eps, torch.tensor([1 + 0.2 / r2, 1 - 0.4 / r2, 1.0], dtype=torch.float64))


def test_kohl_stone_converges_on_linear_objective():
    # J = gᵀθ: A_i - 2 ε_i g_i = Σ_{j≠i} ε_j g_j (m_j⁺ - m_j⁻), m_j^± the mean of z_j over the
    # policies with z_i = ±1; z_j ∈ {-1,0,1} uniform has variance 2/3, so this error has
    # std σ_i = sqrt(Σ_{j≠i} ε_j² g_j² · 2/3 · (1/n_i⁺ + 1/n_i⁻)).  We allow 5σ_i.
    d, t = 6, 6000
    g_true = torch.tensor([1.0, -2.0, 0.5, 3.0, -0.25, 1.5], dtype=torch.float64)
    eps = torch.full((d,), 0.1, dtype=torch.float64)
    J = lambda th: th @ g_true  # noqa: E731  (a one-line J)
    est = fd_kohl_stone(J, torch.zeros(d, dtype=torch.float64), eps, t, torch.Generator().manual_seed(3))
    z = est.extras["signs"]
    n_plus, n_minus = (z == 1).sum(0), (z == -1).sum(0)
    w2 = (eps * g_true) ** 2
    sigma = torch.sqrt((w2.sum() - w2) * (2 / 3) * (1 / n_plus + 1 / n_minus))
    assert torch.all((est.extras["A"] - 2 * eps * g_true).abs() <= 5 * sigma)
    assert torch.all((est.gradient - g_true).abs() <= 5 * sigma / (2 * eps))


def test_kohl_stone_empty_group_gives_zero():
    J = lambda th: th.sum(1)  # noqa: E731  (a one-line J)
    signs = torch.tensor([[1, 1], [1, -1], [0, 0]], dtype=torch.float64)  # no -ε for θ0
    est = fd_kohl_stone(J, torch.zeros(2, dtype=torch.float64), 0.1, signs=signs)
    assert est.extras["A"][0] == 0.0
    assert torch.isnan(est.extras["avg_minus"][0])
    assert est.extras["A"][1] > 0


def test_bad_inputs_raise():
    J = lambda th: th.sum(1)  # noqa: E731  (a one-line J)
    theta = torch.zeros(3, dtype=torch.float64)
    with pytest.raises(ValueError, match="delta"):
        fd_central(J, theta, -1.0)
    with pytest.raises(ValueError, match="delta"):
        fd_forward(J, theta, torch.ones(2, dtype=torch.float64))
    with pytest.raises(ValueError, match="n_directions >= d"):
        fd_lstsq(J, theta, 0.1, 2)
    with pytest.raises(ValueError, match="d \\+ 1"):
        fd_lstsq_joint(J, theta, 0.1, 3)
    with pytest.raises(ValueError, match="signs"):
        fd_kohl_stone(J, theta, 0.1, signs=torch.full((4, 3), 2.0))
    with pytest.raises(ValueError, match="theta"):
        fd_central(J, torch.zeros(2, 2, 2), 0.1)  # a batch of points is [K, d], not deeper
    with pytest.raises(ValueError, match="theta"):
        fd_lstsq(J, torch.zeros(2, 3), 0.1, 3)  # only the deterministic methods take a batch
    with pytest.raises(ValueError, match="J must return"):
        fd_central(lambda th: th, theta, 0.1)


def test_a_batch_of_points_gives_each_point_its_own_estimate():
    """fd_forward / fd_central on theta [K, d] equal K separate calls (one call of J for all)."""
    J = lambda th: (th**3).sum(1) + th[:, 0] * th[:, 1]  # noqa: E731  (a one-line J)
    points = torch.tensor([[0.1, -0.2, 0.3], [1.0, 0.5, -1.5]], dtype=torch.float64)
    for method in (fd_forward, fd_central):
        calls = []
        counted = lambda th, calls=calls: (calls.append(th.shape[0]), J(th))[1]  # noqa: E731  (a one-line J)
        batched = method(counted, points, 0.1)
        assert len(calls) == 1
        for k in range(2):
            single = method(J, points[k], 0.1)
            torch.testing.assert_close(batched.gradient[k], single.gradient)
            assert batched.evaluations == single.evaluations
