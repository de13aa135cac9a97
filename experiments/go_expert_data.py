"""DVC stage ``go_expert_data``: GNU Go self-play games as AlphaGo's "human expert" data
(docs/DESIGN.md, "The AlphaGo phases").

Reads ``go_expert_data`` from params.yaml and plays ``n_games`` GNU Go
self-play games, one unit of work per game (``pglab.go.training.expert_games``), on
the executor the environment names (``PGLAB_EXECUTOR``, ``PGLAB_WORKERS``).
Each game's SGF is written as it arrives; finished games are kept in the unit
store (data/go/expert/units/), so a re-run after a kill plays only the games
that were in flight, and writes the same tables and metrics.

Writes data/go/expert/{sgf/, train.npz, test.npz} (split by game) and
results/go_expert_data.json.
"""

from __future__ import annotations

import os
import sys
import time

from pglab.go.rules.sgf import remove_other_sgfs, write_sgf
from pglab.go.training.expert_games import expert_metrics, plan_games, save_tables, sgf_path
from pglab.stage import StageContext, run_stage
from pglab.tracking import write_stage_metrics

STAGE = "go_expert_data"
OUT = ("data", "go", "expert")


def body(ctx: StageContext) -> None:
    section = ctx.section
    out_dir = ctx.root.joinpath(*OUT)
    ctx.data_dir = out_dir  # the unit store lives in the stage's persistent DVC output
    units = plan_games(
        section["n_games"], section["level"], section["board_size"], section["komi"], ctx.seed, section["opening_moves"]
    )

    def write_game(unit, record, resumed: bool) -> None:
        # resumed games too: the SGFs are outputs, complete whatever the store held
        write_sgf(sgf_path(out_dir, unit.meta["index"]), record)

    started = time.perf_counter()
    records = list(ctx.run_units(units, on_result=write_game, what="game").values())
    seconds = time.perf_counter() - started
    remove_other_sgfs(out_dir / "sgf", (sgf_path(out_dir, unit.meta["index"]) for unit in units))  # a larger n_games
    tables = save_tables(records, out_dir, ctx.seed, section["test_fraction"], section.get("opening_in_tables", True))
    headline, results = expert_metrics(records, tables, section["level"], section["board_size"])
    results["paths"] = {name: os.path.relpath(path, ctx.root) for name, path in tables["paths"].items()}
    played = ctx.units_summary.computed
    games_per_second = played / seconds if played else float("nan")
    ctx.tracker.parent.log_metrics({f"go/{key}": value for key, value in headline.items()})
    ctx.tracker.parent.log_metrics({"go/games_per_second": games_per_second})
    write_stage_metrics(
        ctx.root,
        STAGE,
        headline,
        results,
        ctx.run_info(
            seconds=round(seconds, 3), games_per_second=games_per_second, games_resumed=ctx.units_summary.resumed
        ),
    )


if __name__ == "__main__":
    sys.exit(run_stage(STAGE, body, description=__doc__))
