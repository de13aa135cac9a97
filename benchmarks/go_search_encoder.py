"""go_eval's search and go_rl / go_value's self-play with the numpy and the compiled encoder, in one run.

    python benchmarks/go_search_encoder.py [--sims 800] [--states 4] [--rounds 3] [--lambdas 0 0.5 1]
        [--games 16]

The search of go_eval (params.yaml: 800 simulations, expansion threshold 8,
batch 16, p_sigma priors, v_theta, compiled p_pi playouts) runs from the
same mid-game 9x9 positions with the leaves' input planes encoded by
``features.encode_batch`` (numpy, the encoder before) and by
``features_compiled.encode_batch`` (after), round by round alternately;
each side's best round counts (load from other processes hits both alike).
Printed per λ: CPU seconds per move of this process (one torch thread)
before and after, their ratio, and whether both searches chose the same
moves with the same root visit counts (they must: the planes are equal, so
the networks see the same inputs and the random stream is untouched).
Then ``--games`` batched self-play games of p_sigma against itself
(``rl.play_match``, the games of go_rl's and go_value's units) with
``rl_selfplay``'s planes from either encoder, alternately: CPU seconds per
game before and after, their ratio, and whether the games are the same.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

import pglab.go.search.evaluators as evaluators
import pglab.go.training.rl_selfplay as rl_selfplay
from pglab.go.models import features, features_compiled


def run(build, states, encoder) -> tuple[float, list]:
    """CPU seconds per move and (action, root visits) of each search, with ``encoder`` for the planes."""
    evaluators.encode_batch = encoder
    mcts = build()
    out = []
    start = time.process_time()
    for s in states:
        mcts.reset()
        root = mcts.search(s)
        out.append((mcts.best_action(root), root.N.copy()))
    return (time.process_time() - start) / len(states), out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=Path("data/go"), help="folder of sl/, rollout/, value/")
    parser.add_argument("--sims", type=int, default=800)
    parser.add_argument("--states", type=int, default=4)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--lambdas", type=float, nargs="+", default=[0.0, 0.5, 1.0])
    parser.add_argument("--games", type=int, default=16, help="self-play games (0: none)")
    args = parser.parse_args()
    torch.set_num_threads(1)

    from pglab.go.models.checkpoint import load_model
    from pglab.go.models.rollout_compiled import FastRollout
    from pglab.go.play.measure import sample_states
    from pglab.go.search.mcts import MCTSConfig, build_mcts

    sl = load_model(args.data / "sl" / "sl_policy.pt", "policy")
    value = load_model(args.data / "value" / "value_net.pt", "value")
    fast = FastRollout.from_checkpoint(args.data / "rollout" / "rollout_policy.pt", komi=7.5)
    states = sample_states(args.states, sl.board_size, 7.5, seed=1, max_moves=30)
    config = MCTSConfig(simulations=args.sims, batch_size=16, expand_threshold=8, c_puct=5.0, reuse_tree=False)
    encoders = {"numpy": features.encode_batch, "compiled": features_compiled.encode_batch}
    print(f"{args.sims} simulations from each of {len(states)} positions, best of {args.rounds} interleaved rounds")
    print(f"{'lambda':>6} {'numpy CPU s/move':>17} {'compiled':>9} {'ratio':>6} {'same moves and N':>17}")
    for lam in args.lambdas:

        def build(lam=lam):
            return build_mcts(
                sl,
                value if lam < 1 else None,
                None,
                lam,
                config,
                seed=0,
                playout_many=fast.playout_many if lam > 0 else None,
            )

        for encoder in encoders.values():
            run(build, states[:1], encoder)  # warm-up: compilation, first torch calls
        best = dict.fromkeys(encoders, float("inf"))
        moves = {}
        for _ in range(args.rounds):
            for name, encoder in encoders.items():
                seconds, moves[name] = run(build, states, encoder)
                best[name] = min(best[name], seconds)
        same = all(a == b and np.array_equal(n, m) for (a, n), (b, m) in zip(moves["numpy"], moves["compiled"]))
        ratio = best["numpy"] / best["compiled"]
        print(f"{lam:>6g} {best['numpy']:>17.3f} {best['compiled']:>9.3f} {ratio:>6.2f} {str(same):>17}", flush=True)
    evaluators.encode_batch = features_compiled.encode_batch
    if args.games:
        selfplay(sl, args.games, args.rounds, encoders)


def selfplay(sl, games: int, rounds: int, encoders: dict) -> None:
    """CPU seconds per game of ``games`` batched p_sigma self-play games with each encoder, interleaved."""
    from pglab.go.training.rl import play_match

    def run_games(encoder):
        rl_selfplay.encode_batch = encoder
        start = time.process_time()
        td, _, winner = play_match(sl, sl, games, sl.board_size, 7.5, seed=5)
        return (time.process_time() - start) / games, (td["action"].clone(), winner.clone())

    for encoder in encoders.values():
        run_games(encoder)  # warm-up
    best = dict.fromkeys(encoders, float("inf"))
    played = {}
    for _ in range(rounds):
        for name, encoder in encoders.items():
            seconds, played[name] = run_games(encoder)
            best[name] = min(best[name], seconds)
    rl_selfplay.encode_batch = features_compiled.encode_batch
    (actions_a, winner_a), (actions_b, winner_b) = played["numpy"], played["compiled"]
    same = torch.equal(actions_a, actions_b) and torch.equal(winner_a, winner_b)
    ratio = best["numpy"] / best["compiled"]
    print(f"{games} self-play games of p_sigma (rl.play_match): CPU s per game numpy {best['numpy']:.3f},")
    print(f"  compiled {best['compiled']:.3f}, ratio {ratio:.2f}, same games {same}")


if __name__ == "__main__":
    main()
