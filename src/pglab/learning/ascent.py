"""Policy-gradient ascent with any registry estimator, one learner per seed in one batch (lecture §9.2-9.4).

    theta_{k+1} = theta_k + alpha g_hat(theta_k),

with g_hat from :func:`pglab.estimators.registry.get(name).fn` at a theta of
shape [K, d] (row k is seed k's iterate), so K learners cost one sampling
batch per update.  J(theta_k) is recorded exactly (no sampling noise in the
curve itself), against the cumulative episodes the estimator used, so
estimators with different costs per update (finite differences use several
rollouts per coordinate) are compared per episode, as the lecture's
"sample efficiency" asks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from pglab.estimators.registry import get
from pglab.learning.exact_batch import J_batch
from pglab.mdp.tabular import TabularMDP


@dataclass(frozen=True)
class AscentRun:
    """K learners over U updates.

    Attributes:
        J: [K, U + 1] exact J before each update and after the last.
        episodes: [U + 1] cumulative episodes per learner at those points.
        env_steps: [K] env steps each learner used.
        theta: [K, d] final iterates.
        seconds: wall time of the estimator calls.
    """

    J: np.ndarray
    episodes: np.ndarray
    env_steps: np.ndarray
    theta: np.ndarray
    seconds: float


def ascend(
    mdp: TabularMDP,
    estimator: str,
    theta0: torch.Tensor,
    alpha: float,
    episodes: int,
    updates: int,
    seeds: int,
    seed: int,
    max_step_norm: float | None = None,
) -> AscentRun:
    """``seeds`` independent learners, all starting at ``theta0`` [d].

    Args:
        episodes: the estimator's budget per update (its ``episodes`` argument).
        max_step_norm: if set, a step alpha g_hat longer than this is scaled down to it
            (a trust region that keeps a rare huge estimate from throwing a learner far away).
    """
    estimate_fn = get(estimator).fn
    theta = theta0.to(torch.float64).expand(seeds, -1).clone()
    J = [J_batch(mdp, theta)]
    used = [0]
    steps = np.zeros(seeds)
    seconds = 0.0
    for u in range(updates):
        est = estimate_fn(mdp, theta, episodes, repetitions=seeds, seed=(seed + 7919 * u) % 2**31)
        step = alpha * est.g.to(torch.float64)
        if max_step_norm is not None:
            norm = step.norm(dim=-1, keepdim=True)
            step = step * torch.clamp(max_step_norm / norm.clamp_min(1e-300), max=1.0)
        theta = theta + step
        J.append(J_batch(mdp, theta))
        used.append(used[-1] + int(est.episodes))
        steps += np.asarray(est.env_steps, float)
        seconds += float(est.seconds)
    return AscentRun(J=np.stack(J, 1), episodes=np.array(used), env_steps=steps, theta=theta.numpy(), seconds=seconds)


def exact_optimum(mdp: TabularMDP, theta0: torch.Tensor, iters: int = 200) -> tuple[float, torch.Tensor]:
    """sup J over the log-linear class, approached by L-BFGS on the exact J (strong Wolfe line search).

    The sup may need ||theta|| -> inf (a deterministic choice in some cells), so
    this is a lower bound; on the short corridor it matches v(2 - sqrt 2).
    """
    from pglab.mdp import exact

    theta = theta0.detach().to(torch.float64).clone().requires_grad_(True)
    opt = torch.optim.LBFGS(
        [theta], lr=1.0, max_iter=iters, line_search_fn="strong_wolfe", tolerance_grad=1e-10, tolerance_change=1e-12
    )

    def closure():
        opt.zero_grad()
        loss = -exact.J(mdp, theta)
        loss.backward()
        return loss

    opt.step(closure)
    return float(exact.J(mdp, theta.detach())), theta.detach()
