"""The Go stages' wall time re-estimated from a measured run and measured speedups.

    python benchmarks/go_budget_estimate.py [--results results] [--workers 2] [--sl-train 1.52]
        [--selfplay 1.38] [--mcts 1.40 1.26 1.19] [--mcts-cpu 0.32 0.27 0.20] [--mcts-share 0.95]
        [--sl-features-saved 4.7]

Reads each go stage's ``run`` block of results/<stage>.json (its wall time,
the worker seconds of its units by kind, go_sl's training seconds) and
divides the costs a change speeds up by the speedup measured side by side
in one run (benchmarks/go_sl_threads.py: ``--sl-train``;
benchmarks/go_search_encoder.py: ``--selfplay`` for the self-play games of
go_rl and go_value, ``--mcts`` per lambda 0, 0.5, 1 for go_eval's search).
Per stage: new wall = driver part + (worker seconds / workers) + the
measured run's remainder, where the remainder = wall - driver part -
worker seconds / workers (dispatch, imports, idle tails) is kept as it was.
go_eval's game units are split into the search's share (``--mcts-share`` of
their worker seconds, across the lambdas in proportion to their measured CPU
seconds per move ``--mcts-cpu``, as each MCTS entrant plays about as many
moves) and the rest (GNU Go's and the policies' moves: unchanged). The
defaults: the idle machine's CPU seconds per move at lambda 0, 0.5, 1
(params.yaml's go_eval comment before the change) and the share they make
of the measured run's game units (its records: ~860, 790, 850 moves by the
three MCTS entrants, 658 of 690 worker seconds). go_sl's
driver also saves ``--sl-features-saved`` seconds: its position tables' planes
(train, test, and the test again in ``measure.sl_accuracy``) by the compiled
encoder (3.2 s -> 0.07 s CPU for the 25 k train positions, measured).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

SELFPLAY_KINDS = {"go_rl": ("selfplay", "eval"), "go_value": ("floor", "one_per_game", "all_positions")}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path, default=Path("results"))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--sl-train", type=float, default=1.52)
    parser.add_argument("--selfplay", type=float, default=1.38)
    parser.add_argument("--mcts", type=float, nargs=3, default=[1.40, 1.26, 1.19])
    parser.add_argument("--mcts-cpu", type=float, nargs=3, default=[0.32, 0.27, 0.20])
    parser.add_argument("--mcts-share", type=float, default=0.95)
    parser.add_argument("--sl-features-saved", type=float, default=4.7)
    args = parser.parse_args()
    runs = {}
    for stage in ("go_expert_data", "go_rollout", "go_sl", "go_rl", "go_value", "go_eval"):
        runs[stage] = json.loads((args.results / f"{stage}.json").read_text())["run"]
    weights = [c / sum(args.mcts_cpu) for c in args.mcts_cpu]
    mcts_factor = sum(w / r for w, r in zip(weights, args.mcts))  # new / old seconds of the search
    print(f"{'stage':<15} {'measured s':>10} {'estimated s':>11}")
    before = after = 0.0
    for stage, run in runs.items():
        wall = run["wall_time_s"]
        by_kind = dict(run["units"]["seconds_by_kind"])
        serial = by_kind.pop("update", 0.0)  # go_rl's REINFORCE steps: one at a time, the other worker idles
        driver = serial + run.get("sl_train_seconds", 0.0)
        remainder = wall - driver - sum(by_kind.values()) / args.workers
        new_driver = serial + run.get("sl_train_seconds", 0.0) / args.sl_train
        if stage == "go_sl":
            new_driver -= args.sl_features_saved
        new_units = dict(by_kind)
        for kind in SELFPLAY_KINDS.get(stage, ()):
            if kind in new_units:
                new_units[kind] /= args.selfplay
        if stage == "go_eval":
            game = new_units["game"]
            new_units["game"] = game * (1 - args.mcts_share) + game * args.mcts_share * mcts_factor
        new_wall = new_driver + sum(new_units.values()) / args.workers + remainder
        before, after = before + wall, after + new_wall
        print(f"{stage:<15} {wall:>10.0f} {new_wall:>11.0f}")
    print(f"{'Go stages':<15} {before:>10.0f} {after:>11.0f}   ({before / 60:.1f} -> {after / 60:.1f} min)")


if __name__ == "__main__":
    main()
