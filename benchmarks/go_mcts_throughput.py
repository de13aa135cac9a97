"""MCTS simulations/s with and without batched network evaluation, and a 200-simulation game vs GNU Go.

    python benchmarks/go_mcts_throughput.py [--sims 200] [--states 3] [--game] [--value PATH] ...

Side by side on the same positions (random mid-game 9x9 states), one torch
thread: for each λ in {0, 0.5, 1}, simulations/s at batch size 1
(sequential search) and at the batched sizes, and the ratio. With ``--game``
it also plays one game of MCTS (``--game-lambda``, ``--sims``) against GNU Go
level 1 and prints its wall time (the issue's goal: < 60 s on one core).
Numbers from a shared machine are noisy: run it when the machine is idle.
"""
from __future__ import annotations

import argparse
import time

import torch


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sl", default="data/go/sl/sl_policy.pt")
    ap.add_argument("--rollout", default="data/go/rollout/rollout_policy.pt")
    ap.add_argument("--value", default="data/go/value/value_net.pt",
                    help="value net checkpoint (a random ValueNet if missing: the speed is the same)")
    ap.add_argument("--sims", type=int, default=200)
    ap.add_argument("--states", type=int, default=3)
    ap.add_argument("--batches", type=int, nargs="+", default=[1, 8, 16])
    ap.add_argument("--lambdas", type=float, nargs="+", default=[0.0, 0.5, 1.0])
    ap.add_argument("--game", action="store_true", help="also time one game against GNU Go level 1")
    ap.add_argument("--game-lambda", type=float, default=0.0)
    ap.add_argument("--game-batch", type=int, default=16)
    ap.add_argument("--rollouts", nargs="+", choices=("fast", "numpy"), default=["fast", "numpy"],
                    help="p_pi playouts: compiled (pglab.go.models.rollout_compiled, the stage default) and/or numpy")
    args = ap.parse_args()
    torch.set_num_threads(1)

    from pathlib import Path

    from pglab.go.models.checkpoint import load_model
    from pglab.go.play.gtp_client import GtpClient
    from pglab.go.play.match import AgentPlayer, GtpPlayer, play_game
    from pglab.go.play.measure import sample_states
    from pglab.go.search.mcts import MCTSAgent, MCTSConfig, build_mcts
    from pglab.go.models.networks import ValueNet

    def playouts(impl: str):
        """build_mcts kwargs for the rollout implementation ``impl``."""
        if impl == "numpy":
            return {}
        from pglab.go.models.rollout_compiled import FastRollout

        return {"playout_many": FastRollout.from_checkpoint(args.rollout, komi=7.5).playout_many}

    sl, ro = load_model(args.sl, "policy"), load_model(args.rollout, "rollout")
    if Path(args.value).is_file():
        vn = load_model(args.value, "value")
    else:
        print(f"(no {args.value}: a random ValueNet of the default size stands in; speed only)")
        vn = ValueNet(sl.board_size, sl.config["in_planes"]).eval()
    states = sample_states(args.states, sl.board_size, 7.5, seed=1, max_moves=30)
    print(f"{args.sims} simulations from {len(states)} positions, torch threads = 1")
    print("simulations per wall second and per CPU second of this process (= one idle core)")
    print(f"{'lambda':>6}      " + " ".join(f"{'batch ' + str(b):>10}" for b in args.batches) + "   best/batch-1")
    for impl, lam in [(i, lam) for i in args.rollouts for lam in args.lambdas if lam > 0 or i == args.rollouts[0]]:
        rates = []
        for b in args.batches:
            m = build_mcts(sl, vn, ro, lam, MCTSConfig(simulations=args.sims, batch_size=b, reuse_tree=False), seed=0,
                           **(playouts(impl) if lam > 0 else {}))
            m.search(states[0].clone())  # warm-up
            m.simulations_run = 0
            t, c = time.perf_counter(), time.process_time()
            for s in states:
                m.search(s)
            rates.append((m.simulations_run / (time.perf_counter() - t), m.simulations_run / (time.process_time() - c)))
        wall, cpu = [r[0] for r in rates], [r[1] for r in rates]
        print(f"{lam:>6g} wall " + " ".join(f"{r:>8.0f}/s" for r in wall) + f"   {max(wall) / wall[0]:.1f}x"
              + (f"   ({impl} rollouts)" if lam > 0 else ""))
        print(f"{'':>6} cpu  " + " ".join(f"{r:>8.0f}/s" for r in cpu) + f"   {max(cpu) / cpu[0]:.1f}x")

    if args.game:
        m = build_mcts(sl, vn, ro, args.game_lambda, MCTSConfig(simulations=args.sims, batch_size=args.game_batch),
                       seed=0, **playouts(args.rollouts[0]))
        agent = MCTSAgent(m, name=f"mcts_lambda_{args.game_lambda:g}")
        client = GtpClient.gnugo(level=1, board_size=sl.board_size, komi=7.5)
        try:
            t, c = time.perf_counter(), time.process_time()
            rec = play_game(AgentPlayer(agent), GtpPlayer(client), sl.board_size, 7.5, scorer=client)
            dt, dc = time.perf_counter() - t, time.process_time() - c
        finally:
            client.close()
        print(f"one game, MCTS (λ = {args.game_lambda:g}, {args.sims} sims, batch {args.game_batch}, "
              f"{args.rollouts[0]} rollouts) as Black vs "
              f"GNU Go level 1: {dt:.1f} s wall ({dc:.1f} s CPU of the MCTS process), {len(rec.moves)} moves, "
              f"{rec.result}; {m.simulations_run / dt:.0f} simulations/s over the game")


if __name__ == "__main__":
    main()
