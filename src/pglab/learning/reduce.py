"""The reduce of stage ``learning``: its units' results, in plan order -> headline, results, series.

Every statistic across units is taken here: the IQM of normalised final
returns over all curve envs (stratified bootstrap CI, Agarwal et al. 2021) and
the mean final pendulum return over seeds (t interval).  Wall times go to the
run block only (:attr:`Reduced.estimator_seconds`), never into ``results``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from pglab.learning.stats import iqm_stratified_bootstrap, mean_ci
from pglab.learning.units import SHORT_CORRIDOR_OPTIMUM
from pglab.units import kind_of

ALIASED_CELLS = ["c0", "c1", "c2", "c3", "c4"]
ALIASED_SERIES = ("best_deterministic", "q_learning_epsilon_greedy", "softmax", "uniform")


@dataclass(frozen=True)
class Outcomes:
    """The units' results sorted by kind, each kind in plan order."""

    optima: dict[str, dict]  # env -> optimum_unit's result
    curves: list[dict]
    sutton_barto: dict
    aliased: dict
    pennies: dict
    pendulum: list[dict]

    @classmethod
    def of(cls, by_key: dict[str, Any]) -> Outcomes:
        def kind(name: str) -> list:
            return [r for key, r in by_key.items() if kind_of(key) == name]

        return cls(
            optima={r["env"]: r for r in kind("optimum")},
            curves=kind("curve"),
            sutton_barto=by_key["sutton_barto/all"],
            aliased=by_key["aliased/all"],
            pennies=by_key["pennies/all"],
            pendulum=kind("pendulum"),
        )


@dataclass(frozen=True)
class Reduced:
    """What the stage writes."""

    headline: dict[str, Any]
    results: dict[str, Any]
    series: dict[str, tuple[list[dict[str, Any]], list[str] | None]]  # name -> (rows, columns)
    headline_metrics: dict[str, float]  # the parent MLflow run's headline/* metrics
    units: dict[str, Any]  # every unit's full result (data/learning/units.json)
    estimator_seconds: dict[str, float]  # "<env>/<estimator>" -> wall time of its curve (run block)


def normalised_iqm(out: Outcomes, estimators: list[str], resamples: int, seed: int) -> dict[str, dict]:
    """Per estimator, the IQM over all envs' seeds of (J_final - J_start) / (J* - J_start), with a 95% CI.

    0 is where every curve starts, 1 the env's exact optimum over the
    log-linear class; the CI is a stratified bootstrap (runs resampled within
    each env), so envs with different scales pool into one number.
    """
    aggregate = {}
    for est in estimators:
        scores = {}
        for r in out.curves:
            if r["estimator"] == est:
                start, best = r["J_start"], out.optima[r["env"]]["J_star_loglinear"]
                scores[r["env"]] = (np.array(r["J_final"]) - start) / (best - start)
        aggregate[est] = iqm_stratified_bootstrap(scores, resamples, seed)
    return aggregate


def pendulum_final(out: Outcomes, methods: list[str]) -> dict[str, dict]:
    """Per method, the mean final return over its seeds with a 95% t interval."""
    return {method: mean_ci([r["final_return"] for r in out.pendulum if r["method"] == method]) for method in methods}


def headline(out: Outcomes, pend_final: dict[str, dict]) -> dict[str, Any]:
    sutton_barto, aliased, pennies = out.sutton_barto, out.aliased, out.pennies
    return {
        "short_corridor_final_value": {r["estimator"]: r["final"] for r in out.curves if r["env"] == "short_corridor"},
        "short_corridor_optimum": SHORT_CORRIDOR_OPTIMUM,
        "short_corridor_optimum_at_horizon": out.optima.get("short_corridor", {}).get("J_star_loglinear"),
        "sutton_barto_final_value": {cfg["label"]: cfg["final_value"] for cfg in sutton_barto["configs"]},
        "aliased_stochastic_success_rate": aliased["softmax"]["success_rate"],
        "aliased_best_deterministic_success_rate": aliased["best_deterministic"]["success_rate"],
        "aliased_q_learning_success_rate": aliased["q_learning_epsilon_greedy"]["success_rate"],
        "aliased_horizon": aliased["horizon"],
        "pennies_last_iterate_dist_to_nash": pennies["exact"]["last_dist"],
        "pennies_average_dist_to_nash": pennies["exact"]["average_dist"],
        "pennies_sampled_last_iterate_dist_to_nash": pennies["sampled"]["last_dist"],
        "pennies_sampled_average_dist_to_nash": pennies["sampled"]["average_dist"],
        "inverted_pendulum_final_return": pend_final,
        "inverted_pendulum_max_return": 1000.0,
    }


