"""go_eval's budget: MCTS CPU seconds per move and moves per game for each pair type, from a few games.

    python benchmarks/go_eval_budget.py [--sims 200 800] [--games 2] [--root /work/main] [--out budget.json]

Plays tournament games (``pglab.go.play.tournament.play_tournament_game``,
the stage's own unit, so the same players, seeds and scorer) serially in this
process with one torch thread, and prints per pair type the mean number of
moves and the MCTS player's CPU seconds per move (time.process_time of this
process: what one idle core gives, GNU Go's own time not included). If the
value net checkpoint is missing, a random ValueNet of the go_value size stands
in (the search's speed does not depend on the weights; the game lengths do a
little). Numbers from a shared machine are noisy; CPU seconds are less so.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]

PAIRS_MCTS = [
    ("mcts_lambda_0.5", "gnugo_l1"),
    ("mcts_lambda_0.5", "gnugo_l5"),
    ("mcts_lambda_0", "gnugo_l1"),
    ("mcts_lambda_1", "gnugo_l1"),
    ("mcts_lambda_0.5", "random"),
    ("mcts_lambda_0.5", "sl"),
    ("mcts_lambda_0.5", "mcts_lambda_1"),
]
PAIRS_OTHER = [
    ("sl", "gnugo_l1"),
    ("sl", "gnugo_l5"),
    ("random", "gnugo_l5"),
    ("gnugo_l1", "gnugo_l5"),
    ("rl", "sl"),
    ("random", "rollout"),
    ("sl", "gnugo_l10"),
]


def setup_for(root: Path, sims: int, value: Path):
    from pglab.config import load_params
    from pglab.go.play.tournament import setup_from_params

    params = load_params(ROOT / "params.yaml", profile="default")
    p = dict(params["go_eval"])
    p["mcts"] = {**p["mcts"], "simulations": sims}
    p["gnugo_levels"] = sorted(set(p["gnugo_levels"]) | {1, 5, 10})
    p["lambdas"] = [0.0, 0.5, 1.0]
    p["policies"] = ["random", "rollout", "sl", "rl"]
    expert = params["go_expert_data"]
    setup = setup_from_params(p, expert["board_size"], expert["komi"], root)
    setup.checkpoints["value"] = str(value)
    return setup


def value_checkpoint(root: Path) -> Path:
    path = root / "data" / "go" / "value" / "value_net.pt"
    if path.is_file():
        return path
    from pglab.config import load_params
    from pglab.go.models.checkpoint import save_checkpoint
    from pglab.go.models.networks import ValueNet

    net = load_params(ROOT / "params.yaml", profile="default")["go_value"]["net"]
    out = Path(tempfile.mkdtemp()) / "value_net.pt"
    torch.manual_seed(0)
    save_checkpoint(out, ValueNet(board_size=9, filters=net["filters"], layers=net["layers"], hidden=net["hidden"]))
    print(f"(no {path}: a random ValueNet stands in, speed only)")
    return out


def play(setup, pairs, games: int, first_index: int) -> list[dict]:
    from pglab.go.play.tournament import Job, play_tournament_game
    from pglab.go.training.expert_games import game_seed

    rows, index = [], first_index
    for a, b in pairs:
        for k in range(games):
            black, white = (a, b) if k % 2 == 0 else (b, a)
            job = Job(index, black, white, game_seed(12345, index))
            index += 1
            t = time.perf_counter()
            rec = play_tournament_game(setup.for_game(job), job)
            info = rec.info
            row = {
                "pair": f"{a} vs {b}",
                "moves": len(rec.moves),
                "result": rec.result,
                "wall_s": time.perf_counter() - t,
            }
            for side, name in (("black", black), ("white", white)):
                row[f"{name}_cpu_s"] = info[f"{side}_cpu_seconds"]
                row[f"{name}_wall_s"] = info[f"{side}_seconds"]
                row[f"{name}_moves"] = info[f"{side}_moves"]
            rows.append(row)
            print(json.dumps(row), flush=True)
    return rows


def summary(rows: list[dict], sims: int | None) -> None:
    by: dict[str, list[dict]] = {}
    for r in rows:
        by.setdefault(r["pair"], []).append(r)
    for pair, rs in by.items():
        a, b = pair.split(" vs ")
        mean_moves = statistics.mean(r["moves"] for r in rs)
        mean_wall = statistics.mean(r["wall_s"] for r in rs)
        line = f"  {pair:34s} moves {mean_moves:6.1f}  wall/game {mean_wall:6.2f} s"
        for name in (a, b):
            moves = sum(r[f"{name}_moves"] for r in rs)
            cpu = sum(r[f"{name}_cpu_s"] for r in rs)
            wall = sum(r[f"{name}_wall_s"] for r in rs)
            kind = "cpu" if name.startswith(("mcts", "sl", "rl", "rollout", "random")) else "wall"
            per = (cpu if kind == "cpu" else wall) / max(1, moves)
            line += f"  {name} {per * 1000:7.1f} ms/move ({kind})"
        print(line)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", default=str(ROOT), help="where data/go/*/ holds the checkpoints")
    ap.add_argument("--sims", type=int, nargs="+", default=[200, 800])
    ap.add_argument("--games", type=int, default=2, help="games per pair (colours alternate)")
    ap.add_argument("--no-other", action="store_true", help="skip the pairs without MCTS")
    ap.add_argument("--mcts-pairs", type=int, default=len(PAIRS_MCTS), help="the first k MCTS pair types only")
    ap.add_argument("--out", default="")
    args = ap.parse_args()
    torch.set_num_threads(1)
    root = Path(args.root)
    value = value_checkpoint(root)
    # warm-up (discarded): the compiled rollout's JIT and the model loads are not a move's cost
    play(setup_for(root, 16, value), [("mcts_lambda_0.5", "gnugo_l1")], 1, 10**6)
    out, index = {}, 0
    for sims in args.sims:
        setup = setup_for(root, sims, value)
        rows = play(setup, PAIRS_MCTS[: args.mcts_pairs], args.games, index)
        index += len(rows)
        out[f"mcts_{sims}"] = rows
        print(f"MCTS at {sims} simulations per move, batch {setup.mcts['batch_size']}:")
        summary(rows, sims)
    if not args.no_other:
        rows = play(setup_for(root, 1, value), PAIRS_OTHER, args.games, index)
        out["other"] = rows
        print("pairs without search:")
        summary(rows, None)
    if args.out:
        Path(args.out).write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
