"""Finite-difference estimators on tabular MDPs and the LQR (lecture §9.2.1): J by TorchRL rollouts.

The estimators of :mod:`pglab.estimators.finite_difference` need a batched
objective J(thetas [n, d]) -> [n]; here each row's J is the mean discounted
return of M complete episodes sampled through the Collector (never the exact
solver).  A budget of N episodes per estimate is spread over the rows the
method needs (d + 1 forward, 2d central, 3d least squares, 2d joint least
squares, max(15, 2d) Kohl-Stone), M = max(1, N // rows): FD's cost grows with
d, the score function's does not.

K repetitions run in one sampling batch.  Forward and central differences
take the K points in one call (their perturbations are fixed).  For the
randomised methods every estimate's rows are first *recorded* (the
perturbations come from per-repetition generators), all rows are evaluated
together, and the estimates are then *replayed* with the same generators on
the recorded values.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import torch

from pglab.estimators import finite_difference as fd
from pglab.estimators import tasks
from pglab.estimators.sampling import (
    MASK_KEY,
    check_estimate_args,
    chunk_sizes,
    collect_episodes,
    per_repetition,
    seeded,
)
from pglab.estimators.score_function import Estimates
from pglab.estimators.tasks import Task

DELTA = 0.2
"""Perturbation size delta (and Kohl-Stone's epsilon), in theta units."""


def _plan(method: str, d: int) -> tuple[int, Callable]:
    """Rows per estimate and the call (J, theta, generator) -> FDEstimate."""
    plans = {
        "fd_forward": (d + 1, lambda J, th, g: fd.fd_forward(J, th, DELTA)),
        "fd_central": (2 * d, lambda J, th, g: fd.fd_central(J, th, DELTA)),
        "fd_lstsq": (3 * d, lambda J, th, g: fd.fd_lstsq(J, th, DELTA, 2 * d, g, n_value=d)),
        "fd_lstsq_joint": (2 * d + 1, lambda J, th, g: fd.fd_lstsq_joint(J, th, DELTA, 2 * d + 1, g)),
        "fd_kohl_stone": (max(15, 2 * d), lambda J, th, g: fd.fd_kohl_stone(J, th, DELTA, max(15, 2 * d), g)),
    }
    if method not in plans:
        raise ValueError(f"unknown FD method {method!r}; known: {', '.join(plans)}")
    return plans[method]


BATCHED = ("fd_forward", "fd_central")
"""Methods whose perturbations do not depend on chance: all K repetitions go through one call."""


def rollout_J(mdp: Task, thetas: torch.Tensor, episodes: int, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Mean discounted return of ``episodes`` complete episodes per row of thetas [R, d], and env steps per row."""
    per_row = episodes * tasks.floats_per_episode(mdp)
    values, steps, start = [], [], 0
    for i, n in enumerate(chunk_sizes(thetas.shape[0], per_row)):
        rows = thetas[start : start + n]
        start += n
        with seeded(seed * 7919 + i):
            actor = tasks.make_actor(mdp, rows.to(torch.float32))
            # J needs the rewards only: what else the actor and env write is dropped
            # as soon as the actor has acted.
            batch = collect_episodes(
                mdp, actor, (n, episodes), seed * 7919 + i, discard=tasks.return_only_discards(mdp)
            )
        mask = batch[MASK_KEY].squeeze(-1).to(torch.float64)
        disc = mdp.gamma ** batch["step_count"].squeeze(-1).to(torch.float64)
        G = (batch["next", "reward"].squeeze(-1).to(torch.float64) * disc * mask).sum(-1)  # [n, M]
        values.append(G.mean(-1))
        steps.append(mask.sum((1, 2)))
    return torch.cat(values), torch.cat(steps)


def _finite_difference(
    mdp: Task, theta: torch.Tensor, episodes: int, repetitions: int, seed: int, method: str
) -> Estimates:
    check_estimate_args(mdp, theta, episodes, repetitions)
    start = time.perf_counter()
    theta_rows = per_repetition(theta.detach().to(torch.float64), repetitions)  # repetition k perturbs row k
    rows, call = _plan(method, mdp.n_features)
    episodes_per_row = max(1, episodes // rows)

    if method in BATCHED:
        # Deterministic perturbations: every repetition's rows in one call of J.
        measured: list[torch.Tensor] = []

        def J(thetas: torch.Tensor) -> torch.Tensor:
            values, steps = rollout_J(mdp, thetas, episodes_per_row, seed)
            measured.append(steps)
            return values

        g = call(J, theta_rows, None).gradient
        env_steps = measured[0].reshape(repetitions, rows).sum(1).to(torch.int64)
        return Estimates(
            g=g, episodes=rows * episodes_per_row, env_steps=env_steps, seconds=time.perf_counter() - start
        )

    def generator(k: int) -> torch.Generator:
        return torch.Generator().manual_seed(seed * 1_000_003 + k)

    recorded: list[torch.Tensor] = []

    def record(thetas: torch.Tensor) -> torch.Tensor:
        recorded.append(thetas.detach().clone())
        return torch.zeros(thetas.shape[0], dtype=thetas.dtype)

    for k in range(repetitions):
        call(record, theta_rows[k], generator(k))
    values, steps = rollout_J(mdp, torch.cat(recorded), episodes_per_row, seed)
    per_call = [r.shape[0] for r in recorded]
    replay = iter(zip(recorded, torch.split(values, per_call)))

    def replayed(thetas: torch.Tensor) -> torch.Tensor:
        rows_k, values_k = next(replay)
        if not torch.equal(rows_k, thetas):
            raise RuntimeError("FD replay drew different perturbations than the recording")
        return values_k

    g = torch.stack([call(replayed, theta_rows[k], generator(k)).gradient for k in range(repetitions)])
    env_steps = torch.stack([s.sum() for s in torch.split(steps, per_call)]).to(torch.int64)
    return Estimates(
        g=g, episodes=per_call[0] * episodes_per_row, env_steps=env_steps, seconds=time.perf_counter() - start
    )


def _make(method: str) -> Callable[..., Estimates]:
    def estimator(mdp: Task, theta: torch.Tensor, episodes: int, repetitions: int = 1, seed: int = 0) -> Estimates:
        return _finite_difference(mdp, theta, episodes, repetitions, seed, method)

    estimator.__name__ = method
    estimator.__doc__ = f"{method} with J by rollouts: see pglab.estimators.finite_difference.{method}."
    return estimator


fd_forward = _make("fd_forward")
fd_central = _make("fd_central")
fd_lstsq = _make("fd_lstsq")
fd_lstsq_joint = _make("fd_lstsq_joint")
fd_kohl_stone = _make("fd_kohl_stone")
