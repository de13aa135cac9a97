"""Stage `gait` end to end on a tiny budget: metrics, resume after a kill, the same metrics on every backend,
params checked before any simulation."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from stage_driver import run_driver, save_params
from stage_results import read_stage_results, results_file

from pglab.config import ParamsError, load_params

ROOT = Path(__file__).resolve().parents[1]
DRIVER = ROOT / "experiments" / "gait.py"

GAIT = {
    "methods": ["kohl_stone", "hill_climb"],
    "seeds": 2,
    "evaluations": 60,  # kohl_stone: 4 iterations of 15; hill_climb: 3 of 16
    "threads": 0,
    "search": {
        "eta": 2.0,
        "n_policies": 15,
        "repeats": 1,
        "epsilon_scale": 1.0,
        "monitor_repeats": 0,
        "final_repeats": 8,
    },
    "evaluation": {"duration": 1.0, "settle": 0.4, "ramp": 0.2},
    "filmstrip": {"frames": 2, "width": 96, "height": 72},
}


def write_params(directory: Path, **gait) -> Path:
    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    params["profile"] = "default"
    params["gait"] = {**GAIT, **gait}
    return save_params(directory, params)


def run_in_process(directory: Path, **executor_env: str) -> int:
    """The driver's main in this process (the CLI's code path without a subprocess's ~10 s of imports).

    ``executor_env`` (e.g. PGLAB_EXECUTOR="serial") is set for this run only.
    """
    with pytest.MonkeyPatch.context() as mp:
        for name, value in executor_env.items():
            mp.setenv(name, value)
        return run_driver("gait", directory)


def driver(directory: Path) -> subprocess.Popen:
    # serial: a SIGKILL of the driver then leaves no pool worker behind
    env = {
        **os.environ,
        "MLFLOW_TRACKING_URI": f"sqlite:///{directory / 'mlflow.db'}",
        "MPLBACKEND": "Agg",
        "PGLAB_EXECUTOR": "serial",
    }
    return subprocess.Popen(
        [sys.executable, str(DRIVER), "--params", str(directory / "params.yaml")],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    d = tmp_path_factory.mktemp("gait_full")
    write_params(d)
    assert run_in_process(d) == 0
    return d


def metrics(d: Path) -> dict:
    return read_stage_results(d, "gait")


@pytest.mark.slow  # runs the gait stage (a module fixture)
def test_stage_writes_metrics_series_and_filmstrip(uninterrupted):
    m = metrics(uninterrupted)
    head = m["headline"]
    for key in (
        "start_speed_mm_s",
        "learned_speed_mm_s",
        "evaluations",
        "improvement_ratio",
        "paper_improvement_ratio",
        "fall_rate",
    ):
        assert key in head
    assert set(head["learned_speed_mm_s"]) == {"kohl_stone", "hill_climb"}
    assert head["evaluations"] == 60 and head["paper_improvement_ratio"] == pytest.approx(291 / 150, abs=1e-3)
    ks = head["learned_speed_mm_s"]["kohl_stone"]
    assert ks["lo"] <= ks["value"] <= ks["hi"] and ks["n"] == 2
    assert ks["value"] > head["start_speed_mm_s"]["value"]  # Kohl & Stone speeds the gait up on the fixed seeds
    assert m["results"]["methods"]["kohl_stone"]["evaluations_used"] == [60, 60]
    assert m["results"]["methods"]["hill_climb"]["evaluations_used"] == [48, 48]
    curves = (uninterrupted / "plots" / "gait" / "curves.csv").read_text().splitlines()
    assert curves[0].startswith("method,seed,iteration,evaluations,speed_mm_s")
    assert len(curves) == 1 + 2 * 4 + 2 * 3
    assert len((uninterrupted / "plots" / "gait" / "params.csv").read_text().splitlines()) == 1 + 2 * 12
    assert (uninterrupted / "reports" / "figures" / "gait_filmstrip.png").read_bytes().startswith(b"\x89PNG")
    assert len(list((uninterrupted / "data" / "gait" / "units").glob("*.pkl"))) == 4  # one stored result per search
    assert m["run"]["units"]["planned"] == 4 and m["run"]["units"]["computed_by_kind"] == {"search": 4}
    assert not (uninterrupted / "data" / "gait" / "checkpoints").exists()  # the unit store is the only resume


@pytest.mark.slow  # runs the gait stage (a module fixture)
def test_mlflow_child_runs_share_metric_names(uninterrupted):
    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=f"sqlite:///{uninterrupted / 'mlflow.db'}")
    exp = client.get_experiment_by_name("gait")
    runs = client.search_runs([exp.experiment_id], max_results=100)
    children = [r for r in runs if r.data.tags.get("pglab.role") == "child"]
    assert len(children) == 4 and all(r.info.status == "FINISHED" for r in runs)
    names = {frozenset(r.data.metrics) for r in children}
    assert len(names) == 1 and {"gait/speed_mm_s", "gait/fall_rate", "gait/learned_speed_mm_s"} <= next(iter(names))
    iterations = {(r["method"], r["seed"]): r["iterations"] for r in metrics(uninterrupted)["results"]["runs"]}
    for child in children:
        history = client.get_metric_history(child.info.run_id, "gait/speed_mm_s")
        steps = [h.step for h in history]
        assert steps == sorted(steps) and len(set(steps)) == len(steps)  # one point per iteration, step = traversals
        assert len(steps) == iterations[(child.data.tags["method"], int(child.data.tags["seed"]))]
    assert "learned.cycle_time" in children[0].data.params


# slow: an integration test (the driver in a subprocess, SIGKILLed, then a second whole run); make test runs it
@pytest.mark.slow
def test_kill_then_rerun_gives_exactly_the_uninterrupted_metrics(uninterrupted, tmp_path):
    write_params(tmp_path)
    stored = tmp_path / "data" / "gait" / "units"
    proc = driver(tmp_path)
    deadline = time.time() + 180
    while not (stored.exists() and any(stored.glob("*.pkl"))):
        assert proc.poll() is None, "driver ended before its first search was stored"
        assert time.time() < deadline
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    assert not results_file(tmp_path, "gait").exists() and not (tmp_path / "metrics" / "gait").exists()

    assert run_in_process(tmp_path) == 0
    resumed, full = metrics(tmp_path), metrics(uninterrupted)
    assert 1 <= resumed["run"]["units"]["resumed"] < 4  # it really reused stored searches, and computed the rest
    assert resumed["headline"] == full["headline"]
    assert resumed["results"] == full["results"]
    for name in ("curves", "params"):
        assert (tmp_path / "plots" / "gait" / f"{name}.csv").read_text() == (
            uninterrupted / "plots" / "gait" / f"{name}.csv"
        ).read_text()

    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=f"sqlite:///{tmp_path / 'mlflow.db'}")
    exp = client.get_experiment_by_name("gait")
    statuses = {r.info.status for r in client.search_runs([exp.experiment_id], max_results=100)}
    assert "RUNNING" not in statuses and "KILLED" in statuses  # the killed execution was swept, not left RUNNING


@pytest.mark.parametrize(
    "gait, message",
    [
        ({"methods": ["kohl_stone", "powell"]}, r"gait\.methods\[1\]: must be one of kohl_stone, central"),
        ({"evaluations": 10}, r"gait\.evaluations: must be >= one kohl_stone iteration \(15 traversals\)"),
        ({"search": {**GAIT["search"], "etta": 2}}, r"gait\.search\.etta: unknown key"),
        ({"search": {**GAIT["search"], "eta": -1.0}}, r"gait\.search\.eta: must be a number >= 0"),
        ({"evaluation": {"duration": 1.0, "settle": 0.4, "ramp": 0.5}}, r"gait\.evaluation: need 0 <= ramp <= settle"),
        ({"evaluation": {"friction_range": [1.0, 0.5]}}, r"gait\.evaluation\.friction_range: must be \[lo, hi\]"),
        ({"colour": 1}, r"gait\.colour: unknown key"),
    ],
)
def test_bad_gait_params_name_their_key(tmp_path, gait, message):
    with pytest.raises(ParamsError, match=message):
        load_params(write_params(tmp_path, **gait))


def test_driver_rejects_bad_params_before_any_simulation(tmp_path, capsys):
    write_params(tmp_path, search={**GAIT["search"], "n_policies": 0})
    assert run_in_process(tmp_path) == 2
    assert "gait.search.n_policies: must be an integer >= 1, got 0" in capsys.readouterr().err
    assert not (tmp_path / "metrics").exists() and not (tmp_path / "results").exists()
    assert not (tmp_path / "data").exists()
    assert not (tmp_path / "mlflow.db").exists()  # failed before the tracker opened a run


SMALLER = {
    "evaluations": 32,  # kohl_stone: 2 iterations of 15; hill_climb: 2 of 16
    "search": {**GAIT["search"], "final_repeats": 4},
    "filmstrip": {"frames": 1, "width": 64, "height": 48},
}
