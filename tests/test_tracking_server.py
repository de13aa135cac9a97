"""A team's tracking server: stages with ``MLFLOW_TRACKING_URI=http://...`` send everything over HTTP.

An ``mlflow server`` on 127.0.0.1 (its own sqlite backend and artifact root in
a temporary directory) receives every run, tag, metric and artifact of the
gradient_study and gait stages on the tiny profile, with the smaller sections
of tests/small_sections.py (every kind of child run and artifact, a few of
each); checked through its REST API.  A server killed while a stage runs stops
the stage with one line naming the URI; the stage's files are whole, and a
rerun resumes from the unit store.  The tests with a server are slow; two fast
ones check the tracker's error handling without one.
"""

from __future__ import annotations

import contextlib
import json
import os
import pickle
import re
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest
from mlflow.tracking import MlflowClient
from repo_copy import BIN, tiny_copy
from small_sections import GAIT, GRADIENT_STUDY, use_sections
from stage_driver import load_driver
from stage_results import read_stage_results

from pglab.stage import headline_metrics
from pglab.studies import gradient_children
from pglab.tracking import read_metric_view, write_metric_view

STAGES = ("gradient_study", "gait")  # the cheapest stages with child runs; gait logs artifacts on every run
SECTIONS = {"gradient_study": GRADIENT_STUDY, "gait": GAIT}  # gait: >= 2 searches, for the kill between them
READY_TIMEOUT_S = 120  # `mlflow server` needs ~8 CPU-s to answer (without its job runner; with it ~25)
KILLED_STAGE_TIMEOUT_S = 300
# the metrics' run block: one child run per cell and GAE lambda / search
CHILD_COUNT = {"gradient_study": "child_runs", "gait": "runs"}
REQUIRED_TAGS = (
    "pglab.git_commit",
    "pglab.git_dirty",
    "pglab.dvc_stage",
    "pglab.params_hash",
    "pglab.profile",
    "pglab.pid",
    "pglab.host",
    "pglab.role",
)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    """``mlflow server`` on 127.0.0.1 with its backend and artifacts in ``directory`` (started by :meth:`start`)."""

    def __init__(self, directory: Path, port: int | None = None):
        self.directory = directory
        self.port = port or free_port()
        self.uri = f"http://127.0.0.1:{self.port}"
        self.artifacts = directory / "artifacts"
        self.process: subprocess.Popen | None = None

    def start(self) -> Server:
        self.directory.mkdir(parents=True, exist_ok=True)
        env = {k: v for k, v in os.environ.items() if not k.startswith("MLFLOW_")}
        # no job runner: it serves MLflow's GenAI jobs (nine more processes, ~15 CPU-s at each start), never
        # a run, a metric or an artifact
        env["MLFLOW_SERVER_ENABLE_JOB_EXECUTION"] = "false"
        self.process = subprocess.Popen(
            [
                str(BIN / "mlflow"),
                "server",
                "--backend-store-uri",
                f"sqlite:///{self.directory / 'server.db'}",
                "--artifacts-destination",
                str(self.artifacts),
                "--host",
                "127.0.0.1",
                "--port",
                str(self.port),
                "--workers",
                "1",
            ],
            cwd=self.directory,
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,  # its own process group: kill() takes its web workers with it
        )
        deadline = time.time() + READY_TIMEOUT_S
        while True:
            try:
                with urllib.request.urlopen(f"{self.uri}/health", timeout=2) as answer:
                    if answer.status == 200:
                        return self
            except OSError:
                pass
            if self.process.poll() is not None or time.time() > deadline:
                self.kill()
                raise AssertionError(f"mlflow server on port {self.port} did not become ready")
            time.sleep(0.5)

    def kill(self) -> None:
        """SIGKILL the server and its workers: as if its machine went away."""
        if self.process is not None and self.process.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.process.pid, signal.SIGKILL)
            self.process.wait(timeout=30)

    def client(self) -> MlflowClient:
        return MlflowClient(tracking_uri=self.uri)


def run_in_process(stage: str, repo: Path, uri: str) -> int:
    """The stage's driver in this process on repo/params.yaml, tracking to ``uri``, serial executor."""
    module = load_driver(stage)
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("MLFLOW_TRACKING_URI", uri)
        mp.setenv("PGLAB_EXECUTOR", "serial")
        return module.run_stage(
            module.STAGE, module.body, description=module.__doc__, argv=["--params", str(repo / "params.yaml")]
        )


def stage_metrics(repo: Path, stage: str) -> dict:
    return read_stage_results(repo, stage)


