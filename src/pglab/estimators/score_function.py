"""Score-function estimators (lecture §9.3–9.4): REINFORCE without and with a baseline.

For N complete episodes of a discounted (gamma) or episodic (gamma = 1) task,

    g_hat = (1/N) sum_episodes sum_t gamma^t (G_t - b(s_t)) grad log pi(a_t|s_t; theta),
    G_t   = sum_{k>=t} gamma^{k-t} r_k                          (R_{t:T} of §9.4),

an unbiased estimate of grad J(theta) for any baseline b that does not depend
on the episode's own actions (§9.4: sum_a b(s) grad pi(a|s) = 0).

ĝ is the gradient of TorchRL's ``ReinforceLoss``: its TD(lambda = 1) value estimator
with the constant critic V = 0 gives the return G_t (with the exact b*(s) table,
G_t - b*(s_t)), the learned baseline V(s_t; w) is subtracted from it afterwards,
the ``first_episode`` mask keeps only the complete episodes' steps, and ``reduction="sum"`` with a division by N puts ĝ
at the scale of grad J (trap 2 of docs/DESIGN.md, "The two sampling traps": the
default mean over collected steps estimates grad J / E[steps per episode] instead).

The baseline V(s; w) = x(s)^T w is fitted by Monte-Carlo regression of G_t on
x(s_t) (the least-squares fixed point of Delta w = alpha Gamma_t grad V(s_t; w),
§9.4).  It is *cross-fitted*: episodes are split into two folds and each fold
uses the w fitted on the other, so b never depends on the episode it is
applied to and ĝ stays unbiased.  With N = 1 there is no other fold and b = 0.

The same code runs on tabular MDPs (log-linear policy) and on the LQR (linear
Gaussian policy, grad_K log pi = -(u - mu) x^T / sigma^2, §9.3; baseline
features [x_i x_j, 1]): see :mod:`pglab.estimators.tasks`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import torch
from torchrl.objectives import ReinforceLoss, ValueEstimators

from pglab.estimators import tasks
from pglab.estimators.least_squares import cross_fit
from pglab.estimators.sampling import MASK_KEY, check_estimate_args, episode_chunks, per_repetition
from pglab.estimators.tasks import Task
from pglab.mdp.exact import optimal_state_baseline
from pglab.mdp.tabular import TabularMDP
from pglab.policies.loglinear import (
    constant_value_operator,
    linear_value_operator,
    tabular_value_operator,
)


@dataclass(frozen=True)
class Estimates:
    """K independent estimates of grad J at one theta.

    Attributes:
        g: [K, d] float64 estimates.
        episodes: episodes used by each estimate.
        env_steps: [K] env steps used by each estimate.
        seconds: wall time of all K estimates.
        critic_weights: [K, d] the compatible critic's least-squares w (an estimate of
            the natural gradient F^{-1} grad J, Theorem 9.2); None for other estimators.
    """

    g: torch.Tensor
    episodes: int
    env_steps: torch.Tensor
    seconds: float
    critic_weights: torch.Tensor | None = None


def _optimal_baselines(mdp: TabularMDP, theta: torch.Tensor, repetitions: int) -> torch.Tensor:
    """b*(s) of the shared theta [S], or of each repetition's theta [K, S] (solved once per distinct row)."""
    theta = theta.detach().to(torch.float64)
    if theta.ndim == 1:
        return optimal_state_baseline(mdp, theta)
    rows, inverse = torch.unique(per_repetition(theta, repetitions), dim=0, return_inverse=True)
    return torch.stack([optimal_state_baseline(mdp, row) for row in rows])[inverse]


def reinforce_loss(actor, critic, gamma: float) -> ReinforceLoss:
    """TorchRL's ReinforceLoss summed over the complete-episode mask, with Monte-Carlo returns.

    The caller divides the gradient by N (trap 2 of docs/DESIGN.md, "The two sampling traps").
    """
    loss = ReinforceLoss(actor, critic, functional=False, reduction="sum")
    loss.loss_mask_key = MASK_KEY
    # TD(lambda = 1) is the Monte-Carlo return-to-go; its scan over time is
    # ~2x faster here than TD1's vectorised (O(T^2) conv1d) version.
    loss.make_value_estimator(ValueEstimators.TDLambda, gamma=gamma, lmbda=1.0, vectorized=False)
    return loss


