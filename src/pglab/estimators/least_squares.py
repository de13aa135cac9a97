"""Weighted least squares for the critics and baselines, cross-fitted over two folds of episodes.

Cross-fitting (§9.4 baseline, Theorem 9.2 critics): episode n of a batch is in
fold n mod 2 and is scored with the weights fitted on the *other* fold, so a
critic or baseline never depends on the episode it is applied to.  Pure tensor
math (no TorchRL), shared by :mod:`~pglab.estimators.score_function` and
:mod:`~pglab.estimators.actor_critic`.
"""

from __future__ import annotations

import torch

# Relative cut-off of the pseudo-inverse.  Features reach the regressions in
# float32 (rounding ~6e-8), so directions that are exactly null in exact
# arithmetic (psi sums to zero under pi; aliased encodings are collinear) leave
# singular values of ~4e-15 of the largest: at float64's default cut-off
# (p * eps ~ 4e-15 here) the pseudo-inverse would invert that rounding noise.
# 1e-12 drops it with a margin of ~250x.  The price: a regression whose real
# condition number exceeds 1e12 loses its weakest directions (e.g. an LQR gain
# that destabilises the system, states ~1e5; its estimates are noise anyway).
PINV_RTOL = 1e-12


def fold_solve(A: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Per-(k, fold) solutions of A w = b (pseudo-inverse: features may be collinear)."""
    return (torch.linalg.pinv(A, rtol=PINV_RTOL) @ b.unsqueeze(-1)).squeeze(-1)


def normal_equations(
    X: torch.Tensor, Y: torch.Tensor, target: torch.Tensor, weight: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """A = sum_{n, t} weight X Y^T [k, p, p] and b = sum weight X target [k, p], in float64.

    X, Y [k, n, T, p]; target, weight [k, n, T].  The float32 inputs are widened
    after the weighting, one pass each, rather than copied to float64 first.
    """
    f64 = torch.float64
    X_weighted = (X * weight.unsqueeze(-1).to(X.dtype)).flatten(1, 2).to(f64).transpose(1, 2)  # [k, p, nT]
    A = X_weighted @ Y.flatten(1, 2).to(f64)
    b = (X_weighted @ target.flatten(1, 2).to(f64).unsqueeze(-1)).squeeze(-1)
    return A, b


def cross_fit(X: torch.Tensor, Y: torch.Tensor, target: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    """Weights [k, N, p] for each episode, fitted on the other fold.

    Solves sum_{fold, t} weight X (Y)^T w = sum weight X target per fold: with
    Y = X a weighted least-squares fit, with Y = X - gamma X' the TD(0) fixed point.
    X, Y [k, N, T, p]; target, weight [k, N, T].  Episode n is in fold n mod 2
    (with N = 1 fold 1 is empty and its w is 0: no baseline from no data).
    """
    N = X.shape[1]
    fold_ws = [
        fold_solve(*normal_equations(X[:, fold::2], Y[:, fold::2], target[:, fold::2], weight[:, fold::2]))
        for fold in (0, 1)
    ]
    weights = torch.stack(fold_ws, dim=1)  # [k, 2, p]
    return weights[:, 1 - torch.arange(N) % 2]  # episode in fold f uses the other fold's w


def full_fit(X: torch.Tensor, target: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    """Weighted least squares on all N episodes of each repetition: w [k, p]."""
    return fold_solve(*normal_equations(X, X, target, weight))
