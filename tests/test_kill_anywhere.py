"""Kill -9 anywhere: a stage of each kind in the tiny pipeline, SIGKILLed mid-run, reruns to the same results.

Starting from the finished tiny pipeline (a copy of it), a stage of each kind
(KILL_POINTS) has its unit store deleted so the stage must compute again;
``dvc repro -f -s <stage>`` runs in its own process group, and the whole group
(DVC, the driver, its workers) gets SIGKILL at a point read from the stage's
own progress: its unit store holding a given share of the stage's planned
units, go_rl's stored update steps, or a progress line (go_sl, which runs in
its driver alone; go_value's second wave starting).  Right after the kill no output may be truncated;
the rerun, on the serial backend (one process, no pool: the killed run had two
workers), must then

* write the uninterrupted run's ``headline``, ``results`` and plot series exactly
  (docs/DESIGN.md, "Reproducibility": whatever the backend or the number of workers);
* reuse every unit the killed run stored and compute only the others
  (docs/DESIGN.md, "Units of work": a kill loses at most the units in flight);
* leave no MLflow run of the stage RUNNING (the killed one is swept KILLED);
* ignore what a write cut short by the kill left (a hidden temp file);
* leave ``dvc status`` clean but for the report: every output but the
  wall-clock numbers is byte-identical to before, so no later stage sees a
  changed dependency.

gradient_study, the one stage on an executor that no kill point reruns, is
rerun whole on the serial backend by
``test_gradient_study_reruns_serially_to_the_same_results``; the ray backend
runs the whole tiny pipeline in test_pipeline_e2e.py.
"""

from __future__ import annotations

import contextlib
import csv
import json
import os
import pickle
import re
import shutil
import signal
import subprocess
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import TINY_EXECUTOR
from repo_copy import BIN
from repo_copy import run as run_checked
from stage_results import plot_rows, read_stage_results

pytestmark = pytest.mark.slow

DVC = str(BIN / "dvc")
WORKERS = int(TINY_EXECUTOR["PGLAB_WORKERS"])
KILL_TIMEOUT = 600.0
"""Seconds a killed run may take to reach its kill point (a loaded machine is slow, never this slow)."""
GONE_TIMEOUT = 60.0
"""Seconds the killed processes (and the GNU Go engines they started) may take to disappear."""

UNIT_STORES = {
    "gradient_study": "data/gradient_study/units",
    "learning": "data/learning/units",
    "gait": "data/gait/units",
    "go_expert_data": "data/go/expert/units",
    "go_rl": "data/go/rl/units",
    "go_value": "data/go/value/units",
    "go_eval": "data/go/eval/units",
    "deep_gradients": "data/deep_gradients/units",
}
"""Each stage's unit store (its driver's ``ctx.data_dir`` or data/<stage>, then units/)."""


@dataclass(frozen=True)
class KillPoint:
    """Where one run is killed: ``share`` of its planned units stored, or ``progress`` matching its log."""

    stage: str
    share: float | None = None  # kill once the store holds this share of the planned units
    remaining: int | None = None  # kill once no more than this many planned units are not stored
    updates: int | None = None  # go_rl: kill once this many update steps are stored
    progress: str | None = None  # a regex the run's progress output reaches (a stage without units, or a wave's start)

    @property
    def name(self) -> str:
        what = (
            f"{self.share:.0%}"
            if self.share is not None
            else f"{self.remaining}-left"
            if self.remaining is not None
            else f"{self.updates}-updates"
            if self.updates is not None
            else "progress"
        )
        return f"{self.stage}@{what}"


