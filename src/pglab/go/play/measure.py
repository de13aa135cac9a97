"""Phase-1 measurements (docs/DESIGN.md, "Published anchors"; Silver et al. 2016 Table/Methods anchors):
move-prediction accuracy, microseconds per move at batch 1, and win rates
against GNU Go without search, with Wilson 95% intervals.

AlphaGo anchors: p_sigma 55.7% (prior art 44.4%) in 3 ms, p_pi 24.2% in 2 µs.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import numpy as np
import pyspiel
import torch

from pglab.go.models.rollout_numpy import RolloutPolicy
from pglab.go.play.agents import Agent
from pglab.go.play.gtp_client import GtpClient
from pglab.go.play.match import AgentPlayer, GtpPlayer, play_game, wilson_interval
from pglab.go.rules.board import BLACK, WHITE, make_game
from pglab.go.training.expert_games import game_seed
from pglab.go.training.positions import PositionTable
from pglab.go.training.sl import evaluate


def sl_accuracy(net: torch.nn.Module, table: PositionTable, bins: int = 4) -> float:
    """Top-1 agreement of p_sigma's argmax with the expert move."""
    return evaluate(net, table.features(bins), table.moves)[0]


def rollout_accuracy(policy: RolloutPolicy, table: PositionTable, batch: int = 4096) -> float:
    """Top-1 agreement of p_pi's argmax (over OpenSpiel-legal moves) with the expert move."""
    correct = 0
    for i in range(0, len(table), batch):
        s = slice(i, i + batch)
        z = policy.logits_batch(table.boards[s], table.to_play[s], table.history[s])
        z = np.where(table.legal[s], z, -np.inf)
        correct += int((z.argmax(1) == table.moves[s]).sum())
    return correct / max(1, len(table))


def sample_states(
    n_states: int, board_size: int = 9, komi: float = 7.5, seed: int = 0, max_moves: int = 60
) -> list[pyspiel.State]:
    """Mid-game positions from uniformly random play (for timing)."""
    rng = np.random.default_rng(seed)
    game = make_game(board_size, komi)
    states: list[pyspiel.State] = []
    while len(states) < n_states:
        state = game.new_initial_state()
        for _ in range(int(rng.integers(0, max_moves))):
            if state.is_terminal():
                break
            legal = [a for a in state.legal_actions() if a != board_size * board_size] or state.legal_actions()
            state.apply_action(int(rng.choice(legal)))
        if not state.is_terminal():
            states.append(state)
    return states


def us_per_move(agent: Agent, states: Sequence[pyspiel.State], repeats: int = 1) -> float:
    """Mean wall microseconds of ``agent.select_action`` on single states (batch 1)."""
    agent.select_action(states[0].clone())  # warm-up (lazy caches, first torch call)
    start = time.perf_counter()
    for _ in range(repeats):
        for state in states:
            agent.select_action(state)
    return (time.perf_counter() - start) / (repeats * len(states)) * 1e6


def winrate_vs_gnugo(
    make: Callable[[int], Agent],
    n_games: int,
    level: int = 1,
    board_size: int = 9,
    komi: float = 7.5,
    seed: int = 0,
    timeout: float = 60.0,
) -> dict:
    """Play ``n_games`` against GNU Go at ``level``, alternating colors (game 0: agent is Black).

    Args:
        make: game index -> a fresh agent (seed it from the index for reproducibility).
    Returns:
        wins, losses, draws, games, winrate (a draw counts 1/2), ci_low, ci_high
        (Wilson 95%), black_winrate / white_winrate of the agent, and the records.
    """
    if n_games < 1:
        raise ValueError(f"n_games must be >= 1, got {n_games}")
    wins = losses = draws = 0
    by_color = {BLACK: [0, 0], WHITE: [0, 0]}
    records = []
    client = GtpClient.gnugo(level=level, seed=seed, board_size=board_size, komi=komi, timeout=timeout)
    try:
        for i in range(n_games):
            client.set_random_seed(game_seed(seed, i))
            agent = AgentPlayer(make(i))
            them = GtpPlayer(client)
            color = BLACK if i % 2 == 0 else WHITE
            black, white = (agent, them) if color == BLACK else (them, agent)
            record = play_game(black, white, board_size, komi, scorer=client)
            records.append(record)
            winner = record.winner
            by_color[color][1] += 1
            if winner == color:
                wins += 1
                by_color[color][0] += 1
            elif winner == 0:
                draws += 1
            else:
                losses += 1
    finally:
        client.close()
    score = wins + 0.5 * draws
    lo, hi = wilson_interval(score, n_games)

    def rate(c):
        won, played = by_color[c]
        return won / played if played else float("nan")

    return {
        "wins": wins,
        "losses": losses,
        "draws": draws,
        "games": n_games,
        "winrate": score / n_games,
        "ci_low": lo,
        "ci_high": hi,
        "black_winrate": rate(BLACK),
        "white_winrate": rate(WHITE),
        "records": records,
    }


