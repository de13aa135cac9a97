"""The executors: every backend returns the same results, failures name the unit, stalls and dead workers
are errors, a Ray worker killed mid-unit is retried, and the unit store resumes exactly what it should."""

import os
import pickle
import signal
import threading
import time

import numpy as np
import pytest

from pglab.executor import Call, ExecutorError, UnitFailed, from_env
from pglab.executor.probes import code_path, empty, fail, pid_then_wait, sum_shared, where
from pglab.executor.processes import ProcessExecutor
from pglab.executor.serial import SerialExecutor
from pglab.units import MISSING, RunSummary, Unit, UnitStore, fingerprint, run_units


def _ray_executor(ray_local):
    from pglab.executor.ray_backend import RayExecutor

    return RayExecutor(2)


# processes: a pool forked from a server that imports torch (≈ 2 s a test); ray: a local Ray instance. Both run in
# make test; the quick loop checks the contract on the serial backend.
@pytest.fixture(
    params=["serial", pytest.param("processes", marks=pytest.mark.slow), pytest.param("ray", marks=pytest.mark.slow)]
)
def executor(request):
    if request.param == "serial":
        ex = SerialExecutor()
    elif request.param == "processes":
        ex = ProcessExecutor(2)
    else:
        ex = _ray_executor(request.getfixturevalue("ray_local"))
    yield ex
    ex.close()


def test_every_backend_returns_every_result_under_its_key(executor):
    calls = [Call(f"probe/{i}", empty, (i,)) for i in range(20)]
    out = {key: result for key, result, _ in executor.run(calls)}
    assert out == {f"probe/{i}": i for i in range(20)}


def test_the_pinned_code_path_reaches_every_backends_workers(executor):
    """Each worker reports the math libraries' code path after compiling a numba kernel: the pinned one
    (pglab.numerics), in pool workers and Ray workers alike, not only in this process."""
    from pglab import numerics

    out = [result for _, result, _ in executor.run([Call(f"path/{i}", code_path, (i,)) for i in range(4)])]
    assert len(out) == 4
    for result in out:
        assert numerics.mismatches(result) == {}, result


def test_a_failing_unit_names_its_key_on_every_backend(executor):
    with pytest.raises(UnitFailed, match=r"unit 'probe/bad' failed: ValueError: probe 3 fails on purpose") as err:
        list(executor.run([Call("probe/ok", empty, (1,)), Call("probe/bad", fail, (3,))]))
    assert "Traceback" in err.value.details and "fail" in err.value.details


def test_a_shared_object_reaches_every_unit_once_by_content(executor):
    weights = {"w": np.arange(1000.0)}
    handle = executor.share(weights)
    again = executor.share({"w": np.arange(1000.0)})
    assert handle.digest == again.digest  # same content, same digest: what a fingerprint sees
    out = {k: r for k, r, _ in executor.run([Call(f"sum/{i}", sum_shared, (handle, i)) for i in range(4)])}
    assert out == {f"sum/{i}": float(np.arange(1000.0).sum()) + i for i in range(4)}


@pytest.mark.slow  # a pool whose fork server imports torch
def test_processes_use_both_workers():
    with ProcessExecutor(2) as ex:
        pids = {r["pid"] for _, r, _ in ex.run([Call(f"w/{i}", where, (i, 0.3)) for i in range(6)])}
    assert len(pids) == 2 and os.getpid() not in pids


@pytest.mark.slow  # a pool, stopped after its stall limit
def test_a_hung_unit_fails_after_the_stall_limit_and_the_workers_are_stopped():
    import psutil

    ex = ProcessExecutor(2, stall_seconds=2.0)
    with pytest.raises(ExecutorError, match="no unit finished within 2 s"):
        list(ex.run([Call("sleep/a", time.sleep, (60.0,)), Call("sleep/b", time.sleep, (60.0,))]))
    ex.close()

    # the sleeping workers were stopped, not waited for: none of them is left (a zombie, stopped but
    # not yet reaped by the pool's cleanup, has no command line: it counts as stopped)
    def command(proc) -> str:
        try:
            return " ".join(proc.cmdline())
        except psutil.Error:
            return ""

    # the workers are the fork server's children; the server itself stays for the process's next pool
    servers = [c for c in psutil.Process().children() if "multiprocessing.forkserver" in command(c)]
    assert servers, "no fork server started the pool"
    workers = [worker for server in servers for worker in server.children()]
    gone, alive = psutil.wait_procs(workers, timeout=30)
    assert not alive


