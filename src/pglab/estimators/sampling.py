"""Complete episodes from fresh resets, sampled through a TorchRL ``Collector``.

Trap 1, cut episodes (docs/DESIGN.md, "The two sampling traps"): a Collector
batch of fixed length cuts episodes at its boundary, and keeping only the
finished ones favours short episodes.  Here every env of the batch starts from a fresh reset
(``reset_at_each_iter=True``) and runs exactly T = horizon steps
(``frames_per_batch = envs x T``), so its *first* episode is always complete;
whatever the env does after that first episode ends is masked out
(``first_episode``).  Each env therefore contributes exactly one complete
episode.  The estimators' envs hold a finished episode in its terminal state
until T (``absorbing``, see :class:`~pglab.envs.tabular.TabularEnv`): the mask
also drops those absorbed steps, and the Collector never resets mid-batch.

The task is a tabular MDP or an LQR (:mod:`pglab.estimators.tasks`).
"""

from __future__ import annotations

from contextlib import contextmanager

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase, TensorDictSequential
from torchrl.collectors import Collector

from pglab.estimators import tasks
from pglab.estimators.tasks import Task

MASK_KEY = "first_episode"
# The ("next", key)s an estimator may read besides reward and done: the TD
# critic's x(s_{t+1}) (state_features) and the exact b*(s) table's state.
NEXT_KEYS = ("state_features", "state")


def first_episode_mask(done: torch.Tensor) -> torch.Tensor:
    """valid[..., t] = no episode ended before step t (done of shape [..., T, 1])."""
    ended_before = done.to(torch.int64).cumsum(-2) - done.to(torch.int64)
    return ended_before == 0


