"""The gait stage's results as pure functions of its runs: headline, per-method summary, series rows."""

from __future__ import annotations

import numpy as np

from pglab.analysis.intervals import t_interval
from pglab.gait.gait import LOWER, PARAM_NAMES, UPPER

PAPER = {
    "start_mm_s": 150.0,
    "learned_mm_s": 291.0,
    "traversals": 1000,
    "powell_mm_s": 270.0,
    "hill_climbing_mm_s": 296.5,
}
"""Kohl & Stone (2004): < 150 -> ~291 mm/s in ~1000 traversals; other ERS-210 gaits for comparison."""
AT_BOUND = 0.01
"""A parameter within this fraction of its range from a bound counts as 'on the bound'."""


def summarise(results: list[dict], methods: list[str], budget: int) -> tuple[dict, dict]:
    """headline and results parts of results/gait.json (pure functions of the runs)."""
    by_method = {method: [result for result in results if result["method"] == method] for method in methods}
    start = t_interval([r["speed_start"] for r in by_method[methods[0]]])  # the same traversals for every method
    span = UPPER - LOWER
    per_method = {}
    for method_name, runs in by_method.items():
        theta = np.array([run["theta_final"] for run in runs])
        near_lo = (theta - LOWER) <= AT_BOUND * span
        near_hi = (UPPER - theta) <= AT_BOUND * span
        per_method[method_name] = {
            "learned_speed_mm_s": t_interval([run["speed_final"] for run in runs]),
            "improvement_ratio": t_interval([run["speed_final"] / run["speed_start"] for run in runs]),
            "search_fall_rate": sum(run["falls"] for run in runs) / sum(run["evaluations"] for run in runs),
            "learned_fall_rate": float(np.mean([run["fall_rate_final"] for run in runs])),
            "evaluations_used": [run["evaluations"] for run in runs],
            "iterations": [run["iterations"] for run in runs],
            "runs_at_lower_bound": {n: int(k) for n, k in zip(PARAM_NAMES, near_lo.sum(0)) if k},
            "runs_at_upper_bound": {n: int(k) for n, k in zip(PARAM_NAMES, near_hi.sum(0)) if k},
            "best_seed": int(runs[int(np.argmax([run["speed_final"] for run in runs]))]["seed"]),
        }
    headline = {
        "start_speed_mm_s": start,
        "learned_speed_mm_s": {method_name: value["learned_speed_mm_s"] for method_name, value in per_method.items()},
        "evaluations": budget,
        "improvement_ratio": {method_name: value["improvement_ratio"] for method_name, value in per_method.items()},
        "paper_improvement_ratio": round(PAPER["learned_mm_s"] / PAPER["start_mm_s"], 3),
        "fall_rate": {method_name: value["search_fall_rate"] for method_name, value in per_method.items()},
        "ci": "mean over seeds with a two-sided 95% Student-t interval",
    }
    out = {
        "paper": PAPER,
        "methods": per_method,
        "param_names": list(PARAM_NAMES),
        "theta_start": results[0]["theta_start"],
        "runs": [
            {
                key: result[key]
                for key in (
                    "method",
                    "seed",
                    "evaluations",
                    "iterations",
                    "falls",
                    "fall_rate",
                    "speed_start",
                    "speed_final",
                    "fall_rate_start",
                    "fall_rate_final",
                    "theta_final",
                )
            }
            for result in results
        ],
    }
    return headline, out


def curve_rows(results: list[dict]) -> list[dict]:
    rows = []
    for result in results:
        for rec in result["records"]:
            row = {
                "method": result["method"],
                "seed": result["seed"],
                "iteration": rec["iteration"],
                "evaluations": rec["evaluations"],
                "speed_mm_s": rec["speed_mean"],
                "speed_max_mm_s": rec["speed_max"],
                "fall_rate": rec["fall_rate"],
                "step_norm": rec["step_norm"],
            }
            if "speed_theta" in rec:
                row["theta_speed_mm_s"] = rec["speed_theta"]
            rows.append(row)
    return rows


def param_rows(results: list[dict], methods: list[str]) -> list[dict]:
    rows = []
    start = results[0]["theta_start"]
    for method in methods:
        theta = np.array([result["theta_final"] for result in results if result["method"] == method])
        for i, name in enumerate(PARAM_NAMES):
            interval = t_interval(theta[:, i])
            rows.append(
                {
                    "method": method,
                    "param": name,
                    "start": start[i],
                    "learned": interval["value"],
                    "learned_lo": interval["lo"],
                    "learned_hi": interval["hi"],
                    "lower": float(LOWER[i]),
                    "upper": float(UPPER[i]),
                }
            )
    return rows
