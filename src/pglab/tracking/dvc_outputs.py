"""DVC outputs of a stage: ``results/<stage>.json``, its metric view ``metrics/<stage>.json`` and
``plots/<stage>/<series>.csv``.

``results/<stage>.json`` is the stage's whole document, in three parts:

- ``headline``: the stage's key numbers (what the report and the claims quote);
- ``results``: everything else that is a function of params + seed only;
- ``run``: what differs between two executions with the same params (MLflow
  run ids, wall time, git commit, unit costs).  The reproducibility test
  compares ``headline`` and ``results`` and ignores ``run``.

``metrics/<stage>.json`` (the DVC metric: what ``dvc metrics show/diff`` and
``dvc exp show`` print) is :func:`metric_view` of the headline and nothing else,
so those views stay a few dozen numbers per stage.  Everything that reads a
stage's numbers reads ``results/<stage>.json`` (:func:`read_stage_results`).
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from pglab.io import read_json, write_csv, write_json

# Headline keys that are not this run's numbers: published anchors and prose.
NOT_MEASURED_HERE = ("paper", "source", "ci")

# The headline tables (dicts keyed by env, estimator, method, entrant ...) that a stage's metric view lists,
# one number (the point estimate) per entry.  A table not named here stays in results/<stage>.json only.
METRIC_TABLES: dict[str, tuple[str, ...]] = {
    "gradient_study": (
        "baseline_variance_ratio",
        "optimal_baseline_variance_ratio",
        "compatible_rel_bias",
        "generic_rel_bias",
        "natural_gradient_cosine",
        "no_discount_weight_rel_bias",
    ),
    "learning": ("short_corridor_final_value", "sutton_barto_final_value", "inverted_pendulum_final_return"),
    "gait": ("learned_speed_mm_s", "improvement_ratio", "fall_rate"),
    "go_eval": ("elo",),
}


def results_path(root: Path, stage: str) -> Path:
    return Path(root) / "results" / f"{stage}.json"


def metrics_path(root: Path, stage: str) -> Path:
    return Path(root) / "metrics" / f"{stage}.json"


def series_path(root: Path, stage: str, name: str) -> Path:
    return Path(root) / "plots" / stage / f"{name}.csv"


def metric_name(key: Any) -> str:
    """A headline key as a DVC metric name: runs of characters other than letters, digits, _ and - become
    one _ ('alpha=2^-12' -> 'alpha_2_-12', 'mcts_lambda_0.5' -> 'mcts_lambda_0_5'): no spaces, and no dots,
    which DVC reads as nesting."""
    return re.sub(r"[^A-Za-z0-9_-]+", "_", str(key)).strip("_") or "_"


def _number(x: Any) -> float | int | None:
    """A finite number (bools, strings, None, NaN and lists are not metrics)."""
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
        return None
    return x


def _is_interval(x: Any) -> bool:
    return isinstance(x, Mapping) and "value" in x


def _entry(name: str, x: Any, with_ci: bool) -> dict[str, float | int]:
    """One headline entry: a number -> {name: x}; an interval {value, lo, hi, ...} -> name, name_lo, name_hi
    (``with_ci``) or name alone; its counts (n, games, budget, d) stay in the results file."""
    if _is_interval(x):
        parts = {name: x.get("value")}
        if with_ci:
            parts.update({f"{name}_lo": x.get("lo"), f"{name}_hi": x.get("hi")})
        return {key: value for key, value in parts.items() if _number(value) is not None}
    v = _number(x)
    return {} if v is None else {name: v}


def metric_view(headline: Mapping[str, Any], tables: Iterable[str] = ()) -> dict[str, Any]:
    """The DVC metric view of a headline: its numbers and nothing else.

    - a number -> ``<name>``; an interval {value, lo, hi, ...} -> ``<name>``, ``<name>_lo``, ``<name>_hi``;
    - a table (any other dict) named in ``tables`` -> {``<name>``: {``<key>``: point estimate}} (DVC shows
      ``<name>.<key>``; the entries' CIs stay in the results file); any other table is left out;
    - strings, bools, lists, nulls and the keys of :data:`NOT_MEASURED_HERE` are left out;
    - names are :func:`metric_name` of the keys.
    """
    tables = set(tables)
    view: dict[str, Any] = {}
    for key, x in headline.items():
        if key in NOT_MEASURED_HERE:
            continue
        name = metric_name(key)
        if isinstance(x, Mapping) and not _is_interval(x):
            if key in tables:
                table = {}
                for k, value in x.items():
                    table.update(_entry(metric_name(k), value, with_ci=False))
                if table:
                    view[name] = table
            continue
        view.update(_entry(name, x, with_ci=True))
    return view


def stage_metric_view(stage: str, headline: Mapping[str, Any]) -> dict[str, Any]:
    """:func:`metric_view` with the stage's declared tables (:data:`METRIC_TABLES`)."""
    return metric_view(headline, METRIC_TABLES.get(stage, ()))


def count_metrics(view: Mapping[str, Any]) -> int:
    """How many numbers a metric view holds (the columns it adds to ``dvc metrics show``)."""
    return sum(count_metrics(v) if isinstance(v, Mapping) else 1 for v in view.values())


def write_stage_metrics(
    root: Path, stage: str, headline: Mapping[str, Any], results: Mapping[str, Any], run: Mapping[str, Any]
) -> Path:
    """results/<stage>.json (the whole document), then metrics/<stage>.json (its metric view); returns the
    results path.  Each file is replaced atomically; the view is written second, so a view is never newer
    than the document it is derived from."""
    path = write_json(results_path(root, stage), {"headline": headline, "results": results, "run": run})
    write_json(metrics_path(root, stage), stage_metric_view(stage, headline))
    return path


def read_stage_results(root: Path, stage: str) -> dict[str, Any]:
    """results/<stage>.json: {"headline", "results", "run"}; a missing or corrupt file is an error naming it."""
    return read_json(results_path(root, stage))


def write_series(
    root: Path, stage: str, name: str, rows: Iterable[Mapping[str, Any]], columns: list[str] | None = None
) -> Path:
    return write_csv(series_path(root, stage, name), rows, columns)