def stage_runs(client: MlflowClient, stage: str) -> list:
    experiment = client.get_experiment_by_name(stage)
    assert experiment is not None, f"no experiment {stage!r} on the server"
    return client.search_runs([experiment.experiment_id], max_results=5000)


def artifact_files(client: MlflowClient, run_id: str, path: str | None = None) -> list[str]:
    """Every artifact file of a run, as paths relative to its artifact root."""
    out = []
    for item in client.list_artifacts(run_id, path):
        out.extend(artifact_files(client, run_id, item.path) if item.is_dir else [item.path])
    return out


def test_no_server_at_the_uri_is_one_tracking_error_naming_it(monkeypatch, tmp_path):
    """Nothing listens: one TrackingError naming the URI (with user:password hidden), MLflow's variables restored."""
    from pglab.tracking import StageTracker, TrackingError

    port = free_port()  # closed again: connections are refused
    monkeypatch.setenv("MLFLOW_TRACKING_URI", f"http://team:secret@127.0.0.1:{port}")
    monkeypatch.setenv("MLFLOW_HTTP_REQUEST_MAX_RETRIES", "0")  # a user's setting wins over the stages' defaults
    monkeypatch.delenv("MLFLOW_HTTP_REQUEST_TIMEOUT", raising=False)
    tracker = StageTracker(tmp_path, "gradient_study", "gradient_study", {"a": 1}, "hash", "tiny")
    with pytest.raises(TrackingError, match=rf"http://127\.0\.0\.1:{port}") as error, tracker:
        pass
    message = str(error.value)
    assert f"http://127.0.0.1:{port}" in message and "secret" not in message
    assert "connection refused, 1 try)" in message and "unit store" in message
    assert error.value.__cause__ is None  # one error, not a chain of retries
    assert os.environ["MLFLOW_HTTP_REQUEST_MAX_RETRIES"] == "0" and "MLFLOW_HTTP_REQUEST_TIMEOUT" not in os.environ


def test_a_failed_end_of_the_runs_never_hides_the_stage_error(monkeypatch, tmp_path):
    """The stage's own error is the one raised when ending its runs fails too; without one, the end's error is."""
    from pglab.tracking import StageTracker, TrackingError

    monkeypatch.setenv("MLFLOW_TRACKING_URI", f"sqlite:///{tmp_path / 'mlflow.db'}")
    retries = os.environ.get("MLFLOW_HTTP_REQUEST_MAX_RETRIES")

    def gone(*args, **kwargs):
        raise TrackingError("the MLflow tracking server at http://127.0.0.1:1 does not answer")

    for stage_error in (TrackingError("the server is gone"), ValueError("a bug in the stage"), None):
        tracker = StageTracker(tmp_path, "gradient_study", "gradient_study", {"a": 1}, "hash", "tiny")
        expected = type(stage_error) if stage_error else TrackingError
        words = str(stage_error) if stage_error else "does not answer"
        with pytest.raises(expected, match=re.escape(words)) as raised, tracker:
            child = tracker.child("cell", tags={})
            monkeypatch.setattr(child, "end", gone)
            monkeypatch.setattr(tracker.parent, "end", gone)
            if stage_error is not None:
                raise stage_error
        assert raised.value is stage_error or (stage_error is None and "does not answer" in str(raised.value))
        assert raised.value.__context__ is None or stage_error is None  # no second error chained on
        assert os.environ.get("MLFLOW_HTTP_REQUEST_MAX_RETRIES") == retries  # the one-try setting was undone


@pytest.fixture(scope="module")
def tracked(tmp_path_factory):
    """gradient_study and gait (SECTIONS) run against a fresh server; the server stays up for the checks."""
    base = tmp_path_factory.mktemp("tracking_server")
    repo, env = tiny_copy(base / "repo", {})
    use_sections(repo, env, SECTIONS)
    server = Server(base / "server").start()
    try:
        for stage in STAGES:
            assert run_in_process(stage, repo, server.uri) == 0, stage
        yield {"repo": repo, "server": server}
    finally:
        server.kill()


