"""MLflow tracking: tags on every run, batched metrics, no run left RUNNING."""

import os
import signal
import subprocess
import sys
import textwrap

import pytest
from mlflow.tracking import MlflowClient

from pglab.tracking import StageTracker

TAGS = ("pglab.git_commit", "pglab.git_dirty", "pglab.dvc_stage", "pglab.params_hash", "pglab.profile")


@pytest.fixture
def store(tmp_path, monkeypatch):
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    return uri


def _runs(uri, experiment):
    client = MlflowClient(tracking_uri=uri)
    exp = client.get_experiment_by_name(experiment)
    return client.search_runs([exp.experiment_id], max_results=1000)


@pytest.mark.slow  # logs 3,600 metrics to a sqlite store
def test_parent_and_children_carry_tags_and_metrics(store, tmp_path):
    with StageTracker(tmp_path, "study", "study", {"a": {"b": 1}}, "h123", "tiny") as tr:
        for i in range(3):
            run = tr.child(f"c{i}", tags={"estimator": f"e{i}"}, params={"i": i})
            run.log_metrics({f"grad/m{j}": float(j) for j in range(1200)})  # > one log_batch call
            tr.end_child(run)
    runs = _runs(store, "study")
    assert len(runs) == 4
    parent = [r for r in runs if r.data.tags["pglab.role"] == "parent"][0]
    assert parent.data.params["a.b"] == "1"
    for r in runs:
        assert r.info.status == "FINISHED"
        assert all(t in r.data.tags for t in TAGS)
        assert r.data.tags["pglab.profile"] == "tiny" and r.data.tags["pglab.params_hash"] == "h123"
    children = [r for r in runs if r.data.tags["pglab.role"] == "child"]
    assert {r.data.tags["mlflow.parentRunId"] for r in children} == {parent.info.run_id}
    assert all(len(r.data.metrics) == 1200 for r in children)


def test_artifacts_of_a_sqlite_store_go_beside_the_database(store, tmp_path, monkeypatch):
    cwd = tmp_path / "elsewhere"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    (tmp_path / "fig.svg").write_text("<svg/>")
    with StageTracker(tmp_path, "artifacts", "artifacts", {}, "h", "default") as tr:
        tr.parent.log_artifact(tmp_path / "fig.svg", "figures")
    assert list((tmp_path / "mlartifacts" / "artifacts").rglob("fig.svg"))
    assert not (cwd / "mlruns").exists()


def test_an_exception_ends_runs_failed(store, tmp_path):
    with pytest.raises(RuntimeError, match="boom"), StageTracker(tmp_path, "fails", "fails", {}, "h", "default") as tr:
        tr.child("c", tags={})
        raise RuntimeError("boom")
    assert {r.info.status for r in _runs(store, "fails")} == {"FAILED"}


SCRIPT = textwrap.dedent(
    """
    import sys, time
    from pathlib import Path
    from pglab.tracking import StageTracker
    with StageTracker(Path(sys.argv[1]), "killed", "killed", {}, "h", "default") as tr:
        tr.child("c", tags={})
        print("ready", flush=True)
        time.sleep(120)
    """
)


