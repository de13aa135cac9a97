"""The lecture's MDPs, and random ones: ``short_corridor``, ``aliased_gridworld``, ``garnet``; and ``lqr``.

Each builder returns a :class:`TabularMDP` in float64; :func:`make` builds one
by name from keyword arguments (what params.yaml and the CLI use).  ``MDPS``
holds the built-in builders; :func:`get_builder` is the one lookup, which also
takes ``file`` (a ``.npz`` of the arrays, :mod:`pglab.mdp.npz`), an import path
``module:builder`` and the entry points of the group ``pglab.mdps``
(docs/DESIGN.md, *Plugins*).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import torch

from pglab.mdp import gymnasium_mdps
from pglab.mdp.lqr import LQR, random_lqr
from pglab.mdp.tabular import TabularMDP

F64 = torch.float64


def short_corridor(horizon: int | None = None) -> TabularMDP:
    """Sutton & Barto (2018), Example 13.1: the short corridor with switched actions.

    States 0, 1, 2 are non-terminal, 3 is the goal; reward -1 per step.
    Action 0 = right, 1 = left; in state 1 the actions are reversed.  All
    states share the features phi(s, right) = [1, 0], phi(s, left) = [0, 1], so
    the policy can only choose p = Pr[right], and v(p) = (2p - 4) / (p(1 - p)):
    best p = 2 - sqrt(2), v* = -11.657.
    """
    S, A = 4, 2
    P = torch.zeros(S, A, S, dtype=F64)
    P[0, 0, 1], P[0, 1, 0] = 1, 1  # left at the wall stays put
    P[1, 0, 0], P[1, 1, 2] = 1, 1  # reversed
    P[2, 0, 3], P[2, 1, 1] = 1, 1
    P[3, :, 3] = 1
    r = torch.full((S, A), -1.0, dtype=F64)
    r[3] = 0.0
    rho0 = torch.tensor([1.0, 0, 0, 0], dtype=F64)
    terminal = torch.tensor([False, False, False, True])
    phi = torch.zeros(S, A, 2, dtype=F64)
    phi[:, 0, 0] = 1
    phi[:, 1, 1] = 1
    return TabularMDP(
        P,
        r,
        rho0,
        terminal,
        phi,
        gamma=1.0,
        horizon=horizon,
        name="short_corridor",
        state_names=("s0", "s1 (reversed)", "s2", "goal"),
        action_names=("right", "left"),
    )


GRID_ACTIONS = ("N", "E", "S", "W")


def aliased_gridworld(horizon: int | None = 20) -> TabularMDP:
    """Silver's aliased grid world (lecture §9.1, Fig. 9.1).

    A top row of 5 cells (0..4); below columns 0, 2, 4 lie skull (-1), gold (+1)
    and skull (-1), which end the episode.  Start: uniformly in a top cell.
    Moving into a wall stays put; reward 0 otherwise.  Features are the walls
    around the agent (N, E, S, W) crossed with the action, phi(s, a) = walls(s)
    (x) e_a in R^16, so cells 1 and 3 (walls N and S) are aliased: a
    deterministic policy is stuck from one side, the best stochastic one moves
    E or W with probability 1/2 there.
    """
    top, skull_l, gold, skull_r = 5, 5, 6, 7
    S, A = 8, 4
    below = {0: skull_l, 2: gold, 4: skull_r}
    P = torch.zeros(S, A, S, dtype=F64)
    walls = torch.zeros(S, 4, dtype=F64)
    for col in range(top):
        nxt = {
            0: col,  # N: wall everywhere on the top row
            1: min(col + 1, top - 1),
            2: below.get(col, col),
            3: max(col - 1, 0),
        }
        for a, next_s in nxt.items():
            P[col, a, next_s] = 1
            walls[col, a] = float(next_s == col)
    for s in (skull_l, gold, skull_r):
        P[s, :, s] = 1
    r = torch.zeros(S, A, S, dtype=F64)
    r[:, :, skull_l] = -1
    r[:, :, skull_r] = -1
    r[:, :, gold] = 1
    for s in (skull_l, gold, skull_r):
        r[s] = 0
    rho0 = torch.zeros(S, dtype=F64)
    rho0[:top] = 1 / top
    terminal = torch.zeros(S, dtype=torch.bool)
    terminal[top:] = True
    phi = torch.einsum("sw,ab->sawb", walls, torch.eye(A, dtype=F64)).reshape(S, A, 4 * A)
    return TabularMDP(
        P,
        r,
        rho0,
        terminal,
        phi,
        gamma=1.0,
        horizon=horizon,
        name="aliased_gridworld",
        state_names=("c0", "c1", "c2", "c3", "c4", "skull_left", "gold", "skull_right"),
        action_names=GRID_ACTIONS,
    )


def garnet(
    n_states: int = 20,
    n_actions: int = 4,
    branching: int = 3,
    n_features: int = 8,
    gamma: float = 0.9,
    horizon: int | None = 30,
    seed: int = 0,
) -> TabularMDP:
    """A random 'Garnet' MDP (Archibald et al. 1995; Bhatnagar et al. 2009).

    Each (s, a) reaches ``branching`` random next states with Dirichlet(1)
    probabilities; rewards r(s, a) ~ N(0, 1); start uniform; no terminal
    states (discounted, cut at ``horizon``).  Features phi(s, a) ~ N(0, I_d),
    so with d < S*A the policy class is a genuine linear restriction.
    """
    if not 1 <= branching <= n_states:
        raise ValueError(f"garnet: branching must be in [1, n_states={n_states}], got {branching}")
    g = torch.Generator().manual_seed(seed)
    P = torch.zeros(n_states, n_actions, n_states, dtype=F64)
    for s in range(n_states):
        for a in range(n_actions):
            nxt = torch.randperm(n_states, generator=g)[:branching]
            p = -torch.log(torch.rand(branching, generator=g, dtype=F64))  # Exp(1)/sum = Dirichlet(1)
            P[s, a, nxt] = p / p.sum()
    r = torch.randn(n_states, n_actions, generator=g, dtype=F64)
    rho0 = torch.full((n_states,), 1.0 / n_states, dtype=F64)
    terminal = torch.zeros(n_states, dtype=torch.bool)
    phi = torch.randn(n_states, n_actions, n_features, generator=g, dtype=F64)
    return TabularMDP(P, r, rho0, terminal, phi, gamma=gamma, horizon=horizon, name=f"garnet_d{n_features}")


def lqr(n: int = 3, m: int = 2, sigma: float = 0.5, gamma: float = 0.95, horizon: int = 20, seed: int = 0) -> LQR:
    """A seeded LQR task with a linear Gaussian policy u ~ N(-K x, sigma^2 I) (lecture §9.2; theta = vec K).

    Not tabular: its exact J and gradient come from :mod:`pglab.mdp.lqr`, and only
    the estimators that apply to Gaussian policies run on it.
    """
    return dataclasses.replace(random_lqr(n=n, m=m, seed=seed, sigma=sigma, gamma=gamma, horizon=horizon), name="lqr")


MDPS: dict[str, Callable[..., TabularMDP | LQR]] = {
    "short_corridor": short_corridor,
    "aliased_gridworld": aliased_gridworld,
    "garnet": garnet,
    "lqr": lqr,
    "frozen_lake_4x4": gymnasium_mdps.frozen_lake_4x4,
    "frozen_lake_8x8": gymnasium_mdps.frozen_lake_8x8,
    "cliff_walking": gymnasium_mdps.cliff_walking,
    "taxi": gymnasium_mdps.taxi,
}


ENTRY_POINT_GROUP = "pglab.mdps"
FILE = "file"
"""The built-in name of the builder that reads a .npz of TabularMDP arrays (argument ``path``)."""


def file(path: str) -> TabularMDP:
    """The TabularMDP stored in the .npz ``path`` (arrays and checks: :mod:`pglab.mdp.npz`)."""
    from pglab.mdp.npz import load_npz

    return load_npz(path)


def builtin_names() -> list[str]:
    """The names :func:`get_builder` knows without importing anything: ``MDPS`` and ``file``."""
    return [*MDPS, FILE]


def get_builder(name: str) -> Callable[..., TabularMDP | LQR]:
    """The builder called ``name``: built-in (``MDPS``, ``file``), ``module:attr`` or an entry point of ``pglab.mdps``.

    A builder is any callable whose keyword arguments are the keys an env entry of
    params may set and which returns a TabularMDP (or an LQR).  An unknown or bad
    name raises :class:`pglab.plugins.UnknownName` (a KeyError) naming it, why,
    and the built-in names.
    """
    from pglab import plugins

    builtins = {**MDPS, FILE: file}
    found = plugins.resolve(name, builtins, ENTRY_POINT_GROUP, "MDP")
    return plugins.check_callable(found, name, "MDP builder", builtins)


def builder_source(name: str) -> str | None:
    """The file defining a plugin builder (None for the built-in ones), for unit fingerprints."""
    from pglab import plugins

    builtins = {**MDPS, FILE: file}
    found = plugins.resolve(name, builtins, ENTRY_POINT_GROUP, "MDP")
    return None if found.origin == plugins.BUILT_IN else found.source


def make(name: str, **kwargs) -> TabularMDP | LQR:
    """Build an MDP by any name :func:`get_builder` takes; an unknown name lists the built-in ones."""
    mdp = get_builder(name)(**kwargs)
    if not hasattr(mdp, "n_features"):
        raise TypeError(f"MDP builder {name!r} returned a {type(mdp).__name__}, not a TabularMDP or LQR")
    return mdp