@pytest.mark.slow
def test_every_run_and_tag_reaches_the_server(tracked):
    repo, client = tracked["repo"], tracked["server"].client()
    for stage in STAGES:
        m = stage_metrics(repo, stage)
        runs = stage_runs(client, stage)
        parents = [r for r in runs if r.data.tags.get("pglab.role") == "parent"]
        children = [r for r in runs if r.data.tags.get("pglab.role") == "child"]
        assert [r.info.run_id for r in parents] == [m["run"]["mlflow_parent_run_id"]], stage
        assert len(children) == m["run"][CHILD_COUNT[stage]] > 0, stage
        for r in runs:
            assert r.info.status == "FINISHED", (stage, r.info.run_name)
            tags = r.data.tags
            assert all(tags.get(name) for name in REQUIRED_TAGS), (stage, sorted(tags))
            assert tags["pglab.dvc_stage"] == stage and tags["pglab.profile"] == "tiny"
            assert tags["pglab.git_commit"] == m["run"]["git_commit"] != "unknown"
            assert tags["pglab.params_hash"] == m["run"]["params_hash"]
        assert all(r.data.tags["mlflow.parentRunId"] == parents[0].info.run_id for r in children), stage
        if m["run"]["executor"] != "none":  # a stage that ran units tags the executor that ran them
            assert parents[0].data.tags["pglab.executor"] == m["run"]["executor"] == "serial", stage


@pytest.mark.slow
def test_every_metric_reaches_the_server(tracked):
    repo, client = tracked["repo"], tracked["server"].client()
    for stage in STAGES:
        runs = stage_runs(client, stage)
        parent = next(r for r in runs if r.data.tags["pglab.role"] == "parent")
        # the parent carries the headline, number for number
        for name, value in headline_metrics(stage_metrics(repo, stage)["headline"]).items():
            assert parent.data.metrics[name] == pytest.approx(value, rel=1e-12), (stage, name)
    children = [r for r in stage_runs(client, "gradient_study") if r.data.tags["pglab.role"] == "child"]
    cells = {
        f"{c['env']}/{c['estimator']}/N={c['budget']}": c
        for c in stage_metrics(repo, "gradient_study")["results"]["cells"]
    }
    lambdas = stage_metrics(repo, "gradient_study")["results"]["gae"]["lambdas"]
    sweep_children = [r for r in children if r.info.run_name.startswith("gae/")]
    # the exact-variance units (exact/<env>, garnet_sweep/d=<d>) have their own child runs, with exact/* metrics
    exact_children = [r for r in children if any(name.startswith("exact/") for name in r.data.metrics)]
    assert exact_children and not any(name.startswith("grad/") for r in exact_children for name in r.data.metrics)
    assert len(children) - len(sweep_children) - len(exact_children) == len(cells)
    for r in (r for r in children if r not in exact_children):
        assert {f"grad/{k}" for k in gradient_children.CHILD_METRICS} <= set(r.data.metrics), r.info.run_name
        if r in sweep_children:  # a GAE sweep's lambda: measured like a cell, tagged with its lambda
            assert float(r.data.tags["lambda"]) in lambdas, r.info.run_name
            continue
        assert r.data.metrics["grad/mse"] == pytest.approx(cells[r.info.run_name]["mse"], rel=1e-12)
    # gait: each search's whole curve, one point per iteration, at its step (traversals used)
    searches = {(s["method"], s["seed"]): s for s in json.loads((repo / "data" / "gait" / "runs.json").read_text())}
    for r in (r for r in stage_runs(client, "gait") if r.data.tags["pglab.role"] == "child"):
        search = searches[(r.data.tags["method"], int(r.data.tags["seed"]))]
        history = client.get_metric_history(r.info.run_id, "gait/speed_mm_s")
        assert [(h.step, h.value) for h in sorted(history, key=lambda h: h.step)] == [
            (rec["evaluations"], pytest.approx(rec["speed_mean"], rel=1e-12)) for rec in search["records"]
        ]


@pytest.mark.slow
def test_every_artifact_reaches_the_server_byte_for_byte(tracked, tmp_path):
    repo, server = tracked["repo"], tracked["server"]
    client = server.client()
    expected = {
        "gradient_study": {"parent": ["estimates.npz"]},
        "gait": {"parent": ["gait_filmstrip.png", "runs.json"]},
    }
    local = {
        "estimates.npz": repo / "data" / "gradient_study" / "estimates.npz",
        "gait_filmstrip.png": repo / "reports" / "figures" / "gait_filmstrip.png",
        "runs.json": repo / "data" / "gait" / "runs.json",
    }
    sent = 0
    for stage in STAGES:
        for r in stage_runs(client, stage):
            files = artifact_files(client, r.info.run_id)
            sent += len(files)
            if r.data.tags["pglab.role"] == "parent":
                assert sorted(files) == expected[stage]["parent"], stage
            elif stage == "gait":  # each search's learned gait
                name = f"{r.data.tags['method']}_s{r.data.tags['seed']}.json"
                assert files == [name]
                local[name] = repo / "data" / "gait" / "learned" / name
            else:
                assert files == [], r.info.run_name
            for path in files:
                downloaded = Path(client.download_artifacts(r.info.run_id, path, str(tmp_path / r.info.run_id)))
                assert downloaded.read_bytes() == local[Path(path).name].read_bytes(), (stage, path)
    # the server stored them in its artifact root; nothing went to a local store beside the checkout
    assert len([p for p in server.artifacts.rglob("*") if p.is_file()]) == sent > len(expected)
    assert not (repo / "mlartifacts").exists() and not (repo / "mlruns").exists() and not (repo / "mlflow.db").exists()


