"""Matching pennies (lecture §9.1): simultaneous policy gradient and exploitability.

Two log-linear players, pi_i = softmax(theta_i) over {Heads, Tails}; the row
player wins (+1) on a match, the column player on a mismatch (the payoffs are
read from OpenSpiel's ``matrix_mp``).  Each ascends its own expected payoff
u_i = pi_1^T U_i pi_2 at the same time:

    theta_i <- theta_i + eta g_i,   g_i = grad_{theta_i} u_i
            = sum_a pi_i(a) (U_i pi_-i)(a) psi_i(a),   psi_i(a) = e_a - pi_i   (exact),
    g_i_hat = (1/M) sum_m r_i^m psi_i(a_i^m)                                   (sampled, REINFORCE).

Singh, Kearns & Mansour (2000): under infinitesimal gradient ascent the
strategies cycle around the mixed equilibrium (1/2, 1/2) and never converge,
while the time-averaged strategies and payoffs do.  With a finite step the
discrete iterates even spiral outwards.  Exploitability (NashConv) of a
profile is sum_i [max_a u_i(a, pi_-i) - u_i(pi)]; 0 exactly at a Nash
equilibrium.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def payoffs(game: str = "matrix_mp") -> tuple[np.ndarray, np.ndarray]:
    """(U_row, U_col) [2, 2] from an OpenSpiel matrix game."""
    import pyspiel

    g = pyspiel.load_game(game)
    row_payoff = np.array([[g.row_utility(r, col) for col in range(g.num_cols())] for r in range(g.num_rows())])
    col_payoff = np.array([[g.col_utility(r, col) for col in range(g.num_cols())] for r in range(g.num_rows())])
    return row_payoff, col_payoff


def softmax(theta: np.ndarray) -> np.ndarray:
    exps = np.exp(theta - theta.max(-1, keepdims=True))
    return exps / exps.sum(-1, keepdims=True)


def exact_gradients(theta1: np.ndarray, theta2: np.ndarray, U1: np.ndarray, U2: np.ndarray):
    """(g_1, g_2) [R, 2]: each player's exact gradient of its own payoff (policy-gradient theorem)."""
    pi_1, pi_2 = softmax(theta1), softmax(theta2)
    action_values_1 = pi_2 @ U1.T  # (U1 pi_2)(a) for each row action: [R, 2]
    action_values_2 = pi_1 @ U2  # (U2^T pi_1)(b): [R, 2]
    grad_1 = pi_1 * (action_values_1 - (pi_1 * action_values_1).sum(-1, keepdims=True))
    grad_2 = pi_2 * (action_values_2 - (pi_2 * action_values_2).sum(-1, keepdims=True))
    return grad_1, grad_2


def sampled_gradients(theta1, theta2, U1, U2, games: int, rng: np.random.Generator):
    """REINFORCE estimates of (g_1, g_2) from ``games`` sampled plays per run."""
    pi_1, pi_2 = softmax(theta1), softmax(theta2)
    R = pi_1.shape[0]
    action_1 = (rng.random((R, games)) > pi_1[:, :1]).astype(int)
    action_2 = (rng.random((R, games)) > pi_2[:, :1]).astype(int)
    payoff_1, payoff_2 = U1[action_1, action_2], U2[action_1, action_2]
    onehot_1, onehot_2 = np.eye(2)[action_1], np.eye(2)[action_2]  # [R, M, 2]
    grad_1 = (payoff_1[..., None] * (onehot_1 - pi_1[:, None])).mean(1)
    grad_2 = (payoff_2[..., None] * (onehot_2 - pi_2[:, None])).mean(1)
    return grad_1, grad_2


@dataclass(frozen=True)
class PenniesRun:
    """Trajectories of Pr[Heads] of both players.

    Attributes:
        p: [R, T + 1, 2] (row, column) Pr[Heads] at every iterate.
        p_avg: [R, T + 1, 2] running time averages of p.
    """

    p: np.ndarray
    p_avg: np.ndarray

    def dist_to_nash(self, average: bool) -> np.ndarray:
        """[R] Euclidean distance of the last (or time-averaged) iterate to (1/2, 1/2)."""
        x = (self.p_avg if average else self.p)[:, -1]
        return np.linalg.norm(x - 0.5, axis=-1)


def simultaneous_gradient(
    p0: tuple[float, float],
    eta: float,
    iterations: int,
    runs: int = 1,
    games: int | None = None,
    seed: int = 0,
    game: str = "matrix_mp",
) -> PenniesRun:
    """Both players ascend at once from Pr[Heads] = p0; exact gradients if ``games`` is None, else sampled."""
    row_payoff, col_payoff = payoffs(game)
    rng = np.random.default_rng(seed)

    def logits(p):
        return np.tile([np.log(p), np.log(1 - p)], (runs, 1))

    th1, th2 = logits(p0[0]), logits(p0[1])
    traj = np.zeros((runs, iterations + 1, 2))
    traj[:, 0] = [p0[0], p0[1]]
    for t in range(1, iterations + 1):
        if games is None:
            grad_1, grad_2 = exact_gradients(th1, th2, row_payoff, col_payoff)
        else:
            grad_1, grad_2 = sampled_gradients(th1, th2, row_payoff, col_payoff, games, rng)
        th1, th2 = th1 + eta * grad_1, th2 + eta * grad_2
        traj[:, t, 0], traj[:, t, 1] = softmax(th1)[:, 0], softmax(th2)[:, 0]
    avg = np.cumsum(traj, 1) / np.arange(1, iterations + 2)[None, :, None]
    return PenniesRun(p=traj, p_avg=avg)


def nash_conv(p: float, q: float, game: str = "matrix_mp") -> float:
    """sum_i [best-response payoff - payoff] of the profile (Pr[Heads] = p, q); 0 at a Nash equilibrium."""
    row_payoff, col_payoff = payoffs(game)
    x, y = np.array([p, 1 - p]), np.array([q, 1 - q])
    return float((row_payoff @ y).max() - x @ row_payoff @ y + (x @ col_payoff).max() - x @ col_payoff @ y)


def exploitability(p: float, player: int = 0, game: str = "matrix_mp") -> float:
    """What a best-responding opponent gains against one player's Pr[Heads] = p, above the game value (0)."""
    row_payoff, col_payoff = payoffs(game)
    x = np.array([p, 1 - p])
    if player == 0:
        return float((x @ col_payoff).max())  # the column player's best response to x
    return float((row_payoff @ x).max())


def vector_field(n: int = 11, eta: float = 1.0, game: str = "matrix_mp") -> tuple[np.ndarray, ...]:
    """(P, Q, dP, dQ) on an n x n grid: the change in (Pr[Heads], Pr[Heads]) of one exact step."""
    row_payoff, col_payoff = payoffs(game)
    probs = np.linspace(0.05, 0.95, n)
    P, Q = np.meshgrid(probs, probs, indexing="xy")
    p, q = P.ravel(), Q.ravel()
    th1 = np.stack([np.log(p), np.log(1 - p)], -1)
    th2 = np.stack([np.log(q), np.log(1 - q)], -1)
    grad_1, grad_2 = exact_gradients(th1, th2, row_payoff, col_payoff)
    delta_p = softmax(th1 + eta * grad_1)[:, 0] - p
    delta_q = softmax(th2 + eta * grad_2)[:, 0] - q
    return P, Q, delta_p.reshape(P.shape), delta_q.reshape(P.shape)
