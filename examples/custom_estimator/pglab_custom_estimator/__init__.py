"""A plugin estimator for pglab: REINFORCE with a constant baseline (lecture §9.4).

    g_hat = (1/N) sum_episodes sum_t gamma^t (G_t - b) grad log pi(a_t|s_t; theta),

b = the mean return-to-go over the steps of the *other* fold of episodes
(episode n is in fold n mod 2): b never depends on the episode it is applied
to, so g_hat stays unbiased (sum_a b grad pi(a|s) = 0), and it needs no
features at all.  With N = 1 the other fold is empty and b = 0 (plain REINFORCE).

Use it by import path (``pglab_custom_estimator:reinforce_constant_baseline``,
this folder on PYTHONPATH) or, once ``pip install``-ed, by the entry-point name
``reinforce_constant_baseline`` (see pyproject.toml).
"""

from __future__ import annotations

import torch

from pglab.estimators import estimator
from pglab.estimators.least_squares import cross_fit
from pglab.estimators.score_function import score_function_estimate


def cross_fitted_constant(returns: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """G_t - b per step, b [k, N] the mean G_t of the other fold's steps (least squares on a constant)."""
    ones = torch.ones(*returns.shape, 1, dtype=returns.dtype)
    b = cross_fit(ones, ones, returns, mask.to(returns.dtype))[..., 0]  # [k, N]
    return returns - b[..., None]


@estimator(
    "reinforce_constant_baseline",
    family="score_function",
    unbiased=True,
    summary="REINFORCE minus a cross-fitted constant baseline (plugin example)",
    tasks=("tabular", "lqr"),
)
def reinforce_constant_baseline(task, theta, episodes, repetitions=1, seed=0):
    """REINFORCE minus a cross-fitted constant baseline b (unbiased, lecture §9.4)."""
    return score_function_estimate(task, theta, episodes, repetitions, seed, cross_fitted_constant)
