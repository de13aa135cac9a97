"""A plugin MDP builder for pglab: a chain of ``n_states`` states, the last one the goal.

States 0 .. n-2 are alive, n-1 is terminal.  Action 0 (right) moves one state
right with probability 1 - slip and stays with probability slip; action 1 (left)
moves one state left (state 0 stays).  Reward -1 per step until the goal; the
episode starts in state 0.  Every state has the same encoding phi(s, right) = [1, 0],
phi(s, left) = [0, 1], so the policy chooses one probability of going right.

Name it in params by import path (``mdp: "pglab_custom_mdp:chain"``, this folder on
PYTHONPATH) or, once ``pip install``-ed, by its entry-point name ``chain``; its
keyword arguments are the keys an env entry may set.  ``make_npz.py`` writes the
same MDP as a ``.npz`` for ``mdp: file``.
"""

from __future__ import annotations

import torch

from pglab.mdp import TabularMDP


def chain(n_states: int = 4, slip: float = 0.1, horizon: int = 20) -> TabularMDP:
    """The slippery chain: n_states - 1 alive states, then the goal (see the module docstring)."""
    if n_states < 2:
        raise ValueError(f"chain: n_states must be >= 2, got {n_states}")
    if not 0.0 <= slip < 1.0:
        raise ValueError(f"chain: slip must be in [0, 1), got {slip}")
    f64 = torch.float64
    S, A, goal = n_states, 2, n_states - 1
    P = torch.zeros(S, A, S, dtype=f64)
    for s in range(goal):
        P[s, 0, s + 1] += 1 - slip
        P[s, 0, s] += slip
        P[s, 1, max(s - 1, 0)] = 1
    P[goal, :, goal] = 1
    r = torch.full((S, A), -1.0, dtype=f64)
    r[goal] = 0.0
    rho0 = torch.zeros(S, dtype=f64)
    rho0[0] = 1
    terminal = torch.zeros(S, dtype=torch.bool)
    terminal[goal] = True
    phi = torch.zeros(S, A, 2, dtype=f64)
    phi[:, 0, 0] = phi[:, 1, 1] = 1
    return TabularMDP(P, r, rho0, terminal, phi, gamma=1.0, horizon=horizon, name=f"chain{n_states}")
