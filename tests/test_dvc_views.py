"""DVC's own views stay readable: metrics/<stage>/ is the metric view of the headline (a few dozen numbers, one
file each with the same keys value, lo, hi, names without spaces), results/<stage>.json the whole document, so
`dvc metrics show` and `dvc metrics diff` are narrow tables; every plot draws one line per group."""

from __future__ import annotations

import csv
import json
import math
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from pglab.plan import STAGES as PIPELINE_STAGES
from pglab.report.claims import claims_json, claims_metric_view
from pglab.tracking.dvc_outputs import (
    METRIC_TABLES,
    count_metrics,
    metric_name,
    metric_view,
    metrics_path,
    read_metric_view,
    results_path,
    stage_metric_view,
    write_metric_view,
    write_stage_metrics,
)

ROOT = Path(__file__).resolve().parents[1]
DVC = Path(sys.executable).parent / "dvc"
STAGES = [stage for stage in PIPELINE_STAGES if stage != "report"]
MAX_METRICS_PER_STAGE = 40
NAME = re.compile(r"^[A-Za-z0-9_-]+$")
ROW_KEYS = {"value", "lo", "hi"}
TERMINAL = 160  # columns: what `dvc metrics show` and `dvc metrics diff` must fit


def leaves(view: dict, prefix: str = ""):
    for key, value in view.items():
        if isinstance(value, dict):
            yield from leaves(value, f"{prefix}{key}.")
        else:
            yield f"{prefix}{key}", value


def is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def tracked_documents() -> dict[str, dict]:
    """Every stage's committed document, results/<stage>.json."""
    out = {}
    for stage in STAGES:
        path = results_path(ROOT, stage)
        doc = json.loads(path.read_text()) if path.is_file() else {}
        if "headline" in doc:
            out[stage] = doc
    return out


HEADLINE = {
    "ratio": {"value": 2.5, "lo": 1.5, "hi": 3.5, "n": 10, "budget": 64},
    "games": 138,
    "best_agent": "rl",
    "tactical": False,
    "ranking": ["rl", "sl"],
    "missing": None,
    "not_finite": float("nan"),
    "ci": "95% Wilson",
    "paper": {"rl_vs_sl_winrate": 0.8},
    "elo": {"mcts_lambda_0.5": {"value": -439.5, "lo": -1472.4, "hi": -244.1}, "gnugo_l1": 0.0, "name": "x"},
    "per_budget": {"8": {"fd": {"value": 1.0, "lo": 0.5, "hi": 2.0}}},
    "baseline alpha_theta=2^-9, alpha_w=2^-6": {"value": -12.3, "lo": -12.8, "hi": -11.7},
}


def test_the_metric_view_keeps_the_numbers_with_their_ci_and_only_the_declared_tables():
    view = metric_view(HEADLINE, tables=["elo"])
    assert view == {
        "ratio": {"value": 2.5, "lo": 1.5, "hi": 3.5},  # an interval's counts (n, budget) stay in results
        "games": {"value": 138},
        "elo.mcts_lambda_0_5": {"value": -439.5, "lo": -1472.4, "hi": -244.1},  # a declared table: a row per entry
        "elo.gnugo_l1": {"value": 0.0},
        "baseline_alpha_theta_2_-9_alpha_w_2_-6": {"value": -12.3, "lo": -12.8, "hi": -11.7},
    }
    assert "per_budget" not in metric_view(HEADLINE, tables=["elo"])  # an undeclared table is left out
    assert metric_view(HEADLINE)["games"] == {"value": 138}
    assert not [name for name in metric_view(HEADLINE) if name.startswith("elo")]


def test_metric_names_have_no_spaces_and_no_dots():
    assert metric_name("alpha=2^-12") == "alpha_2_-12"
    assert metric_name("mcts_lambda_0.5_elo") == "mcts_lambda_0_5_elo"
    assert metric_name(8) == "8"
    assert all(NAME.match(metric_name(k)) for k in HEADLINE)


def test_every_stage_view_of_the_tracked_headlines_is_a_few_dozen_numbers():
    docs = tracked_documents()
    if len(docs) < len(STAGES):
        pytest.skip("the committed results of every stage are needed")
    for stage, doc in docs.items():
        view = stage_metric_view(stage, doc["headline"])
        assert 0 < count_metrics(view) == len(view) <= MAX_METRICS_PER_STAGE, (stage, len(view))
        for name, row in view.items():
            assert "value" in row and set(row) <= ROW_KEYS and all(is_number(v) for v in row.values()), name
            assert all(NAME.match(part) for part in name.split(".")), (stage, name)
        for table in METRIC_TABLES.get(stage, ()):
            assert table in doc["headline"], f"{stage}: declared table {table} is not in its headline"