def _start(tmp_path):
    proc = subprocess.Popen([sys.executable, "-c", SCRIPT, str(tmp_path)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready"
    return proc


@pytest.mark.slow  # a stage subprocess, signalled
def test_sigterm_ends_runs_killed(store, tmp_path):
    proc = _start(tmp_path)
    proc.send_signal(signal.SIGTERM)
    proc.wait(timeout=60)
    assert {r.info.status for r in _runs(store, "killed")} == {"KILLED"}


@pytest.mark.slow  # two stage subprocesses, one SIGKILLed
def test_runs_of_a_sigkilled_stage_are_swept_by_the_next_execution(store, tmp_path):
    proc = _start(tmp_path)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=60)
    assert {r.info.status for r in _runs(store, "killed")} == {"RUNNING"}  # what kill -9 leaves
    with StageTracker(tmp_path, "killed", "killed", {}, "h", "default"):
        pass
    statuses = sorted(r.info.status for r in _runs(store, "killed"))
    assert statuses == ["FINISHED", "KILLED", "KILLED"]


def test_dvc_temp_experiments_log_into_the_real_repository(tmp_path, monkeypatch):
    from pglab.tracking.mlflow_tracker import tracking_uri

    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    temp = tmp_path / "repo" / ".dvc" / "tmp" / "exps" / "standalone" / "tmpab12"
    assert tracking_uri(temp) == f"sqlite:///{(tmp_path / 'repo' / 'mlflow.db').resolve()}"
    assert tracking_uri(tmp_path / "repo") == f"sqlite:///{(tmp_path / 'repo' / 'mlflow.db').resolve()}"


def test_experiments_open_on_their_runs_and_runs_carry_the_dvc_experiment(store, tmp_path, monkeypatch):
    monkeypatch.setenv("DVC_EXP_NAME", "lean-pika")
    with StageTracker(tmp_path, "study", "study", {}, "h1", "tiny") as tr:
        tr.end_child(tr.child("c", tags={}))
    client = MlflowClient(tracking_uri=store)
    assert client.get_experiment_by_name("study").tags["mlflow.experimentKind"] == "custom_model_development"
    assert {r.data.tags["pglab.dvc_exp"] for r in _runs(store, "study")} == {"lean-pika"}


def test_a_headline_becomes_flat_parent_metrics_with_legal_names():
    from pglab.stage import headline_metrics

    flat = headline_metrics(
        {
            "ratio": {"garnet": {"value": 1.5, "lo": 1.2, "hi": 1.9}},
            "by_config": {"alpha=2^-12": 3.0},
            "best": "mcts",
            "paper": {"elo": 2890},
            "flag": True,
            "missing": float("nan"),
        }
    )
    assert flat == {
        "headline/ratio/garnet": 1.5,
        "headline/ratio/garnet/lo": 1.2,
        "headline/ratio/garnet/hi": 1.9,
        "headline/by_config/alpha_2_-12": 3.0,
    }


def test_a_damaged_store_is_one_clear_error_naming_the_file(tmp_path, monkeypatch):
    from pglab.tracking import TrackingError

    db = tmp_path / "mlflow.db"
    db.write_bytes(b"SQLite format 3\x00" + os.urandom(4096))  # a header and garbage: what a torn copy leaves
    monkeypatch.setenv("MLFLOW_TRACKING_URI", f"sqlite:///{db}")
    import re

    pattern = re.escape(f"{db}: the MLflow store cannot be read") + ".*" + re.escape(f"mv {db} {db}.damaged")
    with pytest.raises(TrackingError, match=pattern), StageTracker(tmp_path, "study", "study", {}, "h1", "tiny"):
        pass


def test_a_store_copied_from_another_checkout_is_refused_naming_both_paths(tmp_path, monkeypatch):
    import shutil

    from pglab.tracking import TrackingError

    original, copy = tmp_path / "original", tmp_path / "copy"
    original.mkdir()
    monkeypatch.setenv("MLFLOW_TRACKING_URI", f"sqlite:///{original / 'mlflow.db'}")
    with StageTracker(original, "study", "study", {}, "h1", "tiny"):
        pass
    shutil.copytree(original, copy)
    monkeypatch.setenv("MLFLOW_TRACKING_URI", f"sqlite:///{copy / 'mlflow.db'}")
    import re

    both = re.escape(f"{original / 'mlartifacts' / 'study'}, not beside this store ({copy / 'mlartifacts' / 'study'})")
    with pytest.raises(TrackingError, match=both), StageTracker(copy, "study", "study", {}, "h1", "tiny"):
        pass
    assert not (original / "mlartifacts").exists() or not any((original / "mlartifacts").rglob("*.json"))


def test_every_dvc_output_is_excluded_from_the_dirty_check():
    """A stage's outs, metrics and plots are rewritten by `dvc repro` itself: a tracked one outside
    DVC_WRITTEN would tag every later stage's runs dirty (results/ once was)."""
    from pathlib import Path

    import yaml

    from pglab.tracking.provenance import DVC_WRITTEN

    stages = yaml.safe_load((Path(__file__).resolve().parents[1] / "dvc.yaml").read_text())["stages"]
    outputs = [
        next(iter(entry)) if isinstance(entry, dict) else entry
        for spec in stages.values()
        for section in ("outs", "metrics", "plots")
        for entry in spec.get(section, [])
    ]
    assert outputs
    assert {Path(path).parts[0] for path in outputs} <= set(DVC_WRITTEN)
