"""MCTS simulations/s beside OpenSpiel's C++ MCTSBot (random rollouts) on the same core, and one game vs GNU Go.

    python benchmarks/go_mcts_throughput.py [--sims 400] [--states 3] [--rounds 3] [--game] ...

One torch thread, one process: on the same random mid-game 9x9 positions,
for each λ in ``--lambdas`` and each batch size, pglab's search (p_sigma
priors, v_θ, compiled p_pi playouts) and ``pyspiel.MCTSBot`` (UCT with one
uniformly random rollout per simulation, C++) run ``--sims`` simulations
per position, interleaved round by round; each side's best round counts
(load from other processes hits both sides alike). Printed: simulations per
wall second of both, and their ratio pglab / MCTSBot. With ``--game`` it
also plays one game of MCTS against GNU Go level 1 and prints its wall time.

The script only uses ``build_mcts(..., playout_many=FastRollout.playout_many)``,
so it also measures older versions of the search (``PYTHONPATH=<old src>``).
"""

from __future__ import annotations

import argparse
import time

import torch


def time_pglab(mcts, states) -> float:
    """Simulations per wall second of ``mcts`` over ``states`` (fresh trees)."""
    before = mcts.simulations_run
    t = time.perf_counter()
    for s in states:
        mcts.reset()
        mcts.search(s)
    return (mcts.simulations_run - before) / (time.perf_counter() - t)


def time_mctsbot(game, states, sims: int, seed: int = 0) -> float:
    """Simulations per wall second of OpenSpiel's C++ MCTSBot with random rollouts (UCT c = 2)."""
    import pyspiel

    bot = pyspiel.MCTSBot(game, pyspiel.RandomRolloutEvaluator(1, seed), 2.0, sims, 1000, False, seed, False)
    t = time.perf_counter()
    for s in states:
        bot.step(s)
    return sims * len(states) / (time.perf_counter() - t)


