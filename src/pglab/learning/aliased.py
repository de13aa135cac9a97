"""Stochastic vs deterministic policies under aliasing (lecture §9.1, Silver's aliased grid world).

A policy that reads only the observation phi(s, .) must act the same in
aliased states.  :func:`enumerate_deterministic` lists every deterministic
observation -> action map (A^C of them for C observation classes), evaluates
each exactly (:func:`pglab.learning.exact_batch.first_passage`) and returns
the best; :func:`realize` builds a log-linear theta whose greedy action is
that map, so the exact solver (:func:`pglab.mdp.exact.J` at c * theta, c
large) can cross-check the enumeration.  :func:`q_learning` is tabular
epsilon-greedy Q-learning on the observation classes (what a value-based
agent with these features learns), batched over seeds.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import torch

from pglab.learning.exact_batch import J_batch, first_passage
from pglab.learning.sb_reinforce import observation_classes
from pglab.mdp.tabular import TabularMDP


def class_policy(mdp: TabularMDP, action_probs: np.ndarray) -> torch.Tensor:
    """pi [S, A] from per-class action probabilities [C, A] (terminal rows are irrelevant)."""
    cls = observation_classes(mdp)
    return torch.as_tensor(np.asarray(action_probs, np.float64)[cls])


def live_classes(mdp: TabularMDP) -> list[int]:
    """Observation classes of non-terminal states (the ones a policy must decide)."""
    cls = observation_classes(mdp)
    return sorted({int(cls[s]) for s in range(mdp.n_states) if not bool(mdp.terminal[s])})


@dataclass(frozen=True)
class DeterministicResult:
    """The best deterministic policy and how all of them did.

    Attributes:
        actions: class -> action of the best map.
        success: per-state success probability of the best map [S].
        steps: per-state mean steps to the goal given success [S].
        J: its exact J.
        n_policies: how many maps were enumerated.
        success_rates: rho0-weighted success of every map.
    """

    actions: dict[int, int]
    success: np.ndarray
    steps: np.ndarray
    J: float
    n_policies: int
    success_rates: np.ndarray


def enumerate_deterministic(mdp: TabularMDP, goal: list[int]) -> DeterministicResult:
    """Every deterministic map from observation classes to actions, evaluated exactly; the best by success rate.

    Ties are broken by J, then by fewer mean steps.
    """
    classes = live_classes(mdp)
    n_cls = int(observation_classes(mdp).max()) + 1
    rho0 = mdp.rho0.numpy()
    best: tuple[dict, dict, float] | None = None
    best_key: tuple[float, float, float] | None = None
    rates: list[float] = []
    for choice in itertools.product(range(mdp.n_actions), repeat=len(classes)):
        probs = np.full((n_cls, mdp.n_actions), 1.0 / mdp.n_actions)
        for obs_class, a in zip(classes, choice):
            probs[obs_class] = np.eye(mdp.n_actions)[a]
        pi = class_policy(mdp, probs)
        passage = first_passage(mdp, pi, goal)
        rate = float(rho0 @ passage["success"])
        J = float(J_batch(mdp, pi=pi[None])[0])
        mean_steps = float(np.nanmean(np.where(rho0 > 0, passage["steps"], np.nan))) if rate > 0 else np.inf
        rates.append(rate)
        key = (rate, J, -mean_steps)
        if best_key is None or key > best_key:
            best_key = key
            best = (dict(zip(classes, choice)), passage, J)
    assert best is not None  # product() yields at least one choice (the empty one)
    actions, passage, J = best
    return DeterministicResult(actions, passage["success"], passage["steps"], J, len(rates), np.array(rates))


def realize(mdp: TabularMDP, actions: dict[int, int], scale: float = 40.0) -> torch.Tensor:
    """A theta whose log-linear policy is within e^-scale of the deterministic map ``actions``.

    Solves phi(s, a) . theta = 1[a = actions[class(s)]] on the non-terminal states by
    least squares and checks the fit is exact (the features can express the map).
    """
    cls = observation_classes(mdp)
    rows, target = [], []
    for s in range(mdp.n_states):
        if bool(mdp.terminal[s]):
            continue
        for a in range(mdp.n_actions):
            rows.append(mdp.phi[s, a].numpy())
            target.append(float(a == actions[int(cls[s])]))
    features, y = np.array(rows), np.array(target)
    theta, *_ = np.linalg.lstsq(features, y, rcond=None)
    if np.abs(features @ theta - y).max() > 1e-8:
        raise ValueError(f"{mdp.name}: the features cannot express the deterministic map {actions}")
    return torch.as_tensor(scale * theta)


@dataclass(frozen=True)
class QLearningRun:
    """Q [R, C, A] after E episodes of each of R seeds, and the returns on the way [R, E]."""

    Q: np.ndarray
    returns: np.ndarray


def q_learning(mdp: TabularMDP, episodes: int, runs: int, alpha: float, epsilon: float, seed: int) -> QLearningRun:
    """Tabular epsilon-greedy Q-learning on the observation classes (Watkins), R seeds in lockstep.

    Q(o, a) <- Q(o, a) + alpha (r + gamma max_b Q(o', b) - Q(o, a)), with no
    bootstrap on entering a terminal state.  Ties in argmax go to the lowest action.
    """
    rng = np.random.default_rng(seed)
    cls = observation_classes(mdp)
    n_classes, A, S = int(cls.max()) + 1, mdp.n_actions, mdp.n_states
    P_cdf = np.cumsum(mdp.P.numpy(), -1)
    P_cdf[..., -1] = 1.0
    rho_cdf = np.cumsum(mdp.rho0.numpy())
    rho_cdf[-1] = 1.0
    r_sas, terminal, T = mdp.r.numpy(), mdp.terminal.numpy(), mdp.horizon
    if T is None:
        raise ValueError(f"{mdp.name}: Q-learning's episodes need a finite horizon")
    Q = np.zeros((runs, n_classes, A))
    idx = np.arange(runs)
    returns = np.zeros((runs, episodes))
    for episode in range(episodes):
        s = np.searchsorted(rho_cdf, rng.random(runs), side="right")
        alive = ~terminal[s]
        for _ in range(T):
            if not alive.any():
                break
            obs = cls[s]
            greedy = Q[idx, obs].argmax(-1)
            explore = rng.random(runs) < epsilon
            a = np.where(explore, rng.integers(0, A, runs), greedy)
            next_s = np.minimum((rng.random((runs, 1)) > P_cdf[s, a]).sum(-1), S - 1)
            r = r_sas[s, a, next_s]
            target = r + mdp.gamma * np.where(terminal[next_s], 0.0, Q[idx, cls[next_s]].max(-1))
            Q[idx, obs, a] += np.where(alive, alpha * (target - Q[idx, obs, a]), 0.0)
            returns[:, episode] += np.where(alive, r, 0.0)
            s = np.where(alive, next_s, s)
            alive = alive & ~terminal[next_s]
    return QLearningRun(Q=Q, returns=returns)


def epsilon_greedy_probs(Q: np.ndarray, epsilon: float) -> np.ndarray:
    """[C, A] action probabilities of the epsilon-greedy policy of Q [C, A] (ties to the lowest action)."""
    n_classes, A = Q.shape
    probs = np.full((n_classes, A), epsilon / A)
    probs[np.arange(n_classes), Q.argmax(-1)] += 1 - epsilon
    return probs
