"""DVC stage ``go_expert_data``: GNU Go self-play games as AlphaGo's "human expert" data (SPEC section 8).

Reads ``go_expert_data`` from params.yaml and plays ``n_games`` GNU Go
self-play games with ``pglab.go.selfplay_data.generate_games`` over the cores.
Each game's SGF is written atomically as it ends, and a re-run after a kill
plays only the missing games (a game depends on (seed, index) alone), so the
resumed stage writes the same tables and metrics as an uninterrupted one.

Writes data/go/expert/{sgf/, train.npz, test.npz} (split by game) and
metrics/go_expert_data.json.
"""

from __future__ import annotations

import os
import sys

from tqdm import tqdm

from pglab.go.board import board_to_ascii, board_from_state, make_game, state_from_moves
from pglab.go.selfplay_data import generate_games
from pglab.go.sgf import read_sgf
from pglab.stage import StageContext, run_stage
from pglab.tracking import write_stage_metrics

STAGE = "go_expert_data"
OUT = ("data", "go", "expert")


def sample_game(out_dir, board_size: int, komi: float) -> dict:
    """Game 0's moves, result and final position (ASCII rows) for the report's board diagram."""
    rec = read_sgf(out_dir / "sgf" / "game_00000.sgf")
    state = state_from_moves(make_game(board_size, komi), rec.moves)
    return {"game": 0, "result": rec.result, "moves": list(rec.moves), "opening_moves": rec.info.get("opening_moves"),
            "final_board": board_to_ascii(board_from_state(state, board_size)).splitlines()}


def body(ctx: StageContext) -> None:
    p = ctx.section
    workers = p["workers"] or len(os.sched_getaffinity(0))
    out_dir = ctx.root.joinpath(*OUT)
    with tqdm(total=p["n_games"], desc=STAGE, unit="game", file=sys.stderr) as bar:
        def progress(done: int, total: int) -> None:
            bar.update(done - bar.n)

        summary = generate_games(p["n_games"], p["level"], p["board_size"], p["komi"], ctx.seed, workers, out_dir,
                                 tuple(p["opening_moves"]), p["test_fraction"], progress,
                                 opening_in_tables=p.get("opening_in_tables", True))
    headline = {
        "games": summary["n_games"],
        "usable_games": summary["n_usable_games"],
        "positions_train": summary["n_positions_train"],
        "positions_test": summary["n_positions_test"],
        "black_win_rate": summary["black_win_rate"],
        "mean_moves": summary["mean_moves"],
        "board_size": p["board_size"],
        "gnugo_level": p["level"],
    }
    results = {"white_win_rate": summary["white_win_rate"],
               "sample_game": sample_game(out_dir, p["board_size"], p["komi"]),
               "paths": {k: os.path.relpath(v, ctx.root) for k, v in summary["paths"].items()}}
    ctx.tracker.parent.log_metrics({f"go/{k}": v for k, v in headline.items()})
    ctx.tracker.parent.log_metrics({"go/games_per_second": summary["games_per_second"]})
    write_stage_metrics(ctx.root, STAGE, headline, results,
                        ctx.run_info(workers=workers, seconds=round(summary["seconds"], 3),
                                     games_per_second=summary["games_per_second"],
                                     games_resumed=summary["n_games_resumed"]))


if __name__ == "__main__":
    sys.exit(run_stage(STAGE, body, description=__doc__))
