"""DVC stage ``go_value``: AlphaGo's value network v_theta and why it needs one position per game
(docs/DESIGN.md, "The AlphaGo phases", phase 3).

Reads ``go_value`` from params.yaml, p_sigma (data/go/sl/sl_policy.pt) and p_rho (data/go/rl/rl_policy.pt).
Plays the AlphaGo scheme's games (p_sigma before move U, a random move at U, p_rho after) for two sets, one
position s_{U+1} per game and every position of as few games (``pglab.go.training.value_data``), fits a
ValueNet on each (``value_fit``; the test - train gap is the result, clustered 95% CIs by game), measures
the noise floor E[1 - v*(s)^2] from p_rho continuations (``value_floor``) and the test MSE against the
number of training games. Games, continuations and fits are units of work (``value_units``) stored as they
finish, so a killed run replays none of what it kept. One MLflow child run per set (train/test MSE per
epoch); v_theta is registered as ``go_value_net``.

Writes data/go/value/{value_net.pt, value_net_all_positions.pt, units/}, results/go_value.json,
plots/go_value/{mse,mse_vs_games}.csv.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from pglab.go.models.checkpoint import save_checkpoint
from pglab.go.training import value_units
from pglab.go.training.value_units import DATASETS, dataset_summary, fit_units, floor_units, split_sets
from pglab.stage import StageContext, run_stage
from pglab.tracking import write_series, write_stage_metrics
from pglab.units import Unit

STAGE = "go_value"
SL_POLICY = ("data", "go", "sl", "sl_policy.pt")
RL_POLICY = ("data", "go", "rl", "rl_policy.pt")
OUT = ("data", "go", "value")
CHECKPOINT = {"one_per_game": "value_net.pt", "all_positions": "value_net_all_positions.pt"}


def body(ctx: StageContext) -> None:
    section = ctx.section
    sl_path, rl_path = ctx.root.joinpath(*SL_POLICY), ctx.root.joinpath(*RL_POLICY)
    sigma, _ = value_units.load_policies(section, sl_path, rl_path)
    board_size = sigma.config["board_size"]
    komi = ctx.params["go_expert_data"]["komi"]
    out = ctx.root.joinpath(*OUT)
    ctx.data_dir = out  # units/ inside the stage's DVC out

    def play(units: list[Unit]) -> dict:
        return ctx.run_units(units, desc=f"{STAGE} games", what="chunk")

    started = time.perf_counter()
    sets = value_units.value_sets(section, ctx.seed, board_size, komi, sl_path, rl_path, play)
    generation_seconds = time.perf_counter() - started
    splits = split_sets(sets, section, ctx.seed)

    def fitted(unit: Unit, fit: dict, resumed: bool) -> None:
        name = unit.meta["dataset"]
        if name not in CHECKPOINT:  # the continuations of the floor and the curve's smaller fits
            return
        network = value_units.net_from(fit)
        meta = value_units.checkpoint_meta(STAGE, ctx.seed, name, komi, fit)
        path = save_checkpoint(out / CHECKPOINT[name], network, meta=meta)
        params = {f"train.{key}": value for key, value in section["train"].items()}
        run = ctx.tracker.child(name, tags={"dataset": name, "kind": "v_theta"}, params=params)
        for epoch, metrics in value_units.history_steps(fit):
            run.log_metrics(metrics, step=epoch)
        run.log_artifact(path, "checkpoint")
        if name == "one_per_game":  # v_theta, the value net go_eval plays with
            example = test.inputs(network.colour_plane)[:2].astype(np.float32)  # two held-out positions
            ctx.tracker.register_network(run, network, example, "go_value_net", checkpoint=path)
        ctx.tracker.end_child(run)

    test = splits["one_per_game"][1]
    # the floor's continuations first: a run killed in a fit replays none of them
    units = floor_units(test, section, ctx.seed, board_size, komi, rl_path) + fit_units(
        splits, section, ctx.seed, board_size, sl_path
    )
    done = ctx.run_units(units, on_result=fitted, desc=f"{STAGE} floor and fits", what="unit")
    fits = {key.split("/", 1)[1]: result for key, result in done.items() if key.startswith("fit/")}
    floor_outcomes = np.concatenate([result for key, result in done.items() if key.startswith("floor/")])
    floor = value_units.floor_summary(test, fits["one_per_game"], floor_outcomes)
    summary = {name: dataset_summary(sets[name], *splits[name], fits[name]) for name in DATASETS}
    for line in value_units.failed_fit_warnings(summary):
        print(f"warning: {STAGE}: {line}", file=sys.stderr)
    head = value_units.headline(summary, floor, board_size, komi, "/".join(OUT) + "/" + CHECKPOINT["one_per_game"])
    curve = value_units.curve_rows(fits)
    write_series(ctx.root, STAGE, "mse", value_units.mse_rows(fits))
    write_series(ctx.root, STAGE, "mse_vs_games", curve)
    ctx.tracker.parent.log_metrics(value_units.headline_metrics(head))
    games = sum(sets[name].games_played for name in DATASETS)
    write_stage_metrics(
        ctx.root,
        STAGE,
        head,
        {
            "datasets": summary,
            "floor": floor,
            "mse_vs_games": curve,
            "ablation": value_units.ablation_rows(fits, test, floor_outcomes),
        },
        ctx.run_info(
            cpu_time_s=round(time.process_time(), 3),
            games_played=games,
            generation_seconds=round(generation_seconds, 3),
            games_per_second=round(games / generation_seconds, 3),
        ),
    )


if __name__ == "__main__":
    sys.exit(run_stage(STAGE, body, description=__doc__))
