"""The noise floor of the value net's MSE: how well could any v(s) predict a self-play outcome?

v_theta regresses the outcome z = ±1 of one self-play game (Silver et al. 2016,
Methods "Reinforcement learning of value networks"). With v*(s) = E[z | s], the
expected outcome from s under the self-play policies (p_rho after move U, as in
``value_data``), every predictor v has

    E[(z - v(s))^2] = E[(z - v*(s))^2] + E[(v*(s) - v(s))^2]
                    = E[1 - v*(s)^2]   + E[(v*(s) - v(s))^2]

(z^2 = 1 and Var(z | s) = 1 - v*(s)^2), so the floor E[1 - v*(s)^2] is the
best test MSE there is, and MSE_test - floor is what the net still misses.

Estimate per position: M independent continuations from s, z_1 .. z_M for the
player to move at s, v_hat = mean_j z_j. Since E[v_hat] = v* and
Var(v_hat) = (1 - v*^2) / M,

    E[v_hat^2] = v*^2 + (1 - v*^2) / M
    E[1 - v_hat^2] = (1 - v*^2) (1 - 1/M)

so  f_hat(s) = (1 - v_hat^2) M / (M - 1)  is unbiased for 1 - v*(s)^2 (M >= 2;
with M = 2 it is 2 when the two outcomes differ and 0 when they agree). The
floor is the mean of f_hat over independent positions (one per game), with a
normal 95% interval from their standard deviation.

A draw (z = 0) has z^2 = 0, not 1; with a fractional komi there is none.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from pglab.go.training.rl_selfplay import HistoryGoEnv, MixedPolicy, game_results, play


class ContinuationEnv(HistoryGoEnv):
    """``HistoryGoEnv`` whose reset puts game i in the position reached by ``moves[i]`` (-1 = padding)."""

    def __init__(self, moves: np.ndarray, board_size: int, komi: float, history: int = 4):
        self.start_moves = [[int(a) for a in row if a >= 0] for row in np.asarray(moves, dtype=np.int64)]
        super().__init__(len(self.start_moves), board_size, komi, history)

    def _reset(self, tensordict=None, **kwargs):
        out = super()._reset(tensordict, **kwargs)
        for i, seq in enumerate(self.start_moves):
            state = self.game.new_initial_state()
            for a in seq:
                state.apply_action(a)
            if state.is_terminal():
                raise ValueError(f"continuation {i}: the moves end the game, no position to continue from")
            self.states[i] = state
        done = torch.zeros_like(out["done"])
        return out.update({**self._observe(), "done": done, "terminated": done.clone()})


def continuations(
    rho: nn.Module, moves: np.ndarray, per_position: int, board_size: int, komi: float, seed: int, bins: int = 4
) -> np.ndarray:
    """z int8 (P, M): M = ``per_position`` games of p_rho against itself from each of P positions, played at once.

    z[p, j] = ±1 is the outcome for the player to move in position p (0 for a
    draw); row p of ``moves`` holds the actions leading to it.
    """
    if per_position < 1:
        raise ValueError(f"per_position must be >= 1, got {per_position}")
    moves = np.asarray(moves, dtype=np.int64)
    gen = torch.Generator().manual_seed(seed)
    env = ContinuationEnv(np.repeat(moves, per_position, axis=0), board_size, komi, history=bins)
    trajectory = play(env, MixedPolicy(env, [rho], lambda t: torch.zeros(t.shape[0], dtype=torch.int64), gen, bins))
    winner, _ = game_results(trajectory)
    z = trajectory["to_play"][:, 0, 0].to(torch.int64) * winner
    return z.numpy().astype(np.int8).reshape(len(moves), per_position)


def floor_terms(z: np.ndarray) -> np.ndarray:
    """f_hat(s) = (1 - v_hat^2) M / (M - 1) per row of z (P, M), unbiased for 1 - v*(s)^2 (module docstring)."""
    z = np.asarray(z, dtype=np.float64)
    n_continuations = z.shape[1]
    if n_continuations < 2:
        raise ValueError(f"the floor needs at least 2 continuations per position, got {n_continuations}")
    v_hat = z.mean(1)
    return (1.0 - v_hat**2) * n_continuations / (n_continuations - 1)


def mean_ci(values: np.ndarray) -> dict:
    """Mean of independent terms with a normal 95% interval: m +- 1.96 sd / sqrt(n)."""
    values = np.asarray(values, dtype=np.float64)
    n = len(values)
    if n == 0:
        raise ValueError("no values to average")
    mean = float(values.mean())
    std_error = float(values.std(ddof=1) / np.sqrt(n)) if n > 1 else float("nan")
    return {"value": mean, "lo": mean - 1.96 * std_error, "hi": mean + 1.96 * std_error, "se": std_error, "n": n}


def noise_floor(z: np.ndarray) -> dict:
    """The floor E[1 - v*(s)^2] over the positions of z (P, M), with its 95% interval and M."""
    return {**mean_ci(floor_terms(z)), "continuations": int(np.asarray(z).shape[1])}
