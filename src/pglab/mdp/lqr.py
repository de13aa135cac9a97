"""Linear-quadratic control with a linear Gaussian policy: the continuous-action ground truth.

Dynamics x_{t+1} = A x_t + B u_t, x_0 ~ N(0, Sigma_0), policy u_t ~ N(-K x_t, sigma^2 I)
(lecture §9.2's Gaussian policy with mu(x) = -K x), reward r_t = -(x^T Q x + u^T R u).
Over a horizon T with discount gamma the second moments propagate exactly,

    S_{t+1} = (A - BK) S_t (A - BK)^T + sigma^2 B B^T,   S_0 = Sigma_0,
    J(K) = -sum_t gamma^t [ tr((Q + K^T R K) S_t) + sigma^2 tr R ],

so J and (by autograd) grad J are exact.  For sigma = 0, gamma = 1, T = infinity
Fazel et al. (2018, Lemma 1) give the closed form of the cost C(K) = -J(K):

    grad C(K) = 2 E_K Sigma_K,   E_K = (R + B^T P_K B) K - B^T P_K A,
    P_K = Q + K^T R K + (A - BK)^T P_K (A - BK),   Sigma_K = sum_t E[x_t x_t^T],

which :func:`fazel_gradient` implements as an independent check.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch


@dataclass(frozen=True)
class LQR:
    """A discrete-time LQR task; shapes A [n, n], B [n, m], Q [n, n], R [m, m], Sigma0 [n, n]."""

    A: torch.Tensor
    B: torch.Tensor
    Q: torch.Tensor
    R: torch.Tensor
    Sigma0: torch.Tensor
    sigma: float = 0.0
    gamma: float = 1.0
    horizon: int = 50
    name: str = "lqr"

    def __post_init__(self) -> None:
        n, n_controls = self.B.shape
        for name, matrix, shape in (
            ("A", self.A, (n, n)),
            ("Q", self.Q, (n, n)),
            ("R", self.R, (n_controls, n_controls)),
            ("Sigma0", self.Sigma0, (n, n)),
        ):
            if matrix.shape != shape:
                raise ValueError(f"LQR: {name} must have shape {shape}, got {tuple(matrix.shape)}")
        if self.sigma < 0 or not 0 < self.gamma <= 1 or self.horizon < 1:
            raise ValueError(
                f"LQR: need sigma >= 0, 0 < gamma <= 1, horizon >= 1; got {self.sigma}, {self.gamma}, {self.horizon}"
            )

    @property
    def n(self) -> int:
        return self.B.shape[0]

    @property
    def m(self) -> int:
        return self.B.shape[1]

    @property
    def n_features(self) -> int:
        """d = m n: theta = vec K (row-major), as the estimators see it."""
        return self.m * self.n

    def gain(self, theta: torch.Tensor) -> torch.Tensor:
        """K [*G, m, n] from theta [*G, m n]."""
        return theta.reshape(*theta.shape[:-1], self.m, self.n)

    def grad(self, theta: torch.Tensor) -> torch.Tensor:
        """The exact grad J at theta = vec K, as a [m n] vector."""
        return grad_J(self, self.gain(theta.to(torch.float64))).reshape(-1)


def J(lqr: LQR, K: torch.Tensor) -> torch.Tensor:
    """Exact expected discounted return of u ~ N(-K x, sigma^2 I) over the horizon (differentiable in K)."""
    if K.shape != (lqr.m, lqr.n):
        raise ValueError(f"K must have shape [{lqr.m}, {lqr.n}], got {tuple(K.shape)}")
    closed = lqr.A - lqr.B @ K
    step_cost = lqr.Q + K.T @ lqr.R @ K
    noise = lqr.sigma**2 * lqr.B @ lqr.B.T
    S = lqr.Sigma0
    total = torch.zeros((), dtype=K.dtype)
    for t in range(lqr.horizon):
        total = total + lqr.gamma**t * (torch.trace(step_cost @ S) + lqr.sigma**2 * torch.trace(lqr.R))
        S = closed @ S @ closed.T + noise
    return -total


def grad_J(lqr: LQR, K: torch.Tensor) -> torch.Tensor:
    """grad_K J by autograd through the exact moment recursion."""
    K = K.detach().clone().requires_grad_(True)
    (g,) = torch.autograd.grad(J(lqr, K), K)
    return g


def _lyapunov(M: torch.Tensor, W: torch.Tensor) -> torch.Tensor:
    """X = W + M X M^T, by the vectorised solve (I - M (x) M) vec X = vec W (small n only)."""
    n = M.shape[0]
    solution = torch.linalg.solve(torch.eye(n * n, dtype=M.dtype) - torch.kron(M, M), W.reshape(-1))
    return solution.reshape(n, n)


def fazel_gradient(lqr: LQR, K: torch.Tensor) -> torch.Tensor:
    """grad of the infinite-horizon cost C(K) = 2 E_K Sigma_K (Fazel et al. 2018); needs rho(A - BK) < 1."""
    closed = lqr.A - lqr.B @ K
    if torch.linalg.eigvals(closed).abs().max() >= 1:
        raise ValueError("fazel_gradient: K does not stabilise A - BK (spectral radius >= 1)")
    P = _lyapunov(closed.T, lqr.Q + K.T @ lqr.R @ K)
    Sigma = _lyapunov(closed, lqr.Sigma0)
    E_K = (lqr.R + lqr.B.T @ P @ lqr.B) @ K - lqr.B.T @ P @ lqr.A
    return 2 * E_K @ Sigma


def random_lqr(n: int = 3, m: int = 2, seed: int = 0, **kwargs) -> LQR:
    """A seeded LQR whose A has spectral radius 0.9 (so K = 0 is stabilising)."""
    g = torch.Generator().manual_seed(seed)
    A = torch.randn(n, n, generator=g, dtype=torch.float64)
    A = 0.9 * A / torch.linalg.eigvals(A).abs().max()
    B = torch.randn(n, m, generator=g, dtype=torch.float64)
    return LQR(
        A=A,
        B=B,
        Q=torch.eye(n, dtype=torch.float64),
        R=0.5 * torch.eye(m, dtype=torch.float64),
        Sigma0=torch.eye(n, dtype=torch.float64),
        **kwargs,
    )