@contextmanager
def seeded(seed: int):
    """Seed torch's global generator (the actor samples from it) without leaking state."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        yield


class Discard(TensorDictModuleBase):
    """Deletes keys from the tensordict it is given (in place), after the actor has read them.

    Put after the actor, it keeps the Collector from storing per-step keys that
    nothing downstream reads: finite differences need the rewards only, not the
    tabular env's [*B, A, d] observations (the largest key; storing it is most
    of the Collector's cost).  It must not remove what the env's step reads
    (``STEP_READS`` of the env): :func:`collect_episodes` checks that.
    """

    def __init__(self, keys: tuple[str, ...]):
        super().__init__()
        self.in_keys, self.out_keys = list(keys), []

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        for key in self.in_keys:
            if key in tensordict:
                del tensordict[key]
        return tensordict


def collect_episodes(
    mdp: Task,
    actor,
    batch_shape: tuple[int, ...],
    seed: int,
    discard: tuple[str, ...] = (),
    next_keys: tuple[str, ...] = NEXT_KEYS,
) -> TensorDictBase:
    """One complete episode per env of a [*batch_shape] batch, as a [*batch_shape, T] tensordict.

    The returned tensordict carries the ``first_episode`` mask [..., T, 1].
    ``discard`` names root keys dropped at every step once the actor has acted
    (see :class:`Discard`); ``state_features`` among them is not even computed.
    ``next_keys``: the ("next", key)s to rebuild (see :func:`_rehydrate_next`).
    The caller wraps the call in :func:`seeded` so the actor's draws are
    reproducible too.
    """
    if mdp.horizon is None:
        raise ValueError(f"{mdp.name}: sampling needs a finite horizon (use mdp.with_horizon(T))")
    env = tasks.make_env(mdp, batch_shape, seed, state_features="state_features" not in discard)
    needed = sorted(set(discard) & set(env.STEP_READS))
    if needed:
        raise ValueError(f"{mdp.name}: cannot discard {needed}: the env's step reads them")
    frames = env.batch_size.numel() * mdp.horizon
    collector = Collector(
        env,
        TensorDictSequential(actor, Discard(discard)) if discard else actor,
        frames_per_batch=frames,
        total_frames=frames,
        reset_at_each_iter=True,
        # Measured in benchmarks/gradient_throughput.py: these options cut the
        # Collector's overhead by ~30% on one-shot batches like ours.
        trust_policy=True,
        track_traj_ids=False,
        return_same_td=True,
        # Stack the per-step tds once at the end instead of pre-allocating
        # buffers with a dry-run rollout (one-shot batches gain nothing from them).
        use_buffers=False,
        # Do not store ("next", obs) copies of the root observations: stacking them
        # doubled the largest key (observation [.., A, d]); see _rehydrate_next.
        compact_obs=True,
        auto_register_policy_transforms=False,
    )
    try:
        batch = next(iter(collector))
    finally:
        collector.shutdown()
    _rehydrate_next(batch, [k for k in next_keys if k in env.observation_spec and k not in discard])
    batch.set(MASK_KEY, first_episode_mask(batch["next", "done"]) & tasks.absorbed_mask(batch))
    return batch


def _rehydrate_next(td: TensorDictBase, keys: list[str]) -> None:
    """Rebuild ("next", key) [..., T, ...] from the root keys shifted by one step.

    Every env runs from one reset to T without a reset in between, so the next
    observation of step t is the root observation of step t + 1.  Step T - 1 has
    no successor in the batch: it is terminated (reached T), so no value
    estimator bootstraps from it and its ("next", key) only has to be finite; it
    repeats the root value.  The other next keys (observation, step_count,
    absorbed) are not rebuilt: nothing downstream reads them.
    """
    if not bool(td["next", "terminated"][..., -1, :].all()):
        raise RuntimeError("collect_episodes: every env must terminate at its last step")
    t = td.ndim - 1
    for key in keys:
        value = td[key]
        td["next", key] = torch.cat([value.narrow(t, 1, value.shape[t] - 1), value.narrow(t, value.shape[t] - 1, 1)], t)


def chunk_sizes(repetitions: int, per_repetition_floats: int, max_floats: int = 2**26) -> list[int]:
    """Split K repetitions into chunks whose observations stay under ``max_floats``."""
    size = max(1, min(repetitions, max_floats // max(per_repetition_floats, 1)))
    full, rest = divmod(repetitions, size)
    return [size] * full + ([rest] if rest else [])


def check_estimate_args(mdp: Task, theta: torch.Tensor, episodes: int, repetitions: int) -> None:
    """What every estimator of a tabular MDP checks before sampling.

    theta is either [d] (one theta shared by all K repetitions) or [K, d] (row k
    is the theta of repetition k, e.g. K learners at their own iterates).
    """
    if episodes < 1 or repetitions < 1:
        raise ValueError(f"episodes and repetitions must be >= 1, got {episodes}, {repetitions}")
    n_features = mdp.n_features
    if theta.shape != (n_features,) and theta.shape != (repetitions, n_features):
        raise ValueError(
            f"theta must have shape [{n_features}] or [repetitions={repetitions}, {n_features}] for {mdp.name}, got "
            f"{tuple(theta.shape)}"
        )


def per_repetition(theta: torch.Tensor, repetitions: int) -> torch.Tensor:
    """theta as [K, d]: a shared [d] theta is repeated, a [K, d] one is returned as it is."""
    return theta.expand(repetitions, -1) if theta.ndim == 1 else theta


def episode_chunks(
    mdp: Task,
    theta: torch.Tensor,
    episodes: int,
    repetitions: int,
    seed: int,
    discard: tuple[str, ...] = (),
    next_keys: tuple[str, ...] = NEXT_KEYS,
):
    """Yield (actor, td) per chunk of repetitions: td [k, episodes, T] of complete episodes under theta.

    ``discard``, ``next_keys``: per-step keys not to store, ("next", key)s to
    rebuild (see :func:`collect_episodes`).
    The actor carries one theta per repetition (theta [K, d], or k copies of a
    shared [d] theta) so that one backward pass yields k gradients; chunks keep
    the observations under a memory cap.  The sampling depends on the theta
    values only, so identical rows reproduce the shared-theta estimates exactly.
    """
    thetas = per_repetition(theta.detach().to(torch.float32), repetitions)
    per_rep = episodes * tasks.floats_per_episode(mdp)
    start = 0
    for i, k in enumerate(chunk_sizes(repetitions, per_rep)):
        chunk_seed = seed * 7919 + i
        with seeded(chunk_seed):
            actor = tasks.make_actor(mdp, thetas[start : start + k])
            chunk = collect_episodes(mdp, actor, (k, episodes), chunk_seed, discard, next_keys)
        start += k
        yield actor, chunk
