"""Sutton & Barto's REINFORCE (§13.3) and REINFORCE with baseline (§13.4), batched over runs.

The algorithms of S&B Figs. 13.1 and 13.2 (lecture §9.4), exactly as in the
book's boxes: one episode S_0, A_0, R_1, ... is generated with the current
theta, then for each step t = 0 ... T-1, in order,

    G     = sum_{k=t+1}^{T} gamma^{k-t-1} R_k
    delta = G - v(S_t; w)                       (delta = G without a baseline)
    w     = w + alpha_w delta grad v(S_t; w)
    theta = theta + alpha gamma^t delta grad log pi(A_t | S_t; theta),

where grad log pi = phi(s, a) - sum_b pi(b|s) phi(s, b) is evaluated at the
*current* theta (it changes within the episode's updates).  The baseline is
linear in a one-hot encoding of the observation class (states with identical
phi rows share one weight), so on the short corridor it is the single scalar
the book uses.

R independent runs advance in lockstep as arrays [R, ...].  This is
vectorised numpy rather than a TorchRL Collector: each update consumes one
episode, and one Collector batch of R = 40 episodes (frames = R x a 200-step
cap) took 1.0 s against 0.25 s for the numpy episode *and* all its per-step
updates (4x, ``benchmarks/learning_sb.py``, on a loaded machine); the
Collector also needs a cap, which the book's episodes do not have.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pglab.mdp.tabular import TabularMDP


@dataclass(frozen=True)
class SBRun:
    """Results of R runs of E episodes.

    Attributes:
        returns: [R, E] undiscounted total reward of each episode (S&B's y axis).
        lengths: [R, E] steps of each episode.
        truncated: episodes cut at ``max_steps`` (should be 0).
        theta: [R, E + 1, d] theta before each episode and after the last one.
    """

    returns: np.ndarray
    lengths: np.ndarray
    truncated: int
    theta: np.ndarray


def observation_classes(mdp: TabularMDP) -> np.ndarray:
    """class[s]: index of s's phi rows among the distinct ones (aliased states share a class)."""
    rows = mdp.phi.numpy().reshape(mdp.n_states, -1)
    _, cls = np.unique(rows, axis=0, return_inverse=True)
    return cls.reshape(-1)


def reinforce(
    mdp: TabularMDP,
    theta0: np.ndarray,
    alpha: float | np.ndarray,
    episodes: int,
    runs: int,
    seed: int,
    alpha_w: float | np.ndarray = 0.0,
    max_steps: int = 1000,  # cap when mdp.horizon is None
    min_prob: float = 0.0,
) -> SBRun:
    """R runs of S&B REINFORCE (``alpha_w`` = 0) or REINFORCE with baseline (``alpha_w`` > 0).

    ``alpha`` and ``alpha_w`` may be arrays [R], one step size per run, so that
    several configurations (Fig. 13.1's three alphas and Fig. 13.2's baseline)
    share one lockstep batch: the loops cost per step, not per run.  With
    alpha_w = 0 the baseline stays 0 and delta = G (plain REINFORCE).

    ``min_prob`` > 0 floors every action probability as the book's companion
    code does for Figs. 13.1-13.2 (Zhang's ``short_corridor.py``: epsilon = 0.05,
    the clipped pmf in both the sampling and grad log pi): without it a large
    alpha can drive Pr[right] to 0, where episodes never end.
    """
    rng = np.random.default_rng(seed)
    phi = mdp.phi.numpy().astype(np.float64)  # [S, A, d]
    S, A, n_features = phi.shape
    P_cdf = np.cumsum(mdp.P.numpy(), -1)
    P_cdf[..., -1] = 1.0
    R_sas = mdp.r.numpy()
    rho_cdf = np.cumsum(mdp.rho0.numpy())
    rho_cdf[-1] = 1.0
    terminal = mdp.terminal.numpy()
    cls = observation_classes(mdp)
    gamma = mdp.gamma
    theta = np.broadcast_to(np.asarray(theta0, np.float64), (runs, n_features)).copy()
    alpha = np.broadcast_to(np.asarray(alpha, np.float64), (runs,))
    alpha_w = np.broadcast_to(np.asarray(alpha_w, np.float64), (runs,))
    baseline_w = np.zeros((runs, cls.max() + 1))
    idx = np.arange(runs)
    returns = np.zeros((runs, episodes))
    lengths = np.zeros((runs, episodes), dtype=np.int64)
    thetas = np.zeros((runs, episodes + 1, n_features))
    truncated = 0

    phi_flat = phi.reshape(S * A, n_features).T  # one matmul gives every state's logits

    def softmax(logits: np.ndarray) -> np.ndarray:
        exps = np.exp(logits - logits.max(-1, keepdims=True))
        pi = exps / exps.sum(-1, keepdims=True)
        return _floor(pi, min_prob) if min_prob > 0 else pi

    for episode in range(episodes):
        thetas[:, episode] = theta
        # theta is fixed while the episode is generated: one policy table per episode.
        cdf_all = np.cumsum(softmax((theta @ phi_flat).reshape(runs, S, A)), -1)
        s = np.searchsorted(rho_cdf, rng.random(runs), side="right")
        states, actions, rewards, alive_t = [], [], [], []
        alive = ~terminal[s]
        for _ in range(max_steps if mdp.horizon is None else min(max_steps, mdp.horizon)):
            if not alive.any():
                break
            a = np.minimum((rng.random((runs, 1)) > cdf_all[idx, s]).sum(-1), A - 1)
            next_s = np.minimum((rng.random((runs, 1)) > P_cdf[s, a]).sum(-1), S - 1)
            states.append(s)
            actions.append(a)
            rewards.append(np.where(alive, R_sas[s, a, next_s], 0.0))
            alive_t.append(alive)
            s = np.where(alive, next_s, s)
            alive = alive & ~terminal[next_s]
        if mdp.horizon is None:  # a finite horizon is part of the task, not a truncation
            truncated += int(alive.sum())
        rew = np.array(rewards)  # [L, R]
        mask = np.array(alive_t)
        n_steps = rew.shape[0]
        G = np.zeros_like(rew)
        acc = np.zeros(runs)
        for t in range(n_steps - 1, -1, -1):
            acc = rew[t] + gamma * acc
            G[t] = acc
        returns[:, episode] = rew.sum(0)
        lengths[:, episode] = mask.sum(0)
        for t in range(n_steps):
            step_alive = mask[t]
            step_states, step_actions = states[t], actions[t]
            obs_class = cls[step_states]
            delta = G[t] - baseline_w[idx, obs_class]
            baseline_w[idx, obs_class] += np.where(step_alive, alpha_w * delta, 0.0)
            phi_s = phi[step_states]  # [R, A, d]
            pi = softmax(np.einsum("rad,rd->ra", phi_s, theta))  # at the current theta
            psi = phi[step_states, step_actions] - np.einsum("ra,rad->rd", pi, phi_s)
            theta += np.where(step_alive, alpha * gamma**t * delta, 0.0)[:, None] * psi
    thetas[:, episodes] = theta
    return SBRun(returns=returns, lengths=lengths, truncated=truncated, theta=thetas)


def _floor(pi: np.ndarray, eps: float) -> np.ndarray:
    """Zhang's clip for two actions: a probability below eps becomes eps (the other 1 - eps)."""
    if pi.shape[-1] != 2:
        raise ValueError("min_prob is defined (as in the book's code) for two actions only")
    p_first = np.clip(pi[..., 0], eps, 1 - eps)
    return np.stack([p_first, 1 - p_first], -1)


def short_corridor_value(p: float | np.ndarray) -> np.ndarray:
    """S&B Example 13.1: v(p) = (2p - 4) / (p (1 - p)) for p = Pr[right]."""
    p = np.asarray(p, float)
    return (2 * p - 4) / (p * (1 - p))
