"""Elo ratings from game results: a Bradley-Terry fit by maximum likelihood, bootstrap CIs.

Bradley-Terry (the model behind Elo, and behind AlphaGo's tournament ratings,
Silver et al. 2016 Methods "Evaluation"): player i beats player j with

    Pr(i beats j) = σ(θ_i − θ_j),    Elo_i = 400 θ_i / ln 10 + c,

so a 100-Elo gap is a 64% expected score. θ maximises the log-likelihood
Σ_games s log σ(θ_i − θ_j) + (1 − s) log σ(θ_j − θ_i) (s = 1, ½ for a draw,
0) minus a tiny ridge ρ/2 Σ θ², which keeps an unbeaten (or never-winning)
player finite and fixes the otherwise free shift; Newton's method converges
in a few steps because the objective is strictly concave. The shift c then
puts the anchor player at its fixed rating. CIs: percentile bootstrap over
games (resample the games with replacement, refit, re-anchor); the anchor's
own interval is a point by construction.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

ELO_PER_NAT = 400.0 / np.log(10.0)


def _arrays(games: Sequence[tuple[int, int, float]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    g = np.asarray(games, dtype=np.float64).reshape(-1, 3)
    i, j, s = g[:, 0].astype(int), g[:, 1].astype(int), g[:, 2]
    if np.any(i == j):
        raise ValueError("a game needs two different players")
    if np.any((s < 0) | (s > 1)):
        raise ValueError("a game's score must be in [0, 1] (1 win, 0.5 draw, 0 loss)")
    return i, j, s


def fit_theta(
    i: np.ndarray,
    j: np.ndarray,
    s: np.ndarray,
    n_players: int,
    ridge: float = 1e-3,
    tol: float = 1e-10,
    max_iter: int = 100,
) -> np.ndarray:
    """MLE of the Bradley-Terry strengths θ (nats) with ridge ρ, by Newton's method."""
    if ridge <= 0:
        raise ValueError(f"ridge must be positive (it keeps unbeaten players finite), got {ridge}")
    theta = np.zeros(n_players)
    for _ in range(max_iter):
        p = 1.0 / (1.0 + np.exp(-(theta[i] - theta[j])))
        r = s - p
        grad = np.bincount(i, r, n_players) - np.bincount(j, r, n_players) - ridge * theta
        variance = p * (1 - p)
        hess = np.zeros((n_players, n_players))
        np.add.at(hess, (i, i), -variance)
        np.add.at(hess, (j, j), -variance)
        np.add.at(hess, (i, j), variance)
        np.add.at(hess, (j, i), variance)
        hess -= ridge * np.eye(n_players)
        step = np.linalg.solve(hess, grad)
        theta -= step
        if np.max(np.abs(step)) < tol:
            break
    return theta


def fit_elo(
    games: Sequence[tuple[int, int, float]],
    n_players: int,
    anchor: int = 0,
    anchor_rating: float = 0.0,
    ridge: float = 1e-3,
) -> np.ndarray:
    """Elo ratings of ``n_players`` from games (i, j, score of i), player ``anchor`` at ``anchor_rating``."""
    i, j, s = _arrays(games)
    elo = fit_theta(i, j, s, n_players, ridge) * ELO_PER_NAT
    return elo - elo[anchor] + anchor_rating


def bootstrap_elo(
    games: Sequence[tuple[int, int, float]],
    n_players: int,
    anchor: int = 0,
    anchor_rating: float = 0.0,
    ridge: float = 1e-3,
    n_boot: int = 1000,
    seed: int = 0,
    level: float = 0.95,
) -> dict[str, np.ndarray]:
    """Point ratings and percentile bootstrap intervals: {'elo', 'lo', 'hi', 'boot'}."""
    if n_boot < 1:
        raise ValueError(f"n_boot must be >= 1, got {n_boot}")
    i, j, s = _arrays(games)
    point = fit_elo(games, n_players, anchor, anchor_rating, ridge)
    rng = np.random.default_rng(seed)
    boot = np.empty((n_boot, n_players))
    for b in range(n_boot):
        k = rng.integers(len(s), size=len(s))
        ratings = fit_theta(i[k], j[k], s[k], n_players, ridge) * ELO_PER_NAT
        boot[b] = ratings - ratings[anchor] + anchor_rating
    alpha = (1 - level) / 2
    lo, hi = np.quantile(boot, [alpha, 1 - alpha], axis=0)
    return {"elo": point, "lo": lo, "hi": hi, "boot": boot}


def expected_score(elo_i: float, elo_j: float) -> float:
    """Pr(i beats j) under the fitted model."""
    return float(1.0 / (1.0 + 10.0 ** ((elo_j - elo_i) / 400.0)))
