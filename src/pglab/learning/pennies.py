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
    U1 = np.array([[g.row_utility(r, c) for c in range(g.num_cols())] for r in range(g.num_rows())])
    U2 = np.array([[g.col_utility(r, c) for c in range(g.num_cols())] for r in range(g.num_rows())])
    return U1, U2


def softmax(theta: np.ndarray) -> np.ndarray:
    e = np.exp(theta - theta.max(-1, keepdims=True))
    return e / e.sum(-1, keepdims=True)


def exact_gradients(theta1: np.ndarray, theta2: np.ndarray, U1: np.ndarray, U2: np.ndarray):
    """(g_1, g_2) [R, 2]: each player's exact gradient of its own payoff (policy-gradient theorem)."""
    p1, p2 = softmax(theta1), softmax(theta2)
    v1 = p2 @ U1.T  # (U1 pi_2)(a) for each row action: [R, 2]
    v2 = p1 @ U2  # (U2^T pi_1)(b): [R, 2]
    g1 = p1 * (v1 - (p1 * v1).sum(-1, keepdims=True))
    g2 = p2 * (v2 - (p2 * v2).sum(-1, keepdims=True))
    return g1, g2


def sampled_gradients(theta1, theta2, U1, U2, games: int, rng: np.random.Generator):
    """REINFORCE estimates of (g_1, g_2) from ``games`` sampled plays per run."""
    p1, p2 = softmax(theta1), softmax(theta2)
    R = p1.shape[0]
    a1 = (rng.random((R, games)) > p1[:, :1]).astype(int)
    a2 = (rng.random((R, games)) > p2[:, :1]).astype(int)
    r1, r2 = U1[a1, a2], U2[a1, a2]
    e1, e2 = np.eye(2)[a1], np.eye(2)[a2]  # [R, M, 2]
    g1 = (r1[..., None] * (e1 - p1[:, None])).mean(1)
    g2 = (r2[..., None] * (e2 - p2[:, None])).mean(1)
    return g1, g2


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
    U1, U2 = payoffs(game)
    rng = np.random.default_rng(seed)

    def logits(p):
        return np.tile([np.log(p), np.log(1 - p)], (runs, 1))

    th1, th2 = logits(p0[0]), logits(p0[1])
    traj = np.zeros((runs, iterations + 1, 2))
    traj[:, 0] = [p0[0], p0[1]]
    for t in range(1, iterations + 1):
        if games is None:
            g1, g2 = exact_gradients(th1, th2, U1, U2)
        else:
            g1, g2 = sampled_gradients(th1, th2, U1, U2, games, rng)
        th1, th2 = th1 + eta * g1, th2 + eta * g2
        traj[:, t, 0], traj[:, t, 1] = softmax(th1)[:, 0], softmax(th2)[:, 0]
    avg = np.cumsum(traj, 1) / np.arange(1, iterations + 2)[None, :, None]
    return PenniesRun(p=traj, p_avg=avg)


def nash_conv(p: float, q: float, game: str = "matrix_mp") -> float:
    """sum_i [best-response payoff - payoff] of the profile (Pr[Heads] = p, q); 0 at a Nash equilibrium."""
    U1, U2 = payoffs(game)
    x, y = np.array([p, 1 - p]), np.array([q, 1 - q])
    return float((U1 @ y).max() - x @ U1 @ y + (x @ U2).max() - x @ U2 @ y)


def exploitability(p: float, player: int = 0, game: str = "matrix_mp") -> float:
    """What a best-responding opponent gains against one player's Pr[Heads] = p, above the game value (0)."""
    U1, U2 = payoffs(game)
    x = np.array([p, 1 - p])
    if player == 0:
        return float((x @ U2).max())  # the column player's best response to x
    return float((U1 @ x).max())


def vector_field(n: int = 11, eta: float = 1.0, game: str = "matrix_mp") -> tuple[np.ndarray, ...]:
    """(P, Q, dP, dQ) on an n x n grid: the change in (Pr[Heads], Pr[Heads]) of one exact step."""
    U1, U2 = payoffs(game)
    ps = np.linspace(0.05, 0.95, n)
    P, Q = np.meshgrid(ps, ps, indexing="xy")
    p, q = P.ravel(), Q.ravel()
    th1 = np.stack([np.log(p), np.log(1 - p)], -1)
    th2 = np.stack([np.log(q), np.log(1 - q)], -1)
    g1, g2 = exact_gradients(th1, th2, U1, U2)
    dP = softmax(th1 + eta * g1)[:, 0] - p
    dQ = softmax(th2 + eta * g2)[:, 0] - q
    return P, Q, dP.reshape(P.shape), dQ.reshape(P.shape)