def phase1_metrics(
    sl_net: torch.nn.Module,
    rollout: RolloutPolicy,
    test: PositionTable,
    n_games: int = 20,
    level: int = 1,
    seed: int = 0,
    timing_states: int = 100,
    compiled: bool = True,
) -> tuple[dict, dict]:
    """Every phase-1 number of the issue, named for metrics files, plus the game records.

    Returns (metrics, records): metrics has sl_test_accuracy,
    rollout_test_accuracy, uniform_test_accuracy (mean 1 / #legal),
    sl_us_per_move, rollout_us_per_move (compiled p_pi agent on pyspiel states, batch 1),
    rollout_us_per_move_numpy (the numpy RolloutPolicy path), sl_over_rollout_time;
    for a non-tactical p_pi also rollout_playouts_per_second and
    rollout_us_per_move_playout (compiled playouts from the empty board, all
    moves inside compiled code, as AlphaGo's 2 µs) and
    sl_over_rollout_playout_time; and for each
    policy ``<p>_winrate_vs_gnugo`` with ``_ci_low`` / ``_ci_high`` (Wilson
    95%); records maps 'sl' / 'rollout' to the GameRecords (n_games = 0 skips
    the games). p_sigma plays its argmax, p_pi samples (seeded by game index);
    ``compiled=False`` keeps p_pi on the numpy path (same moves, no numba compile).
    """
    from pglab.go.play.agents import RolloutAgent, SLAgent

    n, komi = test.board_size, test.komi
    states = sample_states(timing_states, n, komi, seed=seed)
    metrics = {
        "sl_test_accuracy": sl_accuracy(sl_net, test),
        "rollout_test_accuracy": rollout_accuracy(rollout, test),
        "uniform_test_accuracy": float(np.mean(1.0 / test.legal.sum(1))),
        "sl_us_per_move": us_per_move(SLAgent(sl_net), states),
        "rollout_us_per_move": us_per_move(RolloutAgent(rollout, fast=compiled), states),
    }
    if compiled:
        metrics["rollout_us_per_move_numpy"] = us_per_move(RolloutAgent(rollout, fast=False), states)
    metrics["sl_over_rollout_time"] = metrics["sl_us_per_move"] / metrics["rollout_us_per_move"]
    if compiled and not rollout.tactical:
        from pglab.go.models.rollout_compiled import FastRollout, playouts_per_second

        rate, playout_us_per_move = playouts_per_second(
            FastRollout.from_policy(rollout, n, komi), n, komi, n=max(20, timing_states), seed=seed
        )
        metrics["rollout_playouts_per_second"] = rate
        metrics["rollout_us_per_move_playout"] = playout_us_per_move
        metrics["sl_over_rollout_playout_time"] = metrics["sl_us_per_move"] / playout_us_per_move
    records = {}
    if n_games:
        from concurrent.futures import ThreadPoolExecutor

        makers = (
            ("sl", lambda i: SLAgent(sl_net, seed=i)),
            ("rollout", lambda i: RolloutAgent(rollout, seed=i, fast=compiled)),
        )
        # The two matches are independent (own GNU Go process, own seeds), so they run
        # side by side: GNU Go thinks in its own process while the GIL is free.
        with ThreadPoolExecutor(len(makers)) as pool:
            futures = [
                (name, pool.submit(winrate_vs_gnugo, make, n_games, level, n, komi, seed)) for name, make in makers
            ]
        for name, fut in futures:
            r = fut.result()
            records[name] = r.pop("records")
            metrics[f"{name}_winrate_vs_gnugo"] = r["winrate"]
            metrics[f"{name}_winrate_ci_low"] = r["ci_low"]
            metrics[f"{name}_winrate_ci_high"] = r["ci_high"]
    return metrics, records


def epoch_metrics(rec: dict) -> dict:
    """One epoch of ``fit_sl`` / ``fit_rollout`` under the MLflow names p_sigma and p_pi share,
    so that their child runs compare side by side in the UI."""
    return {
        "go/train_accuracy": rec["train_accuracy"],
        "go/test_accuracy": rec["test_accuracy"],
        "go/loss": rec["train_loss"],
        "go/test_loss": rec["test_loss"],
        "go/seconds": rec["seconds"],
    }


def untimed(history: list[dict]) -> list[dict]:
    """Per-epoch records without wall times (``results`` must depend on params + seed only)."""
    return [{key: value for key, value in rec.items() if key != "seconds"} for rec in history]