def test_a_dead_pool_worker_is_an_error_naming_what_to_do(tmp_path):
    ex = ProcessExecutor(1)
    killer = threading.Thread(target=_kill_when_pid_written, args=(tmp_path / "0.pid",), daemon=True)
    killer.start()
    with pytest.raises(ExecutorError, match="worker process died.*rerun to resume"):
        list(ex.run([Call("probe/0", pid_then_wait, (0, str(tmp_path), 30.0))]))
    ex.close()


def _kill_when_pid_written(pid_file, attempts=600):
    for _ in range(attempts):
        if pid_file.exists() and pid_file.read_text():
            os.kill(int(pid_file.read_text()), signal.SIGKILL)
            return int(pid_file.read_text())
        time.sleep(0.05)
    return None


@pytest.mark.slow  # starts a local Ray instance (make test runs it)
def test_a_ray_worker_killed_mid_unit_is_retried_and_the_results_are_identical(ray_local, tmp_path):
    ex = _ray_executor(ray_local)
    calls = [Call(f"probe/{i}", pid_then_wait, (i, str(tmp_path), 1.5)) for i in range(4)]
    killed = {}
    killer = threading.Thread(target=lambda: killed.update(pid=_kill_when_pid_written(tmp_path / "2.pid")), daemon=True)
    killer.start()
    out = {k: r for k, r, _ in ex.run(calls)}
    killer.join(timeout=60)
    assert killed["pid"] is not None
    assert out == {f"probe/{i}": i * i for i in range(4)}
    # the retried attempt ran in another process than the one killed
    assert int((tmp_path / "2.pid").read_text()) != killed["pid"]


def test_the_backend_comes_from_the_environment(monkeypatch):
    monkeypatch.setenv("PGLAB_EXECUTOR", "serial")
    assert from_env().name == "serial"
    monkeypatch.setenv("PGLAB_EXECUTOR", "threads")
    with pytest.raises(ExecutorError, match="PGLAB_EXECUTOR must be one of serial, processes, ray, got 'threads'"):
        from_env()
    monkeypatch.setenv("PGLAB_EXECUTOR", "processes")
    monkeypatch.setenv("PGLAB_WORKERS", "zero")
    with pytest.raises(ExecutorError, match="PGLAB_WORKERS must be an integer >= 1, got 'zero'"):
        from_env()
    monkeypatch.delenv("PGLAB_EXECUTOR")
    monkeypatch.setenv("PGLAB_WORKERS", "1")
    assert from_env().name == "serial"


# --- the unit store -------------------------------------------------------------------------------------


def _square(x):
    return {"x": x, "square": x * x}


def test_run_units_stores_results_and_a_rerun_computes_nothing(tmp_path):
    store = UnitStore(tmp_path / "units")
    units = [Unit(f"sq/{i}", _square, (i,)) for i in range(5)]
    first = RunSummary()
    out = run_units(units, SerialExecutor(), store, summary=first)
    assert list(out) == [u.key for u in units] and out["sq/3"] == {"x": 3, "square": 9}
    assert (first.computed, first.resumed) == (5, 0)
    second = RunSummary()
    seen = []
    again = run_units(units, _NoExecutor, store, on_result=lambda u, r, resumed: seen.append(resumed), summary=second)
    assert again == out and (second.computed, second.resumed) == (0, 5) and all(seen)


class _NoExecutor:
    """A factory that fails if called: a rerun of stored units must not start any executor."""

    def __new__(cls):
        raise AssertionError("an executor was started although every unit was stored")


def test_changed_arguments_or_read_files_are_recomputed_never_reused(tmp_path):
    store = UnitStore(tmp_path / "units")
    checkpoint = tmp_path / "net.pt"
    checkpoint.write_bytes(b"weights v1")
    unit = Unit("sq/2", _square, (2,), reads=(checkpoint,))
    run_units([unit], SerialExecutor(), store)
    assert store.load("sq/2", fingerprint(unit)) == {"x": 2, "square": 4}
    other_args = Unit("sq/2", _square, (3,), reads=(checkpoint,))
    assert store.load("sq/2", fingerprint(other_args)) is MISSING
    time.sleep(0.01)
    checkpoint.write_bytes(b"weights v2")  # a retrained network
    assert fingerprint(unit) != fingerprint(Unit("sq/2", _square, (2,), reads=(tmp_path / "other.pt",)))
    assert store.load("sq/2", fingerprint(unit)) is MISSING


