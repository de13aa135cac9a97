"""Go throughput on 9x9, printed side by side:

  * raw pyspiel uniform-random playouts/s (anchor: ≈ 4,000 games/s from Python),
  * rollout-policy p_pi playouts/s: compiled (``fast_rollout.FastRollout``,
    numba, one game at a time) beside the numpy path one game at a time and
    batched over games (anchor: AlphaGo ≈ 1,000 simulations/s per CPU thread
    on 19x19, C++; issue goal >= 1,000 playouts/s per core on 9x9),
  * p_pi and SL policy p_sigma time per move, batch 1 and batched
    (anchor: 2 µs vs 3 ms),
  * the batched TorchRL self-play env's moves/s (FINDINGS: the single-state
    OpenSpielWrapper ≈ 1,100 moves/s), and p_sigma self-play moves/s with
    batched inference (64 games, one forward pass per move of all games),
  * GNU Go level-1 self-play games/s on one core (FINDINGS: ≈ 0.7 s/game).

Usage: python benchmarks/go_throughput.py [--sl CKPT] [--rollout CKPT] [--seconds S]
Without checkpoints, untrained networks of the default size are timed (the
speed does not depend on the weights).
"""

from __future__ import annotations

import argparse
import random
import time

import numpy as np
import torch

from pglab.go.models.checkpoint import load_model
from pglab.go.models.features import encode_batch, num_planes
from pglab.go.models.networks import PolicyNet
from pglab.go.models.rollout_compiled import FastRollout
from pglab.go.models.rollout_numpy import RolloutPolicy, playout_batch
from pglab.go.play.agents import RolloutAgent, SLAgent
from pglab.go.play.gtp_client import GtpClient, gnugo_available
from pglab.go.play.measure import sample_states, us_per_move
from pglab.go.rules.board import board_from_state, make_game, to_play
from pglab.go.training.expert_games import game_seed, play_expert_game


def timed(fn, seconds: float) -> tuple[int, float, float]:
    """Run fn() until ``seconds`` pass; (units done, wall seconds, CPU seconds of this process).

    CPU time is printed beside wall time because a shared machine's load
    slows wall time without changing the work done.
    """
    start, cpu, done = time.perf_counter(), time.process_time(), 0
    while time.perf_counter() - start < seconds:
        done += fn()
    return done, time.perf_counter() - start, time.process_time() - cpu


