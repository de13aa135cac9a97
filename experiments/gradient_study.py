"""DVC stage ``gradient_study``: bias and variance of every estimator against the exact gradient.

Reads ``gradient_study`` from params.yaml; writes metrics/gradient_study.json (headline
numbers of SPEC §5 with 95% CIs, per-estimator unbiasedness tests), plots/gradient_study/
{quality,cost,ratios,optimal_ratios,fd_vs_sf}.csv and data/gradient_study/estimates.npz;
one MLflow child run per (env, estimator, budget), all with the same metric names.
"""

from __future__ import annotations

import io
import sys

import numpy as np
from tqdm import tqdm

from pglab.estimators.registry import get
from pglab.io import atomic_write_bytes
from pglab.stage import StageContext, run_stage
from pglab.studies import gradient as study
from pglab.tracking import write_series, write_stage_metrics

STAGE = "gradient_study"


FD_ESTIMATORS = ["fd_forward", "fd_central", "fd_lstsq", "fd_lstsq_joint", "fd_kohl_stone"]
CHILD_METRICS = ("bias", "bias_lo", "bias_hi", "variance", "variance_lo", "variance_hi", "mse", "mse_lo", "mse_hi",
                 "rel_mse", "rel_mse_lo", "rel_mse_hi", "cosine", "cosine_lo", "cosine_hi", "grad_norm", "p_value",
                 "t2", "rank", "env_steps", "episodes", "mse_x_steps")
"""Every child run logs exactly these grad/* metrics (plus cost/*), so runs compare column by column."""


def _child_metrics(cell: study.Cell) -> dict[str, float]:
    row = cell.row()
    # NaN (e.g. a test on zero-variance estimates) would be dropped by the tracker: log -1 instead
    out = {f"grad/{k}": float(row[k]) if row[k] == row[k] else -1.0 for k in CHILD_METRICS}
    out.update({"cost/env_steps": cell.env_steps, "cost/seconds_per_estimate": cell.seconds})
    return out


def _headline(cells: list[study.Cell], p: dict, seed: int) -> tuple[dict, dict]:
    """The headline numbers of issue #3 (each with a 95% CI) and the by-budget tables behind them."""
    B = p["bootstrap"]
    top = lambda ratios: {env: {**r[max(r, key=int)], "budget": int(max(r, key=int))} for env, r in ratios.items()}  # noqa: E731
    base = study.baseline_variance_ratios(cells, B, seed)
    opt = study.variance_ratios(cells, "reinforce", "reinforce_optimal_baseline", B, seed)
    garnets = [env for env, spec in p["envs"].items() if spec["mdp"] == "garnet"]
    fd = study.fd_over_sf_mse_per_step([c for c in cells if c.env in garnets], FD_ESTIMATORS, "reinforce_baseline", B, seed)
    rel = lambda name: {env: study.rel_bias(c) for env, c in study.top_budget_cells(cells, name).items()}  # noqa: E731
    ng = {
        env: {**c.natural_gradient_cosine.as_dict(), "budget": c.budget}
        for env, c in study.top_budget_cells(cells, "ac_compatible").items()
        if c.natural_gradient_cosine is not None
    }
    headline = {
        "baseline_variance_ratio": top(base),
        "optimal_baseline_variance_ratio": top(opt),
        "compatible_rel_bias": rel("ac_compatible"),
        "generic_rel_bias": rel("ac_generic"),
        "fd_over_sf_mse_per_step": {str(next(iter(v.values()))["d"]): v for v in fd.values()},
        "natural_gradient_cosine": ng,
        "no_discount_weight_rel_bias": rel("reinforce_no_discount_weight"),
        "budget": max(c.budget for c in cells),
        "repetitions": p["repetitions"],
    }
    return headline, {"baseline": base, "optimal": opt, "fd_over_sf": fd}


def body(ctx: StageContext) -> None:
    p = ctx.section
    jobs = study.plan(p)
    cells = []
    for env, spec, est, b in tqdm(jobs, desc=STAGE, unit="cell", file=sys.stderr):
        cell = study.run_cell(env, spec, est, b, p["repetitions"], p["bootstrap"], ctx.seed)
        cells.append(cell)
        run = ctx.tracker.child(
            f"{env}/{est}/N={b}",
            tags={"env": env, "estimator": est, "budget": b, "family": get(est).family},
            params={
                "env": env, "estimator": est, "budget": b, "repetitions": p["repetitions"], "mdp": spec["mdp"],
                "seed": ctx.seed, "cell_seed": study.cell_seed(ctx.seed, env, est, b),
            },
        )
        run.log_metrics(_child_metrics(cell))
        ctx.tracker.end_child(run)

    headline, tables = _headline(cells, p, ctx.seed)
    envs_with_cells = list(dict.fromkeys(c.env for c in cells))
    results = {
        "exact_checks": {
            "short_corridor": study.short_corridor_exact(),
            "pgt_vs_autograd_max_abs": {env: study.pgt_vs_autograd(p["envs"][env]) for env in envs_with_cells},
        },
        "exact_grad": {env: next(c.grad for c in cells if c.env == env).tolist() for env in envs_with_cells},
        "baseline_variance_ratio_by_budget": tables["baseline"],
        "optimal_baseline_variance_ratio_by_budget": tables["optimal"],
        "unbiasedness": study.unbiasedness(cells),
        "ratio_interval": "jackknife on the log ratio (pglab.analysis.gradient_quality.ratio_interval)",
        "cells": [c.row() for c in cells],
    }
    # Everything is computed above; outputs are written only now, so a failure
    # cannot leave series of this run beside metrics of the last one.
    buf = io.BytesIO()
    np.savez_compressed(buf, **{f"{c.env}/{c.estimator}/{c.budget}": c.G for c in cells})
    write_series(ctx.root, STAGE, "quality", [c.row() for c in cells])
    write_series(ctx.root, STAGE, "cost", [c.cost_row() for c in cells])
    ratio_cols = ["env", "budget", "value", "lo", "hi"]
    for name, key in (("ratios", "baseline"), ("optimal_ratios", "optimal")):
        write_series(
            ctx.root, STAGE, name,
            [{"env": env, "budget": int(b), **iv} for env, r in tables[key].items() for b, iv in r.items()],
            columns=ratio_cols,  # empty without the pair of estimators
        )
    write_series(
        ctx.root, STAGE, "fd_vs_sf",
        [{"env": env, "estimator": fd, **iv} for env, r in tables["fd_over_sf"].items() for fd, iv in r.items()],
        columns=["env", "estimator", "value", "lo", "hi", "budget", "d"],
    )
    npz = atomic_write_bytes(ctx.root / "data" / STAGE / "estimates.npz", buf.getvalue())
    ctx.tracker.parent.log_artifact(npz)
    flat = {}
    for key in ("baseline_variance_ratio", "optimal_baseline_variance_ratio", "compatible_rel_bias", "generic_rel_bias",
                "natural_gradient_cosine", "no_discount_weight_rel_bias"):
        flat.update({f"headline/{key}/{env}": iv["value"] for env, iv in headline[key].items()})
    for d, by_fd in headline["fd_over_sf_mse_per_step"].items():
        flat.update({f"headline/fd_over_sf_mse_per_step/d{d}/{fd}": iv["value"] for fd, iv in by_fd.items()})
    ctx.tracker.parent.log_metrics(flat)
    write_stage_metrics(ctx.root, STAGE, headline, results, ctx.run_info(cells=len(cells)))


if __name__ == "__main__":
    sys.exit(run_stage(STAGE, body, description=__doc__))