def test_a_tracked_metric_view_is_the_view_of_its_results_headline():
    """metrics/<stage>/ holds exactly the view of results/<stage>.json's headline, a file per row."""
    stages = [s for s in STAGES if metrics_path(ROOT, s).is_dir()]
    if not stages:
        pytest.skip("metrics/ not written in the long format yet (the pipeline has not run since)")
    for stage in stages:
        doc = json.loads(results_path(ROOT, stage).read_text())
        assert read_metric_view(metrics_path(ROOT, stage)) == stage_metric_view(stage, doc["headline"]), stage


def test_write_stage_metrics_writes_the_document_then_its_view(tmp_path):
    results = {"cells": [{"env": "lqr"}]}
    run = {"wall_time_s": 1.0}
    assert write_stage_metrics(tmp_path, "gait", HEADLINE, results, run) == results_path(tmp_path, "gait")
    doc = json.loads(results_path(tmp_path, "gait").read_text())
    assert doc["headline"]["best_agent"] == "rl" and doc["results"] == results and doc["run"] == run
    assert read_metric_view(metrics_path(tmp_path, "gait")) == stage_metric_view("gait", HEADLINE)
    # a second write with fewer numbers leaves no stale row behind
    write_stage_metrics(tmp_path, "gait", {"games": 3}, results, run)
    assert read_metric_view(metrics_path(tmp_path, "gait")) == {"games": {"value": 3}}


def test_a_write_cut_short_leaves_each_file_whole_and_the_view_never_newer(tmp_path, monkeypatch):
    """os.replace failing (a kill) on the view: the document is new and whole, the old view whole, no temp."""
    import pglab.io

    write_stage_metrics(tmp_path, "gait", {"games": 1}, {}, {})
    old_view = read_metric_view(metrics_path(tmp_path, "gait"))
    real_replace = pglab.io.os.replace

    def replace(src, dst):
        if Path(dst).parent.name == "metrics":
            raise KeyboardInterrupt("killed between the two writes")  # what a kill looks like to the writer
        real_replace(src, dst)

    monkeypatch.setattr(pglab.io.os, "replace", replace)
    with pytest.raises(KeyboardInterrupt, match="killed between the two writes"):
        write_stage_metrics(tmp_path, "gait", {"games": 2}, {}, {})
    assert json.loads(results_path(tmp_path, "gait").read_text())["headline"] == {"games": 2}
    assert read_metric_view(metrics_path(tmp_path, "gait")) == old_view == {"games": {"value": 1}}
    assert not [p for p in tmp_path.rglob("*") if p.name.endswith((".tmp", ".old"))]


def test_the_claims_metric_is_numbers_only():
    docs = tracked_documents()
    claims = claims_json(docs)
    view = claims_metric_view(claims)
    assert all(is_number(v) for row in view.values() for v in row.values())
    assert {n for n in view if n.startswith("verdicts.")} == {f"verdicts.{v}" for v in claims["verdicts"]}
    assert sum(1 for row in view.values() if "verdict_rank" in row) == len(claims["claims"])
    assert set().union(*view.values()) <= ROW_KEYS | {"verdict_rank"}  # four columns in all


def dvc_repo(path: Path, views: dict[str, dict]) -> Path:
    """A git + DVC repository whose only stage declares ``views`` (name -> metric view) as its metrics."""
    path.mkdir(parents=True)
    for name, view in views.items():
        write_metric_view(path / "metrics" / name, view)
    stage = {"cmd": "true", "metrics": [{f"metrics/{name}": {"cache": False}} for name in views]}
    (path / "dvc.yaml").write_text(yaml.safe_dump({"stages": {"views": stage}}))
    env = {"DVC_NO_ANALYTICS": "1", "PATH": f"{DVC.parent}:/usr/bin:/bin", "HOME": str(path)}
    for cmd in (
        ["git", "init", "-q"],
        [str(DVC), "init", "-q"],
        ["git", "add", "-A"],
        ["git", "-c", "user.email=t@t", "-c", "user.name=t", "commit", "-qm", "views"],
    ):
        subprocess.run(cmd, cwd=path, env=env, check=True, capture_output=True)
    return path


def dvc(repo: Path, *args: str) -> str:
    env = {"DVC_NO_ANALYTICS": "1", "PATH": f"{DVC.parent}:/usr/bin:/bin", "HOME": str(repo), "COLUMNS": "1000"}
    return subprocess.run([str(DVC), *args], cwd=repo, env=env, check=True, capture_output=True, text=True).stdout


