"""Exact J of many policies at once, and first-passage statistics of one policy.

:func:`J_batch` is :func:`pglab.mdp.exact.J` for a batch of thetas [R, d] (R
learners at their own iterates) or of arbitrary policies pi [R, S, A]
(deterministic or epsilon-greedy ones are not log-linear): the same backward
recursion (finite T) or linear solve (T = None), batched.  It is checked
against the single-policy solver in the tests.

:func:`first_passage` gives, per start state, the probability of entering a
goal state within T steps and the mean number of steps given that it is
entered: the exact "success rate" and "steps to the goal" of §9.1.
"""

from __future__ import annotations

import numpy as np
import torch

from pglab.mdp.tabular import TabularMDP


def policies(mdp: TabularMDP, thetas: torch.Tensor) -> torch.Tensor:
    """pi [R, S, A] = softmax(phi . theta_r) for thetas [R, d]."""
    return torch.softmax(torch.einsum("sad,rd->rsa", mdp.phi.to(torch.float64), thetas.to(torch.float64)), -1)


def V_batch(mdp: TabularMDP, pi: torch.Tensor) -> torch.Tensor:
    """V [R, S] at t = 0 of policies pi [R, S, A] (horizon T, or stationary if T is None)."""
    alive = (~mdp.terminal).to(torch.float64)
    P_alive = mdp.P.to(torch.float64) * alive
    R = mdp.R.to(torch.float64)
    if mdp.horizon is None:
        P_pi = torch.einsum("rsa,sax->rsx", pi, P_alive) * alive[:, None]
        R_pi = (pi * R).sum(-1) * alive
        system_matrix = torch.eye(mdp.n_states, dtype=torch.float64) - mdp.gamma * P_pi
        return torch.linalg.solve(system_matrix, R_pi.unsqueeze(-1)).squeeze(-1)
    V = torch.zeros(pi.shape[0], mdp.n_states, dtype=torch.float64)
    for _ in range(mdp.horizon):
        Q = R + mdp.gamma * torch.einsum("sax,rx->rsa", P_alive, V)
        V = (pi * Q).sum(-1) * alive
    return V


def J_batch(mdp: TabularMDP, thetas: torch.Tensor | None = None, pi: torch.Tensor | None = None) -> np.ndarray:
    """J [R] of thetas [R, d] (log-linear) or of policies pi [R, S, A]."""
    if pi is None:
        if thetas is None:
            raise ValueError("J_batch needs thetas or pi")
        pi = policies(mdp, thetas)
    V = V_batch(mdp, pi.to(torch.float64))
    return (V @ mdp.rho0.to(torch.float64)).numpy()


def first_passage(mdp: TabularMDP, pi: torch.Tensor, goal: list[int]) -> dict[str, np.ndarray]:
    """Per start state s: Pr[enter a goal state within T steps | s_0 = s] and E[steps | entered].

    Args:
        pi: [S, A] policy.
        goal: goal states (terminal).
    Returns:
        ``success`` [S] and ``steps`` [S] (nan where success is 0).
    """
    T = mdp.horizon
    if T is None:
        raise ValueError(f"{mdp.name}: first_passage needs a finite horizon")
    alive = (~mdp.terminal).to(torch.float64)
    P_pi = torch.einsum("sa,sax->sx", pi.to(torch.float64), mdp.P.to(torch.float64))
    g = torch.zeros(mdp.n_states, dtype=torch.float64)
    g[goal] = 1.0
    state_dist = (
        torch.eye(mdp.n_states, dtype=torch.float64) * alive
    )  # row s: distribution of s_t given s_0 = s, still running
    success = torch.zeros(mdp.n_states, dtype=torch.float64)
    steps = torch.zeros(mdp.n_states, dtype=torch.float64)
    for t in range(1, T + 1):
        nxt = state_dist @ P_pi
        hit = nxt @ g  # entered the goal at step t
        success += hit
        steps += t * hit
        state_dist = nxt * alive
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_steps = np.where(success.numpy() > 0, steps.numpy() / success.numpy(), np.nan)
    return {"success": success.numpy(), "steps": mean_steps}