KILL_POINTS = [
    # one kill point per kind of stage (each kill-and-rerun costs a stage run and three DVC calls):
    # units of the executor pool with numeric results (learning: gradient_study's kind, killed and rerun in less
    # time, and exercised by no other test of the slow set)
    KillPoint("learning", share=0.5),
    # units of the pool that also write binary artifacts (the filmstrip PNG, the learned gaits)
    KillPoint("gait", share=0.5),
    # a stage run in its driver alone, no unit store: p_sigma trained and its checkpoint replaced, the games
    # against GNU Go under way (go_rollout is of the same kind and trains in well under a second)
    KillPoint("go_sl", progress=r"go_sl: timing and \d+ games"),
    # a stage whose units include serial update steps
    KillPoint("go_rl", updates=2),
    # games generated in units, then fits: killed as the second wave starts. A share of the store is no kill
    # point here: the parent registers v_theta as the first fit arrives, while the workers finish the rest,
    # whose results it then stores within milliseconds (seen in CI: all 8 stored before the kill landed)
    KillPoint("go_value", progress=r"go_value floor and fits: +0%"),
    # GNU Go engines in pool workers: the tournament
    KillPoint("go_eval", share=0.5),
    # two waves on the pool whose second is planned from the first's results (PPO runs, then the chunks and
    # critic checks at their checkpoints)
    KillPoint("deep_gradients", share=0.5),
    # go_expert_data (GNU Go self-play in pool workers) is killed late by
    # test_a_late_kill_loses_at_most_the_units_in_flight, with every check of kill_and_rerun
]
LATE_KILL = KillPoint("go_expert_data", remaining=WORKERS)
RERUN_SERIALLY = {"PGLAB_EXECUTOR": "serial"}
"""The reruns' backend: what the killed runs on two pool workers computed, one process computes again."""


# ------------------------------------------------------------------ the copy and what it held


def stage_outputs(root: Path, stage: str) -> list[Path]:
    """Every file the stage writes (its DVC outs, metrics and plots), as they are on disk now."""
    spec = yaml.safe_load((root / "dvc.yaml").read_text())["stages"][stage]
    files: list[Path] = []
    for section in ("outs", "metrics", "plots"):
        for entry in spec.get(section, []):
            path = root / (next(iter(entry)) if isinstance(entry, dict) else entry)
            files.extend(sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path])
    return [p for p in files if p.exists()]


def finished(metrics: dict) -> dict:
    """What params + seed decide in a metrics file (``run`` differs between executions)."""
    return {"headline": metrics["headline"], "results": metrics["results"]}


def plot_series(root: Path, stage: str) -> dict[str, list[dict]]:
    """The stage's plot tables, by path (``plot_rows``: without the timing columns)."""
    spec = yaml.safe_load((root / "dvc.yaml").read_text())["stages"][stage]
    paths = [root / (next(iter(entry)) if isinstance(entry, dict) else entry) for entry in spec.get("plots", [])]
    return {str(path.relative_to(root)): plot_rows(path) for path in paths if path.suffix == ".csv" and path.is_file()}


@pytest.fixture(scope="module")
def killable(tiny_pipeline, tmp_path_factory):
    """A private copy of the finished tiny pipeline (of its untouched snapshot) and its metrics.

    The copy starts a fresh MLflow store: the original's experiments keep their
    artifacts in the original checkout, which a stage run in a copy refuses.
    """
    root = tmp_path_factory.mktemp("kill") / "repo"
    shutil.copytree(tiny_pipeline["pristine"], root, symlinks=True)
    (root / "mlflow.db").unlink(missing_ok=True)
    shutil.rmtree(root / "mlartifacts", ignore_errors=True)
    env = {**tiny_pipeline["env"], "PYTHONPATH": str(root / "src")}
    reference = {path.stem: json.loads(path.read_text()) for path in (root / "results").glob("*.json")}
    series = {stage: plot_series(root, stage) for stage in reference if stage != "claims"}
    assert not stale_stages(root, env), "the finished tiny pipeline is not up to date"
    rows: list[str] = []
    yield {
        "root": root,
        "env": env,
        "reference": reference,
        "series": series,
        "logs": tmp_path_factory.mktemp("kill-logs"),
        "rows": rows,
    }
    print(f"\nkill -9 anywhere (tiny profile, {TINY_EXECUTOR}):", *rows, sep="\n  ")