@pytest.mark.slow
def test_a_server_killed_mid_stage_stops_it_with_one_line_and_a_rerun_resumes(tracked, tmp_path):
    """Kill the server once gait's first search is tracked; the stage stops, its files are whole; rerun resumes."""
    repo, copy_env = tiny_copy(tmp_path / "repo", {})
    use_sections(repo, copy_env, SECTIONS)  # the sections `tracked` ran: its results are the uninterrupted run's
    # a previous complete run's results and metric view: still there, byte for byte, after the failed run
    previous_results = (tracked["repo"] / "results" / "gait.json").read_bytes()
    previous_view = read_metric_view(tracked["repo"] / "metrics" / "gait")
    (repo / "results").mkdir(exist_ok=True)
    (repo / "results" / "gait.json").write_bytes(previous_results)
    write_metric_view(repo / "metrics" / "gait", previous_view)
    server = Server(tmp_path / "server").start()
    env = {**os.environ, "MLFLOW_TRACKING_URI": server.uri, "PGLAB_EXECUTOR": "serial", "MPLBACKEND": "Agg"}
    stage = subprocess.Popen(
        [sys.executable, str(repo / "experiments" / "gait.py"), "--params", "params.yaml"],
        cwd=repo,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        wait_for_child_run(server, stage)
        server.kill()
        _, stderr = stage.communicate(timeout=KILLED_STAGE_TIMEOUT_S)
    finally:
        if stage.poll() is None:
            stage.kill()
            stage.wait()
    (tmp_path / "killed_stage.stderr").write_text(stderr)  # kept for a look at what a user sees
    assert stage.returncode == 1, stderr[-3000:]
    lines = [line for line in stderr.splitlines() if line.startswith("error:")]
    assert len(lines) == 1 and lines[0].startswith("error: gait: ") and server.uri in lines[0], stderr[-3000:]
    assert "Traceback" not in stderr, stderr[-3000:]
    assert (repo / "results" / "gait.json").read_bytes() == previous_results
    assert read_metric_view(repo / "metrics" / "gait") == previous_view
    stored = list((repo / "data" / "gait" / "units").glob("*.pkl"))
    assert stored, "no finished search was stored before the kill"
    # what was written is whole: the stored units, the learned gaits of the searches tracked so far
    assert all(pickle.loads(p.read_bytes())["key"].startswith("search/") for p in stored)
    assert all(isinstance(json.loads(p.read_text()), dict) for p in (repo / "data" / "gait" / "learned").glob("*"))
    assert not (repo / "plots" / "gait").exists()  # the series are written after every search, never in part

    # the server back on the same store: the rerun reuses the searches finished before the kill
    server.start()
    try:
        assert run_in_process("gait", repo, server.uri) == 0
        after = stage_metrics(repo, "gait")
        assert after["run"]["units"]["resumed"] >= len(stored) > 0
        assert after["run"]["units"]["resumed"] + after["run"]["units"]["computed"] == after["run"]["units"]["planned"]
        uninterrupted = json.loads(previous_results)
        assert after["headline"] == uninterrupted["headline"] and after["results"] == uninterrupted["results"]
        runs = stage_runs(server.client(), "gait")
        # the killed execution's runs are not left RUNNING: the rerun marked them KILLED
        assert "RUNNING" not in {r.info.status for r in runs}
        assert "KILLED" in {r.info.status for r in runs if r.data.tags["pglab.role"] == "parent"}
    finally:
        server.kill()


def wait_for_child_run(server: Server, stage: subprocess.Popen) -> None:
    """Block until the stage's first child run is on the server (the stage is then mid-way)."""
    client = server.client()
    deadline = time.time() + KILLED_STAGE_TIMEOUT_S
    while time.time() < deadline:
        assert stage.poll() is None, f"the stage ended before the kill: {stage.communicate()[1][-3000:]}"
        experiment = client.get_experiment_by_name("gait")
        if experiment is not None and client.search_runs(
            [experiment.experiment_id], filter_string="tags.`pglab.role` = 'child'"
        ):
            return
        time.sleep(0.2)  # a search takes ~1 s: the kill lands while the next one runs
    raise AssertionError("no child run appeared on the server")