def actor_gradient(mdp: Task, actor, loss: ReinforceLoss, td, episodes: int) -> tuple[torch.Tensor, torch.Tensor]:
    """ĝ [k, d] = -(1/N) grad_theta loss_actor per repetition, and the env steps [k] the mask keeps.

    ``td["advantage"]`` holds the signal U_t times the step's weight in ĝ (gamma^t,
    or 1 for the gamma^t-dropping variant); the sum-reduced loss is
    -sum U_t log pi(a_t|s_t), so its gradient over N is -ĝ.
    """
    theta_k = tasks.actor_parameter(mdp, actor)
    theta_k.grad = None
    loss(td)["loss_actor"].backward()
    return -tasks.grad_rows(theta_k) / episodes, td[MASK_KEY].sum((1, 2, 3))


def estimates_from(
    parts: list[tuple[torch.Tensor, torch.Tensor]], episodes: int, start: float, critic_weights=None
) -> Estimates:
    """The Estimates of per-chunk (ĝ [k, d], env steps [k]) pairs, timed from ``start`` (perf_counter)."""
    return Estimates(
        g=torch.cat([g for g, _ in parts]),
        episodes=episodes,
        env_steps=torch.cat([steps for _, steps in parts]),
        seconds=time.perf_counter() - start,
        critic_weights=torch.cat(critic_weights) if critic_weights else None,
    )


def _reinforce(
    mdp: Task,
    theta: torch.Tensor,
    episodes: int,
    repetitions: int,
    seed: int,
    baseline: str,
    discount_weight: bool = True,
) -> Estimates:
    """The REINFORCE family; ``baseline`` is "none", "learned" (cross-fitted V(s; w)) or "optimal"."""
    if baseline not in ("none", "learned", "optimal"):
        raise ValueError(f"baseline must be none, learned or optimal, got {baseline!r}")
    if baseline == "optimal" and not isinstance(mdp, TabularMDP):
        raise ValueError(f"{mdp.name}: the exact optimal baseline needs a tabular MDP")
    check_estimate_args(mdp, theta, episodes, repetitions)
    start = time.perf_counter()
    if baseline == "optimal" and isinstance(mdp, TabularMDP):  # always tabular, checked above
        b_star = _optimal_baselines(mdp, theta, repetitions)  # [S] or [K, S]
    parts, start_k = [], 0
    # The loss recomputes the actor's distribution with autograd: the sampled
    # logits (loc, scale) need not be stored; only the learned baseline reads x(s).
    discard = tasks.distribution_keys(mdp) + (() if baseline == "learned" else ("state_features",))
    # Only the b*(s) table is evaluated at the successor state (by the value estimator).
    next_keys = ("state",) if baseline == "optimal" else ()
    for actor, chunk in episode_chunks(mdp, theta, episodes, repetitions, seed, discard, next_keys):
        k = chunk.shape[0]
        if baseline == "optimal":
            critic = tabular_value_operator(b_star if b_star.ndim == 1 else b_star[start_k : start_k + k])
            start_k += k
        else:
            critic = constant_value_operator()  # b = 0 here: the estimator yields G_t
        loss = reinforce_loss(actor, critic, mdp.gamma)
        with torch.no_grad():
            loss.value_estimator(chunk)  # advantage = G_t - b(s_t): b = 0 or the exact b*(s)
        if baseline == "learned":
            x = chunk["state_features"]
            baseline_net = linear_value_operator(
                cross_fit(x, x, chunk["value_target"].squeeze(-1), chunk[MASK_KEY].squeeze(-1))
            )
            with torch.no_grad():
                # advantage = G_t - V(s_t; w): G_t (value_target) does not depend on the critic
                # for lambda = 1, so the baseline is evaluated rather than the estimator re-run.
                chunk["advantage"] = chunk["value_target"] - baseline_net(chunk.select("state_features"))["state_value"]
        if discount_weight and mdp.gamma != 1.0:
            chunk["advantage"] = chunk["advantage"] * mdp.gamma ** chunk["step_count"].to(chunk["advantage"].dtype)
        parts.append(actor_gradient(mdp, actor, loss, chunk, episodes))
    return estimates_from(parts, episodes, start)