# ------------------------------------------------------------------ killing a run


def stored_units(store: Path, kind: str | None = None) -> int:
    """Finished units in a store (atomic writes: a ``.*.tmp`` is a write the kill cut short, not a unit)."""
    if not store.is_dir():
        return 0
    prefix = "" if kind is None else f"{kind}_"
    return sum(1 for p in store.glob("*.pkl") if p.name.startswith(prefix))


def processes_in(root: Path) -> list[str]:
    """Processes running in the copy (their working directory inside it): the killed run's, GNU Go's."""
    found = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            cwd = os.readlink(proc / "cwd")
            cmd = (proc / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace").strip()
            state = next((line for line in (proc / "status").read_text().splitlines() if line.startswith("State:")), "")
        except OSError:  # gone meanwhile, or not ours to read
            continue
        if (cwd == str(root) or cwd.startswith(f"{root}/")) and "zombie" not in state:
            found.append(f"{proc.name}: {cmd[:120]}")
    return found


@dataclass
class Killed:
    seconds: float  # from start to the kill
    stored: int  # units in the store right after the kill


def kill_when(root: Path, env: dict, stage: str, ready: Callable[[str], bool], log_path: Path) -> Killed:
    """``dvc repro -f -s stage`` in its own process group, SIGKILLed as a whole once ``ready(log)`` holds."""
    started = time.monotonic()
    with log_path.open("w") as log:
        proc = subprocess.Popen(
            [DVC, "repro", "-f", "-s", stage],
            cwd=root,
            env=env,
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
    try:
        while not ready(log_path.read_text(errors="replace")):
            if proc.poll() is not None:
                pytest.fail(
                    f"{stage} finished (exit {proc.returncode}) before its kill point:\n"
                    f"{log_path.read_text(errors='replace')[-2000:]}"
                )
            if time.monotonic() - started > KILL_TIMEOUT:
                pytest.fail(f"{stage} did not reach its kill point within {KILL_TIMEOUT:.0f} s")
            time.sleep(0.05)
        seconds = time.monotonic() - started
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=GONE_TIMEOUT)
    deadline = time.monotonic() + GONE_TIMEOUT
    while (left := processes_in(root)) and time.monotonic() < deadline:
        time.sleep(0.2)
    # GNU Go engines run in their own sessions: they must still end once their worker is gone
    assert not left, "processes outlived the kill:\n" + "\n".join(left)
    store = UNIT_STORES.get(stage)
    return Killed(seconds, stored_units(root / store) if store else 0)


# ------------------------------------------------------------------ what a kill must never leave


def check_whole(path: Path) -> None:
    """Read the file completely with the reader of its kind: a truncated output fails here."""
    suffix = path.suffix
    if suffix == ".json":
        json.loads(path.read_text())
    elif suffix == ".csv":
        rows = list(csv.reader(path.read_text().splitlines()))
        assert rows and all(len(row) == len(rows[0]) for row in rows), f"{path}: ragged CSV"
    elif suffix == ".pkl":
        with path.open("rb") as f:
            pickle.load(f)
    elif suffix == ".npz":
        with np.load(path, allow_pickle=False) as table:
            for name in table.files:
                table[name]
    elif suffix == ".pt":
        import torch

        torch.load(path, map_location="cpu", weights_only=False)
    elif suffix == ".sgf":
        from pglab.go.rules.sgf import read_sgf

        read_sgf(path)
    elif suffix == ".png":
        data = path.read_bytes()
        assert data.startswith(b"\x89PNG") and data.endswith(b"IEND\xaeB`\x82"), f"{path}: truncated PNG"


def check_no_partial_output(root: Path, stage: str) -> list[Path]:
    """Every visible output of ``stage`` and every results/metrics file reads whole; returns leftover temps.

    A write the kill cut short is a hidden ``.name.*.tmp`` beside its target
    (pglab.io.atomic_write_bytes), or a hidden ``.name.tmp``/``.name.old`` tree
    beside a metric view (pglab.io.atomic_write_tree): readers never see it and
    the next write of the target leaves none of its own; the target itself is
    the old or the new file, whole.
    """
    temps = []
    every_json = [*sorted((root / "results").glob("*.json")), *sorted((root / "metrics").rglob("*.json"))]
    for path in [*stage_outputs(root, stage), *every_json]:
        hidden_tree = any(part.startswith(".") and part.endswith((".tmp", ".old")) for part in path.parent.parts)
        if hidden_tree or (path.name.startswith(".") and path.name.endswith(".tmp")):
            temps.append(path)
            continue
        try:
            check_whole(path)
        except Exception as e:  # any reader's error: the file is damaged
            pytest.fail(f"{path.relative_to(root)} is damaged after the kill: {type(e).__name__}: {e}")
    return temps


def cut_short_write(target: Path) -> Path:
    """What a kill during ``atomic_write_bytes(target, ...)`` leaves: a hidden temp holding part of the data.

    The kills above rarely land inside a write (a write takes milliseconds, a
    unit seconds), so each test leaves one such file on purpose.
    """
    data = target.read_bytes()
    temp = target.parent / f".{target.name}.killed.tmp"
    temp.write_bytes(data[: len(data) // 2])
    return temp


def runs_of(root: Path, stage: str) -> list:
    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=f"sqlite:///{root / 'mlflow.db'}")
    experiments = [e.experiment_id for e in client.search_experiments()]
    return client.search_runs(experiments, filter_string=f"tags.`pglab.dvc_stage` = '{stage}'", max_results=5000)


def stale_stages(root: Path, env: dict) -> set[str]:
    """The stages ``dvc status`` finds changed.

    A rerun rewrites its metrics and timing plots with this execution's wall
    times (their ``run`` block, seconds per estimate), so the report, which
    reads them, is always stale after one; any other stage listed means some
    output the rerun wrote differs from the uninterrupted run's, byte for byte.
    """
    out = run_checked([DVC, "status", "--json"], root, env).stdout
    return set(json.loads(out[out.index("{") :]))


# ------------------------------------------------------------------ the test


def ready_signal(point: KillPoint, store: Path | None, planned: int) -> tuple[Callable[[str], bool], int]:
    """The kill condition on the run's log and store, and the stored units it waits for."""
    if point.progress is not None:
        pattern = re.compile(point.progress)
        return (lambda log: pattern.search(log) is not None), 0
    if point.updates is not None:
        return (lambda log: stored_units(store, "update") >= point.updates), point.updates
    if point.remaining is not None:
        target = planned - point.remaining
    else:
        target = min(planned - 1, max(1, round(point.share * planned)))
    return (lambda log: stored_units(store) >= target), target


def kill_and_rerun(killable: dict, point: KillPoint) -> dict:
    """Kill a run of ``point.stage`` at ``point``, rerun it, check everything a kill must keep; its run.units."""
    root, env, stage = killable["root"], killable["env"], point.stage
    started = time.monotonic()
    reference = killable["reference"][stage]
    planned = reference["run"]["units"]["planned"]
    store = root / UNIT_STORES[stage] if stage in UNIT_STORES else None
    if store is not None:
        shutil.rmtree(store)  # every unit must be computed again: the kill has something to interrupt
    ready, target = ready_signal(point, store, planned)
    killed = kill_when(root, env, stage, ready, killable["logs"] / f"{point.name}.killed.log")
    temps = check_no_partial_output(root, stage)
    planted = cut_short_write(stage_outputs(root, stage)[0])  # in a DVC out: .dvcignore keeps it out of its hash

    rerun_env = {**{k: v for k, v in env.items() if k != "PGLAB_WORKERS"}, **RERUN_SERIALLY}
    run_checked([DVC, "repro", "-f", "-s", stage], root, rerun_env, timeout=1200)
    metrics = read_stage_results(root, stage)
    if store is not None:
        assert killed.stored < planned, f"{stage}: the kill landed after all {planned} units were stored"
    assert metrics["run"]["executor"] == ("none" if reference["run"]["executor"] == "none" else "serial")
    assert finished(metrics) == finished(reference), f"{stage}: the rerun after a kill changed its results"
    assert plot_series(root, stage) == killable["series"][stage], f"{stage}: the rerun after a kill changed a plot"
    units = metrics["run"]["units"]
    assert units["planned"] == planned
    if store is not None:
        # every unit the killed run stored is reused, and only the others are computed
        assert units["resumed"] == killed.stored, (units, killed.stored)
        assert units["computed"] == planned - killed.stored, (units, killed.stored)
    check_no_partial_output(root, stage)

    runs = runs_of(root, stage)
    running = [r.info.run_id for r in runs if r.info.status == "RUNNING"]
    assert not running, f"{stage}: runs left RUNNING after the rerun: {running}"
    parents = [r.info.status for r in runs if r.data.tags.get("pglab.role") == "parent"]
    assert "KILLED" in parents, f"{stage}: the killed run is not marked KILLED: {parents}"

    stale = stale_stages(root, env)
    assert stale <= {"report"}, f"dvc status after {stage}'s rerun: {sorted(stale)} changed"
    # a finished stage removes the temporaries left in its data folder; later tests count only their own
    planted.unlink(missing_ok=True)
    killable["rows"].append(
        f"{point.name:24s} killed after {killed.seconds:5.1f} s with {killed.stored:3d}/{planned:<3d} units stored "
        f"(target {target}); rerun resumed {units['resumed']:3d}, computed {units['computed']:3d}; "
        f"{len(temps)} temp file(s) cut short; {time.monotonic() - started:5.1f} s"
    )
    return units


@pytest.mark.parametrize("point", KILL_POINTS, ids=lambda p: p.name)
def test_a_stage_killed_mid_run_reruns_to_the_same_results(killable, point):
    kill_and_rerun(killable, point)


def test_a_late_kill_loses_at_most_the_units_in_flight(killable):
    """Killed with only ``workers`` games not stored (~90% of go_expert_data), the rerun plays just those.

    The killed run had at most one unit per worker in flight; everything it had
    finished is in the store, so the work lost is at most ``workers`` units.
    """
    units = kill_and_rerun(killable, LATE_KILL)
    lost = units["computed"]
    print(
        f"\nlate kill of go_expert_data: {lost} of {units['planned']} games recomputed "
        f"({lost / units['planned']:.1%} of the stage)"
    )
    assert lost <= WORKERS


def test_gradient_study_reruns_serially_to_the_same_results(killable):
    """The one stage on an executor that no kill point reruns, rerun whole on the serial backend: the results and
    plots of the run on two pool workers.  (go_rollout and go_sl run in their drivers alone: no backend.)"""
    root, env, reference = killable["root"], killable["env"], killable["reference"]
    pooled = {stage for stage, metrics in reference.items() if metrics.get("run", {}).get("executor") == "processes"}
    assert pooled - {point.stage for point in [*KILL_POINTS, LATE_KILL]} == {"gradient_study"}
    shutil.rmtree(root / UNIT_STORES["gradient_study"])  # computed again, not resumed
    rerun_env = {**{k: v for k, v in env.items() if k != "PGLAB_WORKERS"}, **RERUN_SERIALLY}
    run_checked([DVC, "repro", "-f", "-s", "gradient_study"], root, rerun_env, timeout=1200)
    metrics = read_stage_results(root, "gradient_study")
    assert metrics["run"]["executor"] == "serial"
    assert finished(metrics) == finished(reference["gradient_study"]), "serial and processes differ"
    assert plot_series(root, "gradient_study") == killable["series"]["gradient_study"], "a plot differs"
    assert stale_stages(root, env) <= {"report"}
