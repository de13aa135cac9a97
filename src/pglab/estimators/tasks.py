"""What the sampling estimators need from a task: its env, its actor and its theta.

Two kinds of task share one estimator code path (docs/DESIGN.md, "The estimator contract"):

========= ================================= ==================================================
kind      task                              policy (theta [K, d], one row per repetition)
========= ================================= ==================================================
tabular   :class:`~pglab.mdp.TabularMDP`    log-linear softmax, pi(a|s) ∝ exp(phi(s, a)^T theta)
lqr       :class:`~pglab.mdp.lqr.LQR`       linear Gaussian, u ~ N(-K x, sigma^2 I), theta = vec K
========= ================================= ==================================================
"""

from __future__ import annotations

import torch
from torch import nn
from torchrl.envs import EnvBase
from torchrl.modules import ProbabilisticActor

from pglab.mdp.lqr import LQR
from pglab.mdp.tabular import TabularMDP

Task = TabularMDP | LQR


def kind(task: Task) -> str:
    """ "tabular" or "lqr"."""
    if isinstance(task, TabularMDP):
        return "tabular"
    if isinstance(task, LQR):
        return "lqr"
    raise TypeError(f"not a task: {type(task).__name__}")


def make_env(task: Task, batch_shape: tuple[int, ...], seed: int, state_features: bool = True) -> EnvBase:
    """The batched TorchRL env of the task (tabular: absorbing terminal states, see TabularEnv).

    ``state_features=False`` leaves out the critics' features x(s) (returns need none).
    """
    if isinstance(task, TabularMDP):
        from pglab.envs.tabular import TabularEnv

        return TabularEnv(task, batch_shape, seed=seed, absorbing=True, state_features=state_features)
    from pglab.envs.lqr import LQREnv

    return LQREnv(task, batch_shape, seed=seed, state_features=state_features)


def make_actor(task: Task, thetas: torch.Tensor) -> ProbabilisticActor:
    """The task's policy with one theta per group: thetas [k, d] (float32)."""
    if isinstance(task, TabularMDP):
        from pglab.policies.loglinear import loglinear_actor

        return loglinear_actor(thetas)
    from pglab.policies.gaussian import gaussian_actor

    return gaussian_actor(task.gain(thetas), task.sigma)


def actor_parameter(task: Task, actor: ProbabilisticActor) -> nn.Parameter:
    """The actor's theta parameter ([k, d] tabular, [k, m, n] LQR)."""
    if kind(task) == "tabular":
        from pglab.policies.loglinear import actor_theta

        return actor_theta(actor)
    from pglab.policies.gaussian import actor_K

    return actor_K(actor)


def grad_rows(param: nn.Parameter) -> torch.Tensor:
    """The accumulated gradient as [k, d] float64 (vec K for the LQR gain)."""
    if param.grad is None:
        raise ValueError("no gradient accumulated: call backward() on the surrogate first")
    return param.grad.detach().reshape(param.shape[0], -1).to(torch.float64)


def distribution_keys(task: Task) -> tuple[str, ...]:
    """The keys the actor writes besides the action (its distribution's parameters).

    The loss recomputes them from the observation with autograd, so the sampled
    batch need not store them.
    """
    return ("logits",) if kind(task) == "tabular" else ("loc", "scale")


def return_only_discards(task: Task) -> tuple[str, ...]:
    """Per-step keys that returns alone never read, and that the env's step does not need.

    Tabular: the observation phi(s, ., .) (the env steps from the state index),
    the critics' features and the logits.  LQR: the observation is the state x
    the env steps from, so only the features and the actor's loc/scale go.
    """
    unread = ("observation", "state_features") if kind(task) == "tabular" else ("state_features",)
    return unread + distribution_keys(task)


def floats_per_episode(task: Task) -> int:
    """Observation floats one episode occupies (for memory-capped chunks)."""
    if isinstance(task, TabularMDP):
        if task.horizon is None:
            raise ValueError(f"{task.name}: sampled episodes need a finite horizon")
        return task.horizon * task.n_actions * task.n_features
    return task.horizon * (task.n + task.n * (task.n + 1) // 2 + 1)


def absorbed_mask(td) -> torch.Tensor:
    """Steps that are not past the episode's end ([..., T, 1]); all True for a task without terminal states."""
    if "absorbed" in td:
        return ~td["absorbed"]
    return torch.ones_like(td["step_count"], dtype=torch.bool)