def test_a_damaged_stored_result_is_recomputed(tmp_path, capsys):
    store = UnitStore(tmp_path / "units")
    unit = Unit("sq/4", _square, (4,))
    run_units([unit], SerialExecutor(), store)
    path = store.path("sq/4")
    path.write_bytes(path.read_bytes()[:10])  # truncated by a crash of the disk, not by us (writes are atomic)
    summary = RunSummary()
    assert run_units([unit], SerialExecutor(), store, summary=summary)["sq/4"]["square"] == 16
    assert summary.computed == 1 and "unreadable" in capsys.readouterr().err
    assert pickle.loads(path.read_bytes())["result"]["square"] == 16


def test_a_failed_unit_keeps_the_finished_ones_and_names_the_key(tmp_path):
    store = UnitStore(tmp_path / "units")
    units = [Unit("sq/1", _square, (1,)), Unit("probe/9", fail, (9,)), Unit("sq/2", _square, (2,))]
    with pytest.raises(UnitFailed, match="probe/9"):
        run_units(units, SerialExecutor(), store)
    assert store.load("sq/1", fingerprint(units[0])) == {"x": 1, "square": 1}


def test_keys_must_be_unique_and_prune_keeps_only_the_plan(tmp_path):
    store = UnitStore(tmp_path / "units")
    with pytest.raises(ValueError, match="repeated: sq/1"):
        run_units([Unit("sq/1", _square, (1,)), Unit("sq/1", _square, (2,))], SerialExecutor(), store)
    run_units([Unit(f"sq/{i}", _square, (i,)) for i in range(3)], SerialExecutor(), store)
    assert store.prune(["sq/0", "sq/2"]) == 1
    assert sorted(p.name.split("-")[0] for p in store.dir.glob("*.pkl")) == ["sq_0", "sq_2"]


# --- Ray stays on loopback, and a cluster really spreads the work ------------------------------------------

LOOPBACK = {"127.0.0.1", "::ffff:127.0.0.1", "::1"}


@pytest.mark.slow  # starts a local Ray instance (make test runs it)
def test_the_local_ray_instance_listens_on_loopback_only(ray_local):
    import psutil

    ray_pids = {
        p.pid
        for p in psutil.process_iter(["cmdline"])
        if any(("ray" in part or "gcs_server" in part) for part in (p.info["cmdline"] or []))
    }
    listening = [c for c in psutil.net_connections(kind="inet") if c.status == psutil.CONN_LISTEN and c.pid in ray_pids]
    assert listening, "found no Ray listening socket to check"
    assert {c.laddr.ip for c in listening} <= LOOPBACK
    assert {n["NodeManagerAddress"] for n in ray_local.nodes()} == {"127.0.0.1"}


CLUSTER_SCRIPT = r"""
import json, os
from pglab.executor.ray_backend import quiet_environment
quiet_environment()
from ray.cluster_utils import Cluster
cluster = Cluster(initialize_head=True, head_node_args={"node_ip_address": "127.0.0.1", "num_cpus": 1,
                                                        "include_dashboard": False})
cluster.add_node(node_ip_address="127.0.0.1", num_cpus=1)
cluster.wait_for_nodes()
os.environ["RAY_ADDRESS"] = cluster.address
from pglab.executor import Call
from pglab.executor.probes import where
from pglab.executor.ray_backend import RayExecutor
ex = RayExecutor(2)
out = [r for _, r, _ in ex.run([Call(f"where/{i}", where, (i, 0.5)) for i in range(8)])]
import ray
report = {"workers": ex.workers, "nodes": sorted({r["node"] for r in out}), "cluster_nodes": len(ray.nodes()),
          "indices": sorted(r["index"] for r in out)}
ray.shutdown()
# without RAY_ADDRESS a stage starts an instance of its own, even while another cluster runs on the machine
del os.environ["RAY_ADDRESS"]
local = RayExecutor(1)
report["local_nodes"] = [n["NodeID"] for n in ray.nodes()]
ray.shutdown()
cluster.shutdown()
print(json.dumps(report))
"""


@pytest.mark.slow
def test_work_lands_on_both_nodes_of_a_two_node_cluster(tmp_path):
    import json
    import subprocess
    import sys

    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0", "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"}
    env.pop("RAY_ADDRESS", None)
    done = subprocess.run(
        [sys.executable, "-c", CLUSTER_SCRIPT], capture_output=True, text=True, env=env, cwd=tmp_path, timeout=600
    )
    assert done.returncode == 0, done.stderr[-3000:]
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert report["cluster_nodes"] == 2 and report["workers"] == 2
    assert len(report["nodes"]) == 2, report  # both nodes ran units
    assert report["indices"] == list(range(8))
    assert len(report["local_nodes"]) == 1 and report["local_nodes"][0] not in report["nodes"]