def table(args, sl, vn, fast, build_mcts, MCTSConfig) -> None:
    """Seconds per move (wall and CPU of this process) of a fresh search on mid-game positions."""
    from pglab.go.play.measure import sample_states

    sims_list = args.table or [400, 800, 1600]
    states = sample_states(args.states, sl.board_size, 7.5, seed=2, max_moves=60)
    batch = args.batches[0]
    print(
        f"seconds per move on one core (torch threads = 1), batch {batch}, expand_threshold {args.threshold}, "
        f"mean over {len(states)} mid-game positions (fresh tree each)"
    )
    print(f"{'lambda':>6} {'sims':>5} {'s/move':>7} {'CPU s':>7} {'sims/s':>7}")
    for lam in args.lambdas:
        for sims in sims_list:
            m = build_mcts(
                sl,
                vn if lam < 1 else None,
                None,
                lam,
                MCTSConfig(
                    simulations=sims,
                    batch_size=batch,
                    reuse_tree=False,
                    **({"expand_threshold": args.threshold} if args.threshold else {}),
                ),
                seed=0,
                playout_many=fast.playout_many if lam > 0 else None,
            )
            m.search(states[0])  # warm-up
            t, c = time.perf_counter(), time.process_time()
            for s in states:
                m.reset()
                m.search(s)
            wall, cpu = (time.perf_counter() - t) / len(states), (time.process_time() - c) / len(states)
            print(f"{lam:>6g} {sims:>5d} {wall:>7.3f} {cpu:>7.3f} {sims / wall:>7.0f}", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sl", default="data/go/sl/sl_policy.pt")
    ap.add_argument("--rollout", default="data/go/rollout/rollout_policy.pt")
    ap.add_argument(
        "--value",
        default="data/go/value/value_net.pt",
        help="value net checkpoint (a random ValueNet if missing: the speed is the same)",
    )
    ap.add_argument("--sims", type=int, default=400)
    ap.add_argument("--states", type=int, default=3)
    ap.add_argument("--rounds", type=int, default=3, help="interleaved rounds; the best of each side counts")
    ap.add_argument("--batches", type=int, nargs="+", default=[16])
    ap.add_argument("--lambdas", type=float, nargs="+", default=[0.5])
    ap.add_argument(
        "--table",
        type=int,
        nargs="*",
        default=None,
        help="instead: seconds per move (wall, CPU) at these simulation counts (default 400 800 1600) "
        "for each --lambdas, from --states mid-game positions",
    )
    ap.add_argument("--threshold", type=int, default=0, help="MCTSConfig.expand_threshold (AlphaGo's n_thr)")
    ap.add_argument("--game", action="store_true", help="also time one game against GNU Go level 1")
    ap.add_argument("--game-lambda", type=float, default=0.5)
    ap.add_argument("--game-batch", type=int, default=16)
    args = ap.parse_args()
    torch.set_num_threads(1)

    from pathlib import Path

    import pglab
    from pglab.go.models.checkpoint import load_model
    from pglab.go.models.networks import ValueNet
    from pglab.go.models.rollout_compiled import FastRollout
    from pglab.go.play.measure import sample_states
    from pglab.go.search.mcts import MCTSAgent, MCTSConfig, build_mcts

    sl = load_model(args.sl, "policy")
    fast = FastRollout.from_checkpoint(args.rollout, komi=7.5)
    if Path(args.value).is_file():
        vn = load_model(args.value, "value")
    else:
        print(f"(no {args.value}: a random ValueNet of the default size stands in; speed only)")
        vn = ValueNet(sl.board_size, sl.config["in_planes"]).eval()
    states = sample_states(args.states, sl.board_size, 7.5, seed=1, max_moves=30)
    game = states[0].get_game()
    print(f"pglab from {Path(pglab.__file__).parent}")
    if args.table is not None:
        table(args, sl, vn, fast, build_mcts, MCTSConfig)
        return
    print(
        f"{args.sims} simulations from each of {len(states)} positions, torch threads = 1, "
        f"best of {args.rounds} interleaved rounds"
    )
    print(f"{'lambda':>6} {'batch':>5} {'pglab sims/s':>13} {'MCTSBot sims/s':>15} {'ratio':>6}")
    for lam in args.lambdas:
        for b in args.batches:
            m = build_mcts(
                sl,
                vn if lam < 1 else None,
                None,
                lam,
                MCTSConfig(
                    simulations=args.sims,
                    batch_size=b,
                    reuse_tree=False,
                    **({"expand_threshold": args.threshold} if args.threshold else {}),
                ),
                seed=0,
                playout_many=fast.playout_many if lam > 0 else None,
            )
            time_pglab(m, states[:1])  # warm-up (compilation, first torch calls)
            time_mctsbot(game, states[:1], 50)
            ours, bot = 0.0, 0.0
            for r in range(args.rounds):
                ours = max(ours, time_pglab(m, states))
                bot = max(bot, time_mctsbot(game, states, args.sims, seed=r))
            print(f"{lam:>6g} {b:>5d} {ours:>13.0f} {bot:>15.0f} {ours / bot:>6.2f}", flush=True)

    if args.game:
        from pglab.go.play.gtp_client import GtpClient
        from pglab.go.play.match import AgentPlayer, GtpPlayer, play_game

        m = build_mcts(
            sl,
            vn,
            None,
            args.game_lambda,
            MCTSConfig(simulations=args.sims, batch_size=args.game_batch),
            seed=0,
            playout_many=fast.playout_many,
        )
        agent = MCTSAgent(m, name=f"mcts_lambda_{args.game_lambda:g}")
        client = GtpClient.gnugo(level=1, board_size=sl.board_size, komi=7.5)
        try:
            t, c = time.perf_counter(), time.process_time()
            rec = play_game(AgentPlayer(agent), GtpPlayer(client), sl.board_size, 7.5, scorer=client)
            dt, dc = time.perf_counter() - t, time.process_time() - c
        finally:
            client.close()
        print(
            f"one game, MCTS (λ = {args.game_lambda:g}, {args.sims} sims, batch {args.game_batch}) as Black vs "
            f"GNU Go level 1: {dt:.1f} s wall ({dc:.1f} s CPU of the MCTS process), {len(rec.moves)} moves, "
            f"{rec.result}; {m.simulations_run / dt:.0f} simulations/s over the game"
        )


if __name__ == "__main__":
    main()
