"""DVC stage ``gait``: Kohl & Stone's Aibo gait search (lecture §9.5.1) against its baselines, in MuJoCo.

Reads ``gait`` from params.yaml; every (method, seed) search on the same
traversal budget is one unit of work (``pglab.gait.plan``), run on the
executor the environment names.  A finished search is stored under
``data/gait/units/``: a re-run after a kill reuses the stored searches and
recomputes only those that were in flight, so it writes exactly the metrics
of an uninterrupted run.

Writes results/gait.json, plots/gait/{curves,params}.csv, data/gait/runs.json,
data/gait/learned/<method>_s<seed>.json and reports/figures/gait_filmstrip.png;
one MLflow child run per (method, seed), logged as its search arrives, with
per-iteration metrics (step = traversals used).
"""

from __future__ import annotations

import sys
from functools import partial
from pathlib import Path
from typing import Any

from pglab.gait.gait import PARAM_NAMES
from pglab.gait.plan import best_run, configs, filmstrip_labels, filmstrip_summary, plan
from pglab.gait.render import filmstrip_png
from pglab.gait.summary import curve_rows, param_rows, summarise
from pglab.io import atomic_write_bytes, write_json
from pglab.stage import StageContext, run_stage
from pglab.tracking import write_series, write_stage_metrics
from pglab.units import Unit

STAGE = "gait"
FILMSTRIP = "reports/figures/gait_filmstrip.png"


def record_metrics(rec: dict) -> dict:
    """Per-iteration metrics, with the same names for every method."""
    out = {
        "gait/speed_mm_s": rec["speed_mean"],
        "gait/speed_max_mm_s": rec["speed_max"],
        "gait/fall_rate": rec["fall_rate"],
        "gait/step_norm": rec["step_norm"],
        "gait/iteration": rec["iteration"],
    }
    if "speed_theta" in rec:
        out["gait/theta_speed_mm_s"] = rec["speed_theta"]
        out["gait/theta_fall_rate"] = rec["fall_rate_theta"]
    out.update({f"theta/{name}": value for name, value in zip(PARAM_NAMES, rec["theta"])})
    return out


def track_search(ctx: StageContext, unit: Unit, result: dict, resumed: bool) -> None:
    """One search's MLflow child run (its whole curve, then the learned gait) and its learned-gait file."""
    section = ctx.section
    method, seed = unit.meta["method"], unit.meta["seed"]
    run = ctx.tracker.child(
        f"{method}/seed={seed}",
        tags={"method": method, "seed": seed, "resumed": resumed},
        params={
            "method": method,
            "seed": seed,
            "evaluations": section["evaluations"],
            **{f"search.{key}": value for key, value in section["search"].items()},
            **{f"evaluation.{key}": value for key, value in section["evaluation"].items()},
        },
    )
    for rec in result["records"]:
        run.log_metrics(record_metrics(rec), step=rec["evaluations"])
    run.log_metrics(
        {
            "gait/start_speed_mm_s": result["speed_start"],
            "gait/learned_speed_mm_s": result["speed_final"],
            "gait/learned_fall_rate": result["fall_rate_final"],
            "gait/search_fall_rate": result["fall_rate"],
            "gait/evaluations": result["evaluations"],
        },
        step=result["evaluations"],
    )
    run.log_params({f"learned.{name}": round(value, 6) for name, value in zip(PARAM_NAMES, result["theta_final"])})
    learned = write_json(
        ctx.root / "data" / STAGE / "learned" / f"{method}_s{seed}.json", dict(zip(PARAM_NAMES, result["theta_final"]))
    )
    run.log_artifact(learned)
    ctx.tracker.end_child(run)


def write_filmstrip(ctx: StageContext, best: dict[str, Any]) -> Path:
    """The start gait and the best learned one, rendered to reports/figures/gait_filmstrip.png."""
    _, evaluation = configs(ctx.section)
    film = ctx.section["filmstrip"]
    png = filmstrip_png(
        [best["theta_start"], best["theta_final"]],
        filmstrip_labels(best),
        evaluation,
        ctx.seed,
        film["frames"],
        film["width"],
        film["height"],
    )
    return atomic_write_bytes(ctx.root / FILMSTRIP, png)


def body(ctx: StageContext) -> None:
    section = ctx.section
    by_key = ctx.run_units(plan(section, ctx.seed), on_result=partial(track_search, ctx), what="search")
    results = list(by_key.values())  # plan order: methods x seeds

    headline, out = summarise(results, section["methods"], section["evaluations"])
    best = best_run(results)
    film = write_filmstrip(ctx, best)
    out["filmstrip"] = filmstrip_summary(best, FILMSTRIP)
    runs_json = write_json(ctx.root / "data" / STAGE / "runs.json", results)
    write_series(ctx.root, STAGE, "curves", curve_rows(results))
    write_series(ctx.root, STAGE, "params", param_rows(results, section["methods"]))
    ctx.tracker.parent.log_artifact(film)
    ctx.tracker.parent.log_artifact(runs_json)
    ctx.tracker.parent.log_metrics(
        {
            "headline/start_speed_mm_s": headline["start_speed_mm_s"]["value"],
            **{
                f"headline/learned_speed_mm_s/{method}": interval["value"]
                for method, interval in headline["learned_speed_mm_s"].items()
            },
            **{
                f"headline/improvement_ratio/{method}": interval["value"]
                for method, interval in headline["improvement_ratio"].items()
            },
        }
    )
    write_stage_metrics(
        ctx.root,
        STAGE,
        headline,
        out,
        ctx.run_info(runs=len(results), threads=section["threads"] or "auto", filmstrip_file=str(film)),
    )


if __name__ == "__main__":
    sys.exit(run_stage(STAGE, body, description=__doc__))
