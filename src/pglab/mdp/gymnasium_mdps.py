"""Gymnasium's toy-text MDPs converted exactly into :class:`TabularMDP`s (docs/DESIGN.md, *Gymnasium's exact MDPs*).

Gymnasium's ``FrozenLake``, ``CliffWalking`` and ``Taxi`` publish their dynamics
as ``env.unwrapped.P[s][a]``: a list of outcomes ``(prob, next_state, reward,
terminated)``.  :func:`from_transitions` turns such a table into the arrays the
exact solver and the TorchRL simulator share:

* P[s, a, s'] = sum of the probabilities of the outcomes of (s, a) landing in s'
  (duplicate outcomes, e.g. a slippery move into a wall, are summed);
* r[s, a, s'] = the probability-weighted mean reward of those outcomes, so the
  expected reward R[s, a] = sum_s' P r, and with it J and grad J, are exact
  (where two outcomes with different rewards land in the same s' -- only the
  slippery cliff's start cell -- the sampler pays their mean, not either one);
* a state is terminal iff some outcome entering it has ``terminated=True``; the
  converter checks that no outcome enters it with ``terminated=False`` (so
  termination is a property of the state, as :class:`TabularMDP` represents it)
  and makes it absorbing with reward 0, which is what gymnasium's episode end means;
* rho0 = ``env.unwrapped.initial_state_distrib`` (FrozenLake: the start cell;
  CliffWalking: (3, 0); Taxi: uniform over the 300 states whose passenger waits
  at a landmark other than the destination).

Gymnasium has no discount and only some envs have a time limit, so gamma and the
horizon T are parameters (the defaults and why: each builder's docstring).  Reaching
T ends the episode on both sides, as gymnasium's ``TimeLimit`` truncation does.

Features phi(s, a) for the log-linear policy (lecture §9.2):
``"onehot"``: e_s (x) e_a, d = S A (tabular softmax; the critics' x(s) =
[mean_a phi, 1] is then a state one-hot); ``"coordinates"``: the one-hot factors
of the state (grid row and column; Taxi: row, column, passenger, destination)
crossed with e_a, d = (sum of factor sizes) A: a genuine linear restriction,
and far cheaper to sample (FrozenLake 8x8: d = 64 instead of 256).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from pglab.mdp.tabular import TabularMDP

F64 = torch.float64
FEATURES = ("onehot", "coordinates")
GYMNASIUM_IDS = {"frozen_lake": "FrozenLake-v1", "cliff_walking": "CliffWalking-v1", "taxi": "Taxi-v4"}
"""The registered ids behind the builders (gymnasium 1.4 registers Taxi as v4: v3's dynamics, fixed rainy options)."""


def from_transitions(
    transitions: dict[int, dict[int, list[tuple[float, int, float, bool]]]],
    rho0: Sequence[float],
    gamma: float,
    horizon: int | None,
    phi: torch.Tensor,
    name: str,
    action_names: tuple[str, ...] | None = None,
) -> TabularMDP:
    """The TabularMDP of a gymnasium transition table ``P[s][a] = [(prob, s', reward, terminated), ...]``."""
    S = len(transitions)
    A = len(transitions[0])
    P = torch.zeros(S, A, S, dtype=F64)
    reward_mass = torch.zeros(S, A, S, dtype=F64)
    enters_terminated = np.zeros(S, dtype=bool)
    enters_alive = np.zeros(S, dtype=bool)
    for s in range(S):
        if len(transitions[s]) != A:
            raise ValueError(f"{name}: state {s} has {len(transitions[s])} actions, state 0 has {A}")
        for a in range(A):
            for prob, s_next, reward, terminated in transitions[s][a]:
                P[s, a, s_next] += prob
                reward_mass[s, a, s_next] += prob * reward
                (enters_terminated if terminated else enters_alive)[s_next] |= prob > 0
    terminal = torch.from_numpy(enters_terminated)
    # Entered with terminated=False from a reachable live state: termination would then
    # depend on the path, which a terminal mask cannot represent.  Unreachable states
    # (Taxi's passenger-at-destination states other than by delivery) are not checked.
    for s in _reachable(P, np.asarray(rho0) > 0, enters_terminated):
        for a in range(A):
            for prob, s_next, _, terminated in transitions[s][a]:
                if prob > 0 and not terminated and enters_terminated[s_next]:
                    raise ValueError(f"{name}: state {s_next} is entered both terminated and not (from {s}, {a})")
    r = torch.where(P > 0, reward_mass / torch.where(P > 0, P, 1.0), 0.0)
    idx = terminal.nonzero().squeeze(-1)
    P[idx] = 0.0
    P[idx, :, idx] = 1.0  # absorbing (pairs (s, :, s)) ...
    r[terminal] = 0.0  # ... with reward 0
    return TabularMDP(
        P,
        r,
        torch.as_tensor(np.asarray(rho0, dtype=np.float64)),
        terminal,
        phi.to(F64),
        gamma=gamma,
        horizon=horizon,
        name=name,
        action_names=action_names,
    )


def _reachable(P: torch.Tensor, start: np.ndarray, terminal: np.ndarray) -> list[int]:
    """The live states reachable from the start states (terminal states are not expanded)."""
    frontier: list[int] = np.flatnonzero(start & ~terminal).tolist()
    seen = set(frontier)
    step = (P > 0).any(1).numpy()  # [S, S']: some action reaches s'
    while frontier:
        s = frontier.pop()
        for s_next in np.flatnonzero(step[s] & ~terminal):
            if s_next not in seen:
                seen.add(int(s_next))
                frontier.append(int(s_next))
    return sorted(seen)


def _features(kind: str, factors: np.ndarray, sizes: Sequence[int], n_actions: int, name: str) -> torch.Tensor:
    """phi [S, A, d]: e_s (x) e_a ("onehot") or [onehot(factor_1), ..., onehot(factor_m)] (x) e_a ("coordinates").

    ``factors`` [S, m] holds each state's factor values (e.g. row, column), ``sizes`` their ranges.
    """
    if kind not in FEATURES:
        raise ValueError(f"{name}: features must be one of {', '.join(FEATURES)}, got {kind!r}")
    S = factors.shape[0]
    eye_a = torch.eye(n_actions, dtype=F64)
    if kind == "onehot":
        x = torch.eye(S, dtype=F64)
    else:
        x = torch.cat([torch.eye(n, dtype=F64)[torch.as_tensor(factors[:, i])] for i, n in enumerate(sizes)], -1)
    return torch.einsum("sf,ab->safb", x, eye_a).reshape(S, n_actions, x.shape[1] * n_actions)


def _unwrapped(env_id: str, **kwargs):
    import gymnasium

    return gymnasium.make(env_id, **kwargs).unwrapped


def frozen_lake(size: int = 4, gamma: float = 1.0, horizon: int | None = None, features: str = "onehot") -> TabularMDP:
    """Gymnasium's slippery ``FrozenLake-v1`` (map "4x4" or "8x8"): reward 1 on reaching the goal, holes end it.

    Defaults: gamma = 1 and T = gymnasium's registered time limit (100 steps for 4x4,
    200 for 8x8; ``horizon=None`` picks it), so J is exactly the probability of reaching the goal within the
    episode gymnasium runs (the quantity its reward_threshold refers to).
    """
    if size not in (4, 8):
        raise ValueError(f"frozen_lake: size must be 4 or 8, got {size}")
    env = _unwrapped("FrozenLake-v1", map_name=f"{size}x{size}", is_slippery=True)
    states = np.arange(env.observation_space.n)
    factors = np.stack([states // env.ncol, states % env.ncol], -1)
    phi = _features(features, factors, (env.nrow, env.ncol), env.action_space.n, f"frozen_lake_{size}x{size}")
    return from_transitions(
        env.P,
        env.initial_state_distrib,
        gamma,
        horizon if horizon is not None else {4: 100, 8: 200}[size],
        phi,
        f"frozen_lake_{size}x{size}",
        ("W", "S", "E", "N"),
    )


def frozen_lake_4x4(gamma: float = 1.0, horizon: int | None = 100, features: str = "onehot") -> TabularMDP:
    """:func:`frozen_lake` on the 4x4 map (T = 100 by default)."""
    return frozen_lake(4, gamma, horizon, features)


def frozen_lake_8x8(gamma: float = 1.0, horizon: int | None = 200, features: str = "onehot") -> TabularMDP:
    """:func:`frozen_lake` on the 8x8 map (T = 200 by default)."""
    return frozen_lake(8, gamma, horizon, features)


def cliff_walking(gamma: float = 0.95, horizon: int | None = 100, features: str = "onehot") -> TabularMDP:
    """Gymnasium's ``CliffWalking-v1`` (deterministic moves; Sutton & Barto Example 6.6).

    4 x 12 grid, start (3, 0), goal (3, 11); -1 per step; stepping into the cliff
    (3, 1..10) costs -100 and puts the agent back at the start (v1: the episode goes
    on; cliff cells are never occupied).  Gymnasium registers no time limit, so the
    defaults discount: gamma = 0.95 weighs the first ~20 steps, and the cut at
    T = 100 drops gamma^100 = 0.6% of the weight.
    """
    env = _unwrapped("CliffWalking-v1")
    rows, cols = env.shape
    states = np.arange(env.observation_space.n)
    factors = np.stack([states // cols, states % cols], -1)
    phi = _features(features, factors, (rows, cols), env.action_space.n, "cliff_walking")
    return from_transitions(
        env.P, env.initial_state_distrib, gamma, horizon, phi, "cliff_walking", ("N", "E", "S", "W")
    )


def taxi(gamma: float = 1.0, horizon: int | None = 200, features: str = "onehot") -> TabularMDP:
    """Gymnasium's Taxi (``Taxi-v4``; v3's dry dynamics, Dietterich 2000): -1 per step, +20 delivery, -10 illegal.

    500 states (taxi row, column, passenger location incl. "in taxi", destination),
    start uniform over the 300 with the passenger at a landmark other than the
    destination.  Defaults: gamma = 1, T = 200, gymnasium's registered time limit.
    """
    env = _unwrapped("Taxi-v4")
    factors = np.array([list(env.decode(s)) for s in range(env.observation_space.n)])
    phi = _features(features, factors, (5, 5, 5, 4), env.action_space.n, "taxi")
    return from_transitions(
        env.P, env.initial_state_distrib, gamma, horizon, phi, "taxi", ("S", "N", "E", "W", "pickup", "dropoff")
    )
