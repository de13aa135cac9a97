"""Exact quantities of a log-linear policy on a :class:`TabularMDP`: the ground truth.

The policy is pi(a|s; theta) = exp(mu(s, a)) / sum_b exp(mu(s, b)) with
mu(s, a) = phi(s, a)^T theta (lecture §9.2), and its score is

    psi(s, a) = grad_theta log pi(a|s) = phi(s, a) - sum_b pi(b|s) phi(s, b)   (§9.3).

Everything is expressed through *time slices*: weights w_t(s) = gamma^t Pr[s_t = s]
(the probability that the episode is still running in s at step t) and
Q_t(s, a), the value of the remaining T - t steps.  A finite horizon T gives
T slices (backward recursion for Q, forward recursion for the occupancy);
``horizon=None`` gives one slice with the discounted visitation
nu(s) = sum_t gamma^t Pr[s_t = s] and the stationary Q by linear solves.
With these, Theorem 9.1 with its exact constant reads

    grad J(theta) = sum_t sum_s w_t(s) sum_a Q_t(s, a) grad pi(a|s)
                  = sum_t sum_s w_t(s) sum_a pi(a|s) Q_t(s, a) psi(s, a),

and the Fisher matrix (same weighting, so that the compatible critic's
least-squares weights are exactly F^{-1} grad J, Theorem 9.2) is

    F = sum_t sum_s w_t(s) sum_a pi(a|s) psi(s, a) psi(s, a)^T.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from pglab.mdp.tabular import TabularMDP


def policy_probs(phi: torch.Tensor, theta: torch.Tensor) -> torch.Tensor:
    """pi[s, a] = softmax_a(phi[s, a] . theta)  (lecture §9.2, log-linear policy)."""
    return torch.softmax(phi @ theta, dim=-1)


def score(phi: torch.Tensor, theta: torch.Tensor) -> torch.Tensor:
    """psi[s, a] = phi(s, a) - sum_b pi(b|s) phi(s, b)  (lecture §9.3)."""
    pi = policy_probs(phi, theta)
    return phi - (pi[..., None] * phi).sum(-2, keepdim=True)


@dataclass(frozen=True)
class Solution:
    """The exact solution of one policy; time slices as in the module docstring.

    Attributes:
        J: expected return from rho0, a 0-dim tensor.
        pi: [S, A] action probabilities.
        V: [T, S] value of each slice (terminal states 0).
        Q: [T, S, A] action values of each slice.
        w: [T, S] slice weights gamma^t Pr[s_t = s] (non-terminal s only).
    """

    J: torch.Tensor
    pi: torch.Tensor
    V: torch.Tensor
    Q: torch.Tensor
    w: torch.Tensor

    @property
    def nu(self) -> torch.Tensor:
        """Discounted visitation nu(s) = sum_t gamma^t Pr[s_t = s]  (Theorem 9.1)."""
        return self.w.sum(0)


def solve(mdp: TabularMDP, theta: torch.Tensor) -> Solution:
    """J, V, Q and the visitation weights of pi_theta, differentiable in theta."""
    pi = policy_probs(mdp.phi, theta)
    if mdp.horizon is None:
        return _solve_stationary(mdp, pi)
    return _solve_finite(mdp, pi, mdp.horizon)


def _solve_finite(mdp: TabularMDP, pi: torch.Tensor, T: int) -> Solution:
    alive = (~mdp.terminal).to(pi.dtype)
    R = mdp.R
    P_alive = mdp.P * alive  # entering a terminal state ends the episode: no value after it
    V_next = torch.zeros(mdp.n_states, dtype=pi.dtype)
    Q_slices, V_slices = [], []
    for _ in range(T):
        Q_t = R + mdp.gamma * P_alive @ V_next
        V_t = (pi * Q_t).sum(-1) * alive
        Q_slices.append(Q_t)
        V_slices.append(V_t)
        V_next = V_t
    Q = torch.stack(Q_slices[::-1])
    V = torch.stack(V_slices[::-1])
    P_pi = torch.einsum("sa,sax->sx", pi, P_alive)
    state_dist = mdp.rho0 * alive
    slice_weights = []
    for t in range(T):
        slice_weights.append(state_dist * mdp.gamma**t)
        state_dist = state_dist @ P_pi
    weights = torch.stack(slice_weights)
    J = (mdp.rho0 * V[0]).sum()
    return Solution(J=J, pi=pi, V=V, Q=Q, w=weights)


def _solve_stationary(mdp: TabularMDP, pi: torch.Tensor) -> Solution:
    alive = (~mdp.terminal).to(pi.dtype)
    P_alive = mdp.P * alive
    P_pi = torch.einsum("sa,sax->sx", pi, P_alive)
    R_pi = (pi * mdp.R).sum(-1) * alive
    # Terminal rows of P_pi are zeroed so that (I - gamma P_pi) is invertible for
    # proper policies even when gamma = 1.
    P_pi = P_pi * alive[:, None]
    system_matrix = torch.eye(mdp.n_states, dtype=pi.dtype) - mdp.gamma * P_pi
    V = torch.linalg.solve(system_matrix, R_pi)
    Q = mdp.R + mdp.gamma * P_alive @ V
    visitation = torch.linalg.solve(system_matrix.T, mdp.rho0 * alive)
    J = (mdp.rho0 * V).sum()
    return Solution(J=J, pi=pi, V=V[None], Q=Q[None], w=visitation[None])


def J(mdp: TabularMDP, theta: torch.Tensor) -> torch.Tensor:
    """The expected return J(theta) = E[sum_t gamma^t r_t]."""
    return solve(mdp, theta).J


def grad_pgt(mdp: TabularMDP, theta: torch.Tensor) -> torch.Tensor:
    """grad J by the policy-gradient theorem (Theorem 9.1, exact constant).

    grad J = sum_t sum_s w_t(s) sum_a pi(a|s) Q_t(s, a) psi(s, a).
    """
    theta = theta.detach()
    sol = solve(mdp, theta)
    psi = score(mdp.phi, theta)
    return torch.einsum("ts,sa,tsa,sad->d", sol.w, sol.pi, sol.Q, psi)


def grad_autograd(mdp: TabularMDP, theta: torch.Tensor) -> torch.Tensor:
    """grad J by differentiating the exact J (independent of Theorem 9.1)."""
    theta = theta.detach().clone().requires_grad_(True)
    (g,) = torch.autograd.grad(J(mdp, theta), theta)
    return g


def grad_central_differences(mdp: TabularMDP, theta: torch.Tensor, delta: float = 1e-5) -> torch.Tensor:
    """(J(theta + delta e_i) - J(theta - delta e_i)) / 2 delta of the exact J (§9.2.1)."""
    theta = theta.detach()
    eye = torch.eye(theta.numel(), dtype=theta.dtype)
    return torch.stack([(J(mdp, theta + delta * basis) - J(mdp, theta - delta * basis)) / (2 * delta) for basis in eye])


def fisher(mdp: TabularMDP, theta: torch.Tensor) -> torch.Tensor:
    """F = sum_t sum_s w_t(s) sum_a pi(a|s) psi psi^T (weighted like grad J)."""
    theta = theta.detach()
    sol = solve(mdp, theta)
    psi = score(mdp.phi, theta)
    return torch.einsum("ts,sa,sad,sae->de", sol.w, sol.pi, psi, psi)


def pinv_psd(matrix: torch.Tensor) -> torch.Tensor:
    """The pseudo-inverse M^+ of a symmetric positive semi-definite M, block by block.

    A Fisher matrix is block diagonal when no feature is shared between states
    (one-hot (s, a) features: one block per state, |A| x |A|), and the
    pseudo-inverse of a block-diagonal matrix is the block diagonal of its
    blocks' pseudo-inverses.  The blocks are the connected components of M's
    non-zero pattern; each is diagonalised on its own, and an eigenvalue counts
    as zero at or below ``torch.linalg.pinv``'s cutoff for the whole matrix
    (n eps max |lambda|, n its size).  Taxi's 3000 x 3000 Fisher matrix took
    36 s as one matrix and takes milliseconds as its 500 blocks; a matrix with
    one component is the one pinv it always was.
    """
    from scipy.sparse.csgraph import connected_components

    size = matrix.shape[0]
    count, labels = connected_components((matrix != 0).numpy(), directed=False)
    if count == 1:
        return torch.linalg.pinv(matrix, hermitian=True)
    labels_t = torch.from_numpy(labels)
    blocks = [torch.nonzero(labels_t == component).flatten() for component in range(count)]
    spectra = [torch.linalg.eigh(matrix[index][:, index]) for index in blocks]
    largest = max(float(values.abs().max()) for values, _ in spectra)
    cutoff = size * torch.finfo(matrix.dtype).eps * largest
    inverse = torch.zeros_like(matrix)
    for index, (values, vectors) in zip(blocks, spectra, strict=True):
        kept = values.abs() > cutoff
        kept_vectors = vectors[:, kept]
        inverse[index.unsqueeze(1), index.unsqueeze(0)] = (kept_vectors / values[kept]) @ kept_vectors.T
    return inverse


def natural_gradient(mdp: TabularMDP, theta: torch.Tensor) -> torch.Tensor:
    """F^+ grad J (pseudo-inverse: F is singular along directions pi ignores)."""
    return pinv_psd(fisher(mdp, theta)) @ grad_pgt(mdp, theta)


def compatible_critic_weights(mdp: TabularMDP, theta: torch.Tensor) -> torch.Tensor:
    """The w minimising SE(w) = E_pi[(Q^pi(s, a) - psi(s, a)^T w)^2]  (Theorem 9.2).

    The normal equations are F w = E_pi[psi Q^pi] = grad J, so w = F^+ grad J:
    the compatible critic's weights are the natural gradient.
    """
    theta = theta.detach()
    sol = solve(mdp, theta)
    psi = score(mdp.phi, theta)
    b = torch.einsum("ts,sa,tsa,sad->d", sol.w, sol.pi, sol.Q, psi)
    fisher = torch.einsum("ts,sa,sad,sae->de", sol.w, sol.pi, psi, psi)
    return pinv_psd(fisher) @ b


def compatible_gradient(mdp: TabularMDP, theta: torch.Tensor) -> torch.Tensor:
    """E_pi[psi(s, a) Q(s, a; w)] with the compatible least-squares w (Theorem 9.2: = grad J)."""
    critic_weights = compatible_critic_weights(mdp, theta)
    theta = theta.detach()
    sol = solve(mdp, theta)
    psi = score(mdp.phi, theta)
    Q_w = psi @ critic_weights
    return torch.einsum("ts,sa,sa,sad->d", sol.w, sol.pi, Q_w, psi)


def optimal_state_baseline(mdp: TabularMDP, theta: torch.Tensor) -> torch.Tensor:
    """The per-step variance-minimising state baseline (Greensmith, Bartlett & Baxter 2004).

    REINFORCE's term at step t is gamma^t (G_t - b(s_t)) psi_t; ignoring the
    correlations between steps, its second moment is minimised by

        b*(s) = sum_t c_t(s) sum_a pi ||psi||^2 Q_t / sum_t c_t(s) sum_a pi ||psi||^2,

    with c_t(s) = gamma^{2t} Pr[s_t = s] (= w_t(s) gamma^t).  For ``horizon=None``
    the slices are merged and c = nu is used (exact only for gamma = 1).  States
    never visited get 0.  Any state function keeps REINFORCE unbiased; this one is
    a reference point, not the exact minimiser of the whole trajectory's variance.
    """
    theta = theta.detach()
    sol = solve(mdp, theta)
    psi2 = score(mdp.phi, theta).pow(2).sum(-1)
    T = sol.w.shape[0]
    step_weights = (
        sol.w * (mdp.gamma ** torch.arange(T, dtype=sol.w.dtype))[:, None] if mdp.horizon is not None else sol.w
    )
    num = torch.einsum("ts,sa,sa,tsa->s", step_weights, sol.pi, psi2, sol.Q)
    den = torch.einsum("ts,sa,sa->s", step_weights, sol.pi, psi2)
    return torch.where(den > 0, num / den.clamp_min(1e-300), torch.zeros_like(num))