def reinforce(mdp: Task, theta: torch.Tensor, episodes: int, repetitions: int = 1, seed: int = 0) -> Estimates:
    """REINFORCE, no baseline (§9.4): g_hat = (1/N) sum sum_t gamma^t G_t grad log pi(a_t|s_t)."""
    return _reinforce(mdp, theta, episodes, repetitions, seed, baseline="none")


def reinforce_baseline(mdp: Task, theta: torch.Tensor, episodes: int, repetitions: int = 1, seed: int = 0) -> Estimates:
    """REINFORCE with a learned baseline (§9.4): Gamma_t = G_t - V(s_t; w), cross-fitted w."""
    return _reinforce(mdp, theta, episodes, repetitions, seed, baseline="learned")


def reinforce_optimal_baseline(
    mdp: Task, theta: torch.Tensor, episodes: int, repetitions: int = 1, seed: int = 0
) -> Estimates:
    """REINFORCE with the exact per-step variance-minimising state baseline b*(s) (a reference point).

    b*(s) = E[||psi||^2 Q | s] / E[||psi||^2 | s] (Greensmith et al. 2004), computed by the
    exact solver from the true state: privileged information no learned baseline has.
    """
    return _reinforce(mdp, theta, episodes, repetitions, seed, baseline="optimal")


def reinforce_no_discount_weight(
    mdp: Task, theta: torch.Tensor, episodes: int, repetitions: int = 1, seed: int = 0
) -> Estimates:
    """REINFORCE without the gamma^t factor: sum_t G_t grad log pi (what most code does).

    Biased for gamma < 1: it weights late steps as if they were undiscounted, so it
    estimates sum_t E[Q_t psi] rather than grad J = sum_t gamma^t E[Q_t psi].
    """
    return _reinforce(mdp, theta, episodes, repetitions, seed, baseline="none", discount_weight=False)


def score_function_estimate(
    mdp: Task,
    theta: torch.Tensor,
    episodes: int,
    repetitions: int,
    seed: int,
    signal: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
) -> Estimates:
    """A score-function estimator built from a signal of the returns: the entry point for plugins.

    g_hat = (1/N) sum_episodes sum_t gamma^t U_t grad log pi(a_t|s_t), U = signal(G, mask)
    with G [k, N, T] the return-to-go G_t of each step and mask [k, N, T] (bool) the
    steps of the complete episodes (docs/DESIGN.md, *The estimator contract*).
    ``signal = lambda G, mask: G`` is :func:`reinforce`; subtracting any b that does not
    depend on the episode's own actions keeps it unbiased (lecture §9.4), e.g. a constant
    fitted on the other fold (:func:`pglab.estimators.least_squares.cross_fit`).  Sampling,
    the complete-episode mask and the 1/N scale are those of the built-in estimators.
    """
    check_estimate_args(mdp, theta, episodes, repetitions)
    start = time.perf_counter()
    parts = []
    discard = tasks.distribution_keys(mdp) + ("state_features",)
    for actor, chunk in episode_chunks(mdp, theta, episodes, repetitions, seed, discard, ()):
        loss = reinforce_loss(actor, constant_value_operator(), mdp.gamma)
        with torch.no_grad():
            loss.value_estimator(chunk)  # value_target = advantage = G_t (the critic is 0)
            mask = chunk[MASK_KEY].squeeze(-1)
            returns = chunk["value_target"].squeeze(-1)
            advantage = signal(returns, mask).to(returns.dtype).reshape(returns.shape)
            if mdp.gamma != 1.0:
                advantage = advantage * mdp.gamma ** chunk["step_count"].squeeze(-1).to(returns.dtype)
            chunk["advantage"] = advantage.unsqueeze(-1)
        parts.append(actor_gradient(mdp, actor, loss, chunk, episodes))
    return estimates_from(parts, episodes, start)
