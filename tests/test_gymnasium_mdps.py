"""Gymnasium's toy-text MDPs converted exactly (docs/DESIGN.md, *Gymnasium's exact MDPs*).

Two checks per MDP: the arrays reproduce ``env.unwrapped.P`` outcome by outcome
(probabilities summed per next state, expected rewards, terminal states absorbing
with reward 0, gymnasium's start distribution), and Monte-Carlo returns of
gymnasium's *own* env (``gymnasium.make``, its ``TimeLimit`` at the horizon) under
the same softmax policy lie within Z standard errors of the exact J.
"""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
import torch

from pglab.mdp import exact, library
from pglab.mdp.gymnasium_mdps import GYMNASIUM_IDS, from_transitions

Z = 3.5
"""Two-sided z of the MC test: a false alarm has probability 4.7e-4 per MDP."""

CASES = {
    # label: (registry name, gymnasium.make id, make kwargs)
    "frozen_lake_4x4": ("frozen_lake_4x4", "FrozenLake-v1", {"map_name": "4x4", "is_slippery": True}),
    "frozen_lake_8x8": ("frozen_lake_8x8", "FrozenLake-v1", {"map_name": "8x8", "is_slippery": True}),
    "cliff_walking": ("cliff_walking", GYMNASIUM_IDS["cliff_walking"], {}),
    "taxi": ("taxi", GYMNASIUM_IDS["taxi"], {}),
}


@pytest.fixture(scope="module", params=sorted(CASES))
def case(request):
    name, env_id, kwargs = CASES[request.param]
    return library.make(name), gymnasium.make(env_id, **kwargs).unwrapped


def test_conversion_reproduces_gymnasium_outcomes(case):
    mdp, env = case
    S, A = mdp.n_states, mdp.n_actions
    assert (env.observation_space.n, env.action_space.n) == (S, A)
    assert torch.allclose(mdp.P.sum(-1), torch.ones(S, A, dtype=mdp.P.dtype), atol=1e-12)
    assert np.allclose(mdp.rho0.numpy(), env.initial_state_distrib)
    entered_terminated = {s2 for s in env.P for a in env.P[s] for p, s2, _, t in env.P[s][a] if t and p > 0}
    assert set(np.flatnonzero(mdp.terminal.numpy()).tolist()) == entered_terminated
    P, R_exact, r = mdp.P.numpy(), mdp.R.numpy(), mdp.r.numpy()
    for s in range(S):
        if s in entered_terminated:  # absorbing, reward 0
            assert (P[s, :, s] == 1).all() and (r[s] == 0).all()
            continue
        for a in range(A):
            P_row = np.zeros(S)
            R = 0.0
            for p, s2, reward, _ in env.P[s][a]:
                P_row[s2] += p
                R += p * reward
            assert np.allclose(P[s, a], P_row, atol=1e-12), (s, a)
            assert abs(R_exact[s, a] - R) < 1e-9, (s, a)


def test_known_structure():
    lake = library.make("frozen_lake_8x8")
    desc = gymnasium.make("FrozenLake-v1", map_name="8x8").unwrapped.desc.ravel()
    assert lake.terminal.numpy().tolist() == [c in (b"H", b"G") for c in desc]
    assert lake.horizon == 200 and lake.gamma == 1.0
    cliff = library.make("cliff_walking")
    assert np.flatnonzero(cliff.terminal.numpy()).tolist() == [47]  # the goal (3, 11)
    start = 36  # (3, 0)
    assert float(cliff.P[start, 1, start]) == 1.0 and float(cliff.r[start, 1, start]) == -100.0  # into the cliff
    assert library.make("taxi").terminal.sum() == 4  # delivered at each of the 4 destinations
    coords = library.make("frozen_lake_8x8", features="coordinates")
    assert coords.n_features == (8 + 8) * 4 and torch.equal(coords.P, lake.P)


def test_bad_transition_table_names_the_state():
    # state 1 entered terminated from state 0 and alive from state 2 (which state 0 reaches)
    P = {
        0: {0: [(0.5, 1, 0.0, True), (0.5, 2, 0.0, False)]},
        1: {0: [(1.0, 1, 0.0, True)]},
        2: {0: [(1.0, 1, 0.0, False)]},
    }
    phi = torch.ones(3, 1, 1, dtype=torch.float64)
    with pytest.raises(ValueError, match="state 1 is entered both terminated and not"):
        from_transitions(P, [1.0, 0.0, 0.0], 1.0, 10, phi, "bad")
    with pytest.raises(ValueError, match="features must be one of"):
        library.make("cliff_walking", features="pixels")


def _theta(mdp, seed: int) -> torch.Tensor:
    """0.5 N(0, I), tilted towards S and E on FrozenLake so that the goal is reached often enough to test J."""
    theta = 0.5 * torch.randn(mdp.n_features, generator=torch.Generator().manual_seed(seed), dtype=torch.float64)
    if mdp.name.startswith("frozen_lake"):
        theta = theta.view(mdp.n_states, mdp.n_actions)
        theta[:, 1:3] += 2.0  # one-hot features: theta[s, a]; actions W, S, E, N
        theta = theta.flatten()
    return theta


def _mc_returns(env_id: str, kwargs: dict, mdp, theta: torch.Tensor, episodes: int, seed: int) -> np.ndarray:
    """Discounted returns sum_{t<T} gamma^t r_t of gymnasium's own env, truncated by its TimeLimit at T."""
    pi = torch.softmax(torch.einsum("sad,d->sa", mdp.phi, theta), -1).numpy()
    cdf = np.cumsum(pi, -1)
    env = gymnasium.make(env_id, max_episode_steps=mdp.horizon, **kwargs)
    rng = np.random.default_rng(seed)
    out = np.empty(episodes)
    for n in range(episodes):
        s, _ = env.reset(seed=seed + n)
        G, discount, done = 0.0, 1.0, False
        while not done:
            a = min(int(np.searchsorted(cdf[s], rng.random(), side="right")), mdp.n_actions - 1)
            s, reward, terminated, truncated, _ = env.step(a)
            G += discount * float(reward)
            discount *= mdp.gamma
            done = terminated or truncated
        out[n] = G
    return out


@pytest.mark.parametrize("label", sorted(CASES))
def test_gymnasium_monte_carlo_within_ci_of_exact_J(label):
    name, env_id, kwargs = CASES[label]
    mdp = library.make(name)
    theta = _theta(mdp, seed=7)
    J = float(exact.J(mdp, theta))
    # FrozenLake's episodes are short (holes): more of them, for power on a success probability
    G = _mc_returns(env_id, kwargs, mdp, theta, episodes=2000 if "frozen" in name else 400, seed=11)
    se = G.std(ddof=1) / np.sqrt(len(G))
    assert se > 0, f"{label}: the returns do not vary: the test would have no power"
    print(f"{label}: MC {G.mean():.4f} +- {se:.4f} (n = {len(G)}), exact J {J:.4f}")
    assert abs(G.mean() - J) <= Z * se, f"{label}: MC {G.mean():.4f} +- {se:.4f} vs exact J {J:.4f}"
