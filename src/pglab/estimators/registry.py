"""The estimators by name, so that params, the CLI and the study can name any of them."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch

from pglab.estimators.actor_critic import ac_advantage, ac_compatible, ac_generic, ac_q, ac_td
from pglab.estimators.fd_tabular import fd_central, fd_forward, fd_kohl_stone, fd_lstsq, fd_lstsq_joint
from pglab.estimators.gae import ac_gae
from pglab.estimators.score_function import (
    Estimates,
    reinforce,
    reinforce_baseline,
    reinforce_no_discount_weight,
    reinforce_optimal_baseline,
)
from pglab.estimators.tasks import Task


@dataclass(frozen=True)
class EstimatorInfo:
    """An estimator and what the study needs to know about it.

    Attributes:
        fn: (mdp, theta, episodes, repetitions, seed) -> Estimates.
        family: "score_function", "actor_critic" or "finite_difference".
        unbiased: whether the lecture claims E[g_hat] = grad J (tested, not assumed).
        summary: one line for --help and the report.
        tasks: the task kinds it applies to ("tabular", "lqr": see pglab.estimators.tasks).
        discounted_only: meaningful only for gamma < 1 (for gamma = 1 it equals another estimator).
    """

    fn: Callable[..., Estimates]
    family: str
    unbiased: bool
    summary: str
    tasks: tuple[str, ...] = ("tabular",)
    discounted_only: bool = False

    def applies(self, task) -> bool:
        """Whether the study should run this estimator on ``task``."""
        from pglab.estimators.tasks import kind

        return kind(task) in self.tasks and not (self.discounted_only and task.gamma == 1.0)


BOTH = ("tabular", "lqr")

ESTIMATORS: dict[str, EstimatorInfo] = {
    "reinforce": EstimatorInfo(reinforce, "score_function", True, "REINFORCE, no baseline (§9.4)", BOTH),
    "reinforce_baseline": EstimatorInfo(
        reinforce_baseline,
        "score_function",
        True,
        "REINFORCE with a cross-fitted Monte-Carlo baseline V(s; w) (§9.4)",
        BOTH,
    ),
    "reinforce_optimal_baseline": EstimatorInfo(
        reinforce_optimal_baseline,
        "score_function",
        True,
        "REINFORCE with the exact per-step variance-optimal b*(s) (reference)",
    ),
    "reinforce_no_discount_weight": EstimatorInfo(
        reinforce_no_discount_weight,
        "score_function",
        False,
        "REINFORCE dropping gamma^t (biased for gamma < 1)",
        BOTH,
        discounted_only=True,
    ),
    # The critics are fitted on finite data, so none is exactly unbiased; ac_compatible's
    # bias vanishes as the budget grows (Theorem 9.2), the others' need not.
    "ac_q": EstimatorInfo(ac_q, "actor_critic", False, "actor-critic, SARSA critic Q(s, a; w) (§9.4)"),
    "ac_advantage": EstimatorInfo(ac_advantage, "actor_critic", False, "actor-critic, advantage Q - V (§9.4)"),
    "ac_td": EstimatorInfo(ac_td, "actor_critic", False, "actor-critic, TD error of a V(s; v) critic (§9.4)"),
    "ac_compatible": EstimatorInfo(
        ac_compatible, "actor_critic", False, "compatible critic psi^T w by least squares (Thm 9.2: bias -> 0)"
    ),
    "ac_generic": EstimatorInfo(ac_generic, "actor_critic", False, "the same fit on generic features phi (biased)"),
    "ac_gae": EstimatorInfo(ac_gae, "actor_critic", False, "GAE(lambda) advantage (TorchRL GAE), cross-fitted V"),
    # Finite differences: J by rollouts; O(delta) / O(delta^2) bias (§9.2.1, §9.5.1).  They run on
    # the LQR too (fd_tabular), but not in the study: delta = 0.2 in gain units is far outside the
    # LQR's smooth region (central differences off by ~100x at the study's K).
    "fd_forward": EstimatorInfo(fd_forward, "finite_difference", False, "(J(theta + delta e_i) - J(theta)) / delta"),
    "fd_central": EstimatorInfo(
        fd_central, "finite_difference", False, "(J(theta + delta e_i) - J(theta - delta e_i)) / 2 delta"
    ),
    "fd_lstsq": EstimatorInfo(
        fd_lstsq, "finite_difference", False, "least squares on random directions, J(theta) apart"
    ),
    "fd_lstsq_joint": EstimatorInfo(
        fd_lstsq_joint, "finite_difference", False, "least squares for [J, grad J] jointly"
    ),
    "fd_kohl_stone": EstimatorInfo(
        fd_kohl_stone, "finite_difference", False, "Kohl & Stone's {-eps, 0, +eps} groups (§9.5.1)"
    ),
}


def get(name: str) -> EstimatorInfo:
    """The estimator called ``name``; an unknown name lists the known ones."""
    if name not in ESTIMATORS:
        raise KeyError(f"unknown estimator {name!r}; known: {', '.join(sorted(ESTIMATORS))}")
    return ESTIMATORS[name]


def estimate(
    mdp: Task, theta: torch.Tensor, estimator: str, episodes: int, repetitions: int = 1, seed: int = 0
) -> Estimates:
    """K = ``repetitions`` independent estimates of grad J(theta) by the named estimator."""
    return get(estimator).fn(mdp, theta, episodes, repetitions=repetitions, seed=seed)