@pytest.mark.slow  # runs dvc metrics show and diff
@pytest.mark.dvc  # make setup installs dvc: missing, the test fails
def test_dvc_metrics_show_and_diff_of_the_tracked_views_are_readable(tmp_path):
    docs = tracked_documents()
    if len(docs) < len(STAGES):
        pytest.skip("the committed results of every stage are needed")
    views = {stage: stage_metric_view(stage, doc["headline"]) for stage, doc in docs.items()}
    views["claims"] = claims_metric_view(claims_json(docs))
    repo = dvc_repo(tmp_path / "repo", views)
    (revision,) = json.loads(dvc(repo, "metrics", "show", "--json")).values()  # the workspace only
    shown = revision["data"]
    assert set(shown) == {f"metrics/{name}/{row}.json" for name, view in views.items() for row in view}
    for path, entry in shown.items():
        assert " " not in path and set(entry["data"]) <= ROW_KEYS | {"verdict_rank"}, path
        assert all(is_number(v) for v in entry["data"].values()), path
    # both views are long tables (a row per number, four value columns) that fit a terminal
    for command in (["metrics", "show"], ["metrics", "diff", "--all", "HEAD"]):
        rows = dvc(repo, *command).splitlines()
        assert len(rows) > sum(len(view) for view in views.values()), command
        assert max(len(row.rstrip()) for row in rows) <= TERMINAL, (command, max(rows, key=len))


def dvc_yaml_plots() -> list[tuple[str, str, dict]]:
    stages = yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"]
    return [
        (stage, next(iter(entry)), next(iter(entry.values())))
        for stage, spec in stages.items()
        for entry in spec.get("plots", [])
    ]


def template_fields(template: dict) -> set[str]:
    """The data columns a template groups by (color, detail, facet): the fields that are not DVC anchors."""
    found = set()

    def walk(node, key=None):
        if isinstance(node, dict):
            if key in ("color", "detail", "xOffset", "facet") and isinstance(node.get("field"), str):
                found.add(node["field"])
            for k, v in node.items():
                walk(v, k)
        elif isinstance(node, list):
            for v in node:
                walk(v, key)

    walk(template)
    return {f for f in found if not f.startswith("<DVC_METRIC_") and f != "rev"}


def test_every_plot_declares_x_y_titles_and_groups_by_columns_of_its_series():
    plots = dvc_yaml_plots()
    assert len(plots) >= 18
    for _stage, path, props in plots:
        for key in ("template", "x", "y", "title", "x_label", "y_label"):
            assert props.get(key), f"{path}: no {key}"
        header = (ROOT / path).read_text().splitlines()[0].split(",") if (ROOT / path).is_file() else None
        if header is not None:
            assert props["x"] in header and props["y"] in header, path
        if props["template"].endswith(".json"):
            template = json.loads((ROOT / props["template"]).read_text())
            assert "<DVC_METRIC_DATA>" in json.dumps(template), props["template"]
            groups = template_fields(template)
            assert groups, f"{props['template']}: draws every row as one line"
            if header is not None:
                assert groups <= set(header), (path, groups - set(header))
        elif header is not None:
            # a built-in template colours by revision only: one line (or bar) is one row per x (per bar)
            key = props["y"] if props["template"].startswith("bar") else props["x"]
            with (ROOT / path).open() as f:
                keys = [row[key] for row in csv.DictReader(f)]
            assert len(keys) == len(set(keys)), f"{path}: several rows per {key}, drawn as one zigzag line"


def test_dvc_plots_output_is_ignored():
    assert "/dvc_plots/" in (ROOT / ".gitignore").read_text().split()


def test_a_view_swap_cut_between_its_renames_puts_the_old_view_back(tmp_path, monkeypatch):
    """The second rename (new tree into place) failing: the old view is moved back, whole, and no temp stays."""
    import pglab.io

    write_stage_metrics(tmp_path, "gait", {"games": 1}, {}, {})
    real_replace = pglab.io.os.replace

    def replace(src, dst):
        if Path(src).name == ".gait.tmp":
            raise KeyboardInterrupt("killed before the rename")
        real_replace(src, dst)

    monkeypatch.setattr(pglab.io.os, "replace", replace)
    with pytest.raises(KeyboardInterrupt, match="killed before the rename"):
        write_stage_metrics(tmp_path, "gait", {"games": 2}, {}, {})
    assert read_metric_view(metrics_path(tmp_path, "gait")) == {"games": {"value": 1}}
    assert sorted(p.name for p in (tmp_path / "metrics").iterdir()) == ["gait"]