def per_move(agent, states) -> tuple[float, float]:
    """(wall µs, CPU µs) per select_action at batch 1 (after a warm-up move)."""
    agent.select_action(states[0].clone())
    cpu = time.process_time()
    wall = us_per_move(agent, states)
    return wall, (time.process_time() - cpu) / (len(states) + 1) * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sl", help="SL policy checkpoint")
    parser.add_argument(
        "--rollout", help="rollout policy checkpoint (data/go/rollout/rollout_policy.pt from go_rollout)"
    )
    parser.add_argument("--seconds", type=float, default=5.0, help="time per measurement")
    parser.add_argument("--gnugo-games", type=int, default=4)
    args = parser.parse_args()
    torch.set_num_threads(1)
    n, komi = 9, 7.5
    game = make_game(n, komi)
    rng = np.random.default_rng(0)
    sl = load_model(args.sl, "policy") if args.sl else PolicyNet(n, num_planes()).eval()
    rollout = load_model(args.rollout, "rollout") if args.rollout else RolloutPolicy()
    rows = []

    py_rng = random.Random(0)

    def random_playout() -> int:
        s = game.new_initial_state()
        while not s.is_terminal():
            s.apply_action(py_rng.choice(s.legal_actions()))
        return 1

    games, dt, cpu = timed(random_playout, args.seconds)
    rows.append(("raw pyspiel random playouts/s", games / dt, games / cpu))

    for batch in (1, 64):

        def rollout_playouts(b=batch) -> int:
            playout_batch(rollout, [game.new_initial_state() for _ in range(b)], rng)
            return b

        games, dt, cpu = timed(rollout_playouts, args.seconds)
        rows.append((f"p_pi playouts/s (batch {batch})", games / dt, games / cpu))

    fast = FastRollout.from_policy(rollout, n, komi)
    fast.playout(game.new_initial_state(), 0)  # compile (or load the cache)
    seeds = iter(range(10**9))

    def fast_playouts() -> int:
        fast.playout(game.new_initial_state(), next(seeds))
        return 1

    before = fast.moves_played
    games, dt, cpu = timed(fast_playouts, args.seconds)
    rows.append(("p_pi compiled playouts/s (batch 1)", games / dt, games / cpu))
    rows.append(
        (
            "p_pi compiled µs/move inside playouts",
            dt / (fast.moves_played - before) * 1e6,
            cpu / (fast.moves_played - before) * 1e6,
        )
    )

    def fast_many() -> int:
        fast.playout_many([game.new_initial_state() for _ in range(64)], next(seeds))
        return 64

    games, dt, cpu = timed(fast_many, args.seconds)
    rows.append(("p_pi compiled playouts/s (playout_many 64)", games / dt, games / cpu))

    def sl_selfplay(b=64) -> int:
        states = [game.new_initial_state() for _ in range(b)]
        moves = 0
        while True:
            live = [s for s in states if not s.is_terminal()]
            if not live:
                return moves
            boards = np.stack([board_from_state(s, n) for s in live])
            colors = np.array([to_play(s) for s in live])
            hist = np.array([(s.history()[::-1] + [-1] * 8)[:8] for s in live])
            legal = np.stack([np.asarray(s.legal_actions_mask(), bool) for s in live])
            with torch.inference_mode():
                z = sl(torch.from_numpy(encode_batch(boards, colors, hist, legal)).float()).numpy()
            z = np.where(legal, z, -np.inf)
            z = np.exp(z - z.max(1, keepdims=True))
            cdf = np.cumsum(z, 1)
            actions = (cdf < rng.random(len(live))[:, None] * cdf[:, -1:]).sum(1)
            for s, a in zip(live, actions):
                s.apply_action(int(min(a, n * n)))
            moves += len(live)

    moves, dt, cpu = timed(sl_selfplay, args.seconds)
    rows.append(("p_sigma self-play moves/s (64 games, batched inference)", moves / dt, moves / cpu))

    from pglab.go.training.selfplay_env import GoSelfPlayEnv  # TorchRL import is slow: only here

    env = GoSelfPlayEnv(num_envs=64, board_size=n, komi=komi)
    env.rollout(2, break_when_any_done=False)

    def env_moves() -> int:
        env.rollout(50, break_when_any_done=False)  # random legal actions from the spec
        return 64 * 50

    moves, dt, cpu = timed(env_moves, args.seconds)
    rows.append(("TorchRL batched env moves/s (64 games, random)", moves / dt, moves / cpu))

    states = sample_states(100, n, komi, seed=1)
    rows.append(("p_pi µs/move (batch 1, agent, compiled)", *per_move(RolloutAgent(rollout), states)))
    rows.append(("p_pi µs/move (batch 1, agent, numpy)", *per_move(RolloutAgent(rollout, fast=False), states)))
    rows.append(("p_sigma µs/move (batch 1, agent)", *per_move(SLAgent(sl), states)))
    boards = np.stack([board_from_state(s, n) for s in states])
    colors = np.array([to_play(s) for s in states])
    hist = np.array([(s.history()[::-1] + [-1] * 8)[:8] for s in states])
    legal = np.stack([np.asarray(s.legal_actions_mask(), bool) for s in states])
    start, cpu = time.perf_counter(), time.process_time()
    rollout.logits_batch(boards, colors, hist)
    rows.append(
        (
            "p_pi µs/move (batch 100)",
            (time.perf_counter() - start) / len(states) * 1e6,
            (time.process_time() - cpu) / len(states) * 1e6,
        )
    )
    start, cpu = time.perf_counter(), time.process_time()
    with torch.inference_mode():
        sl(torch.from_numpy(encode_batch(boards, colors, hist, legal)).float())
    rows.append(
        (
            "p_sigma µs/move (batch 100)",
            (time.perf_counter() - start) / len(states) * 1e6,
            (time.process_time() - cpu) / len(states) * 1e6,
        )
    )

    if gnugo_available():
        with GtpClient.gnugo(level=1, board_size=n, komi=komi) as gg:
            start = time.perf_counter()
            for i in range(args.gnugo_games):
                play_expert_game(gg, game_seed(0, i))
            # the work is in the engine process: only wall time is meaningful here
            rate = args.gnugo_games / (time.perf_counter() - start)
            rows.append(("GNU Go level-1 self-play games/s (1 core)", rate, float("nan")))
    else:
        rows.append(("GNU Go level-1 self-play games/s (1 core)", float("nan"), float("nan")))

    width = max(len(r[0]) for r in rows)
    print(f"{'':<{width}}  {'wall':>12}  {'CPU-time':>12}")
    for name, wall, cpu in rows:
        print(f"{name:<{width}}  {wall:12.1f}  {cpu:12.1f}")
    by = {name: wall for name, wall, _ in rows}
    fast_rate = by["p_pi compiled playouts/s (batch 1)"]
    ratios = [
        (
            "ratio p_sigma / p_pi time per move (batch 1 agents)",
            by["p_sigma µs/move (batch 1, agent)"] / by["p_pi µs/move (batch 1, agent, compiled)"],
            "AlphaGo: 1500",
        ),
        (
            "ratio p_sigma (batch 1) / p_pi inside compiled playouts",
            by["p_sigma µs/move (batch 1, agent)"] / by["p_pi compiled µs/move inside playouts"],
            "AlphaGo: 1500",
        ),
        ("ratio compiled / numpy p_pi playouts (batch 1)", fast_rate / by["p_pi playouts/s (batch 1)"], ""),
        ("ratio compiled / numpy p_pi playouts (numpy batch 64)", fast_rate / by["p_pi playouts/s (batch 64)"], ""),
        ("ratio compiled p_pi / raw pyspiel random playouts", fast_rate / by["raw pyspiel random playouts/s"], ""),
        (
            "ratio numpy / compiled p_pi agent time per move",
            by["p_pi µs/move (batch 1, agent, numpy)"] / by["p_pi µs/move (batch 1, agent, compiled)"],
            "",
        ),
    ]
    for name, value, anchor in ratios:
        print(f"{name:<{width}}  {value:12.1f}   {anchor}")
    # "per core" is per CPU-second: on a shared machine wall time also counts other processes' work
    per_core = {r[0]: r[2] for r in rows}["p_pi compiled playouts/s (batch 1)"]
    print(
        f"issue goal: compiled p_pi >= 1,000 playouts/s per core on 9x9: "
        f"{'met' if per_core >= 1000 else 'NOT met'} ({per_core:,.0f} per CPU-second, {fast_rate:,.0f} per wall "
        f"second with this machine's load)"
    )


if __name__ == "__main__":
    main()