def results(out: Outcomes, aggregate: dict[str, dict]) -> dict[str, Any]:
    """Everything else that is a function of params + seed (long trajectories are in the series)."""
    sutton_barto, pennies = out.sutton_barto, out.pennies
    return {
        "optima": out.optima,
        # wall time differs between executions: it goes to the run block, not to results
        "curves": [
            {key: value for key, value in r.items() if key not in ("J_lo", "J_hi", "J_iqm", "seconds")}
            for r in out.curves
        ],
        "aggregate_iqm_normalised": aggregate,
        "sutton_barto": {
            "truncated": sutton_barto["truncated"],
            "runs": sutton_barto["runs"],
            "episodes": sutton_barto["episodes"],
            "configs": [
                {key: value for key, value in cfg.items() if not key.startswith("return_")}
                for cfg in sutton_barto["configs"]
            ],
        },
        "aliased": out.aliased,
        "pennies": {
            key: (
                {entry: entry_value for entry, entry_value in value.items() if "trajectory" not in entry}
                if isinstance(value, dict)
                else value
            )
            for key, value in pennies.items()
        },
        "pendulum": [_pendulum_result(r) for r in out.pendulum],
    }


def _pendulum_result(r: dict) -> dict:
    """A pendulum run without its per-update series; the GAE critic's error as its median over updates."""
    out = {k: v for k, v in r.items() if k not in ("returns", "env_steps", "critic_error")}
    if "critic_error" in r:
        out["critic_error_median"] = float(np.median(r["critic_error"]))
    return out


def series(out: Outcomes) -> dict[str, tuple[list[dict], list[str] | None]]:
    """plots/learning/<name>.csv: name -> (rows, columns where the series may be empty)."""
    sutton_barto_out, aliased_out, pennies_out = out.sutton_barto, out.aliased, out.pennies
    curves = [
        {
            "env": r["env"],
            "estimator": r["estimator"],
            "episodes": episode_count,
            "J": J_mean,
            "J_lo": lo,
            "J_hi": hi,
            "J_iqm": q,
            "J_star": out.optima[r["env"]]["J_star_loglinear"],
        }
        for r in out.curves
        for episode_count, J_mean, lo, hi, q in zip(r["episodes"], r["J_mean"], r["J_lo"], r["J_hi"], r["J_iqm"])
    ]
    sutton_barto = [
        {
            "figure": cfg["figure"],
            "config": cfg["label"],
            "episode": i + 1,
            "return": J_mean,
            "return_lo": lo,
            "return_hi": hi,
        }
        for cfg in sutton_barto_out["configs"]
        for i, (J_mean, lo, hi) in enumerate(zip(cfg["return_mean"], cfg["return_lo"], cfg["return_hi"]))
    ]
    aliased = [
        {
            "policy": name,
            "cell": cell,
            "success": aliased_out[name]["success_by_cell"][i],
            "steps": aliased_out[name]["steps_by_cell"][i],
            **{a: aliased_out[name]["probs_mean"][i][j] for j, a in enumerate("NESW")},
        }
        for name in ALIASED_SERIES
        for i, cell in enumerate(ALIASED_CELLS)
    ]
    pennies = [
        {"mode": mode, "iteration": i * pennies_out["every"], "p": t[0], "q": t[1], "p_avg": a[0], "q_avg": a[1]}
        for mode in ("exact", "sampled")
        for i, (t, a) in enumerate(zip(pennies_out[mode]["trajectory"], pennies_out[mode]["average_trajectory"]))
    ]
    pendulum = [
        {"method": r["method"], "seed": r["seed"], "env_steps": s, "return": v}
        for r in out.pendulum
        for s, v in zip(r["env_steps"], r["returns"])
    ]
    return {
        "curves": (curves, None),
        "sutton_barto": (sutton_barto, None),
        "aliased": (aliased, None),
        "pennies": (pennies, None),
        "pendulum": (pendulum, ["method", "seed", "env_steps", "return"]),
    }


def _headline_metrics(head: dict[str, Any]) -> dict[str, float]:
    """The headline's point values as flat MLflow metric names."""
    return {
        "headline/aliased_stochastic_success_rate": head["aliased_stochastic_success_rate"]["value"],
        "headline/aliased_best_deterministic_success_rate": head["aliased_best_deterministic_success_rate"],
        "headline/pennies_last_iterate_dist_to_nash": head["pennies_last_iterate_dist_to_nash"],
        "headline/pennies_average_dist_to_nash": head["pennies_average_dist_to_nash"],
        **{
            f"headline/short_corridor_final_value/{key}": value["value"]
            for key, value in head["short_corridor_final_value"].items()
        },
        **{
            f"headline/inverted_pendulum_final_return/{key}": value["value"]
            for key, value in head["inverted_pendulum_final_return"].items()
        },
    }


def reduce(section: dict[str, Any], seed: int, by_key: dict[str, Any]) -> Reduced:
    """The stage's outputs from its units' results (key -> result, in plan order)."""
    out = Outcomes.of(by_key)
    aggregate = normalised_iqm(out, section["curves"]["estimators"], section["curves"]["bootstrap"], seed)
    head = headline(out, pendulum_final(out, section["pendulum"]["methods"]))
    return Reduced(
        headline=head,
        results=results(out, aggregate),
        series=series(out),
        headline_metrics=_headline_metrics(head),
        units={
            "curves": out.curves,
            "sutton_barto": out.sutton_barto,
            "aliased": out.aliased,
            "pennies": out.pennies,
            "pendulum": out.pendulum,
            "optima": out.optima,
        },
        estimator_seconds={f"{r['env']}/{r['estimator']}": r["seconds"] for r in out.curves},
    )
