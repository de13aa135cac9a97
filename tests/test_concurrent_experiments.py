"""Two DVC experiments queued and run at once share the repository's one MLflow store.

``dvc exp run --queue`` runs each experiment in a throw-away copy under
``.dvc/tmp/exps/``; the tracker sends its runs to the real repository's
``mlflow.db`` (``pglab.tracking.mlflow_tracker.store_root``), where two stage
processes write at once (their parent runs overlap in time): sqlite's lock is
retried, never reported.  Each experiment must give the metrics of a serial
run with its seed.  The stage runs a smaller section than the tiny profile's
(``SECTION``): every kind of child run, units long enough that the two
experiments' runs overlap.
"""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

import pytest
import yaml
from mlflow.tracking import MlflowClient
from repo_copy import BIN, run, tiny_copy
from small_sections import GRADIENT_STUDY, use_sections
from stage_driver import load_driver
from stage_results import read_stage_results

pytestmark = pytest.mark.slow

STAGE = "gradient_study"  # the cheapest stage with child runs
SECTION = {**GRADIENT_STUDY, "repetitions": 1000, "budgets": [64]}
"""Every kind of child run (cells, a GAE sweep, an exact unit); 1000 estimates of 64 episodes per cell make a parent
run last ~4-5 s on an idle machine, the second stage starting ~2 s after the first: the two stages track at once
(checked: their parent runs overlapped by 2.7 s; 600 estimates left 0.6 s)."""
# two experiments, both running at once on the queue's two workers; `seed` is top-level and not in the tiny
# profile, so `-S seed=N` is what the stage reads
SEEDS = (1, 2)
SERIAL = {"PGLAB_EXECUTOR": "serial"}
QUEUE_DEADLINE_S = 600
STATUS_EVERY = 5
"""Polls of the experiments' refs (git, cheap) per ``dvc queue status`` (~2 CPU-s each) while the queue runs."""
DVC = str(BIN / "dvc")


def exp_name(seed: int) -> str:
    return f"seed{seed}"


def stop_queue(repo: Path, env: dict) -> None:
    """Stop the queue's celery workers and anything they still run (a failed test must not leave them)."""
    run([DVC, "queue", "stop", "--kill"], repo, env, timeout=60, check=False)
    deadline = time.time() + 20
    pids = [
        int(p.read_text().split()[0])
        for p in (repo / ".dvc" / "tmp" / "exps").rglob("*.pid")
        if p.read_text().strip().isdigit()
    ]
    while time.time() < deadline and any(_alive(pid) for pid in pids):
        time.sleep(0.5)
    for pid in filter(_alive, pids):
        # a worker is spawned as its own process group leader: its stage processes go with it
        try:
            if os.getpgid(pid) == pid:
                os.killpg(pid, signal.SIGKILL)
            else:
                os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def queue_status(repo: Path, env: dict) -> dict[str, str]:
    """Experiment name -> status (Queued, Running, Success, Failed) from ``dvc queue status``."""
    out = run([DVC, "queue", "status"], repo, env, timeout=60).stdout
    statuses = {}
    for line in out.splitlines():
        words = line.split()
        for seed in SEEDS:
            if exp_name(seed) in words:
                statuses[exp_name(seed)] = words[-1]
    return statuses


def experiment_refs(repo: Path, env: dict) -> set[str]:
    """The names of the experiments committed so far (refs/exps/<baseline>/<name>: written when one succeeds)."""
    refs = run(["git", "for-each-ref", "--format=%(refname)", "refs/exps"], repo, env).stdout.split()
    return {ref.rsplit("/", 1)[-1] for ref in refs}


def wait_for_queue(repo: Path, env: dict) -> dict[str, str]:
    """Poll until every queued experiment has ended (bounded by QUEUE_DEADLINE_S).

    ``dvc queue status`` says when one failed, but costs a dvc start: it runs every STATUS_EVERY polls, and at
    once when every experiment's ref is there.
    """
    deadline = time.time() + QUEUE_DEADLINE_S
    polls = 0
    while True:
        if polls % STATUS_EVERY == 0 or experiment_refs(repo, env) >= {exp_name(seed) for seed in SEEDS}:
            statuses = queue_status(repo, env)
            if len(statuses) == len(SEEDS) and all(s in ("Success", "Failed") for s in statuses.values()):
                return statuses
        if time.time() > deadline:
            raise AssertionError(f"the queue did not finish in {QUEUE_DEADLINE_S} s: {statuses}")
        polls += 1
        time.sleep(3)


def experiment_metrics(repo: Path, env: dict, name: str) -> dict:
    """results/<stage>.json as committed in the experiment's ref (refs/exps/<baseline>/<name>)."""
    refs = run(["git", "for-each-ref", "--format=%(refname)", "refs/exps"], repo, env).stdout.split()
    ref = [r for r in refs if r.rsplit("/", 1)[-1] == name]
    assert len(ref) == 1, f"{name}: experiment refs {refs}"
    return json.loads(run(["git", "show", f"{ref[0]}:results/{STAGE}.json"], repo, env).stdout)


def serial_metrics(directory: Path, seed: int) -> dict:
    """The stage run serially with ``seed`` in ``directory`` (a copy of its own): what `dvc repro` runs, in-process."""
    params_file = directory / "params.yaml"
    params = yaml.safe_load(params_file.read_text())
    params["seed"] = seed
    params_file.write_text(yaml.safe_dump(params, sort_keys=False))
    module = load_driver(STAGE)
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("PGLAB_EXECUTOR", "serial")
        mp.setenv("MLFLOW_TRACKING_URI", f"sqlite:///{directory / 'reference.db'}")
        mp.delenv("DVC_EXP_NAME", raising=False)
        assert (
            module.run_stage(STAGE, module.body, description=module.__doc__, argv=["--params", str(params_file)]) == 0
        )
    return read_stage_results(directory, STAGE)


@pytest.fixture
def queued(tmp_path):
    """Two seeds of the stage queued as experiments and run by two workers; yields the repo once they ended."""
    repo, env = tiny_copy(tmp_path / "repo", SERIAL)
    use_sections(repo, env, {STAGE: SECTION})
    try:
        for seed in SEEDS:
            run([DVC, "exp", "run", "--queue", "-n", exp_name(seed), "-S", f"seed={seed}", STAGE], repo, env)
        run([DVC, "queue", "start", "-j", "2"], repo, env)
        # the references run meanwhile, in a copy of their own (its own store), on the same two cores
        reference_dir, reference_env = tiny_copy(tmp_path / "reference", SERIAL)
        use_sections(reference_dir, reference_env, {STAGE: SECTION})
        references = {exp_name(seed): serial_metrics(reference_dir, seed) for seed in SEEDS}
        statuses = wait_for_queue(repo, env)
        yield {"repo": repo, "env": env, "statuses": statuses, "references": references}
    finally:
        stop_queue(repo, env)


def test_queued_experiments_share_one_store_and_match_serial_runs(queued):
    repo, env = queued["repo"], queued["env"]
    logs = {name: run([DVC, "queue", "logs", name], repo, env, check=False) for name in queued["statuses"]}
    errors = {name: [line for line in out.stdout.splitlines() if "error" in line.lower()] for name, out in logs.items()}
    assert queued["statuses"] == {exp_name(s): "Success" for s in SEEDS}, errors
    for name, out in logs.items():
        assert "database is locked" not in (out.stdout + out.stderr).lower(), name

    # every run of the experiments in the repository's one store, none in a copy's
    assert sorted(p.relative_to(repo).as_posix() for p in repo.rglob("mlflow.db")) == ["mlflow.db"]
    assert not list(repo.rglob("mlruns"))
    client = MlflowClient(tracking_uri=f"sqlite:///{repo / 'mlflow.db'}")
    experiment = client.get_experiment_by_name(STAGE)
    runs = client.search_runs([experiment.experiment_id], max_results=5000)
    by_exp: dict[str, list] = {}
    for r in runs:
        by_exp.setdefault(r.data.tags.get("pglab.dvc_exp"), []).append(r)
    assert set(by_exp) == {exp_name(s) for s in SEEDS}  # every run tagged with its experiment's name
    assert {r.info.status for r in runs} == {"FINISHED"}  # none FAILED, none left RUNNING
    # the two stages tracked at once: each parent run started before the other ended
    spans = [(r.info.start_time, r.info.end_time) for r in runs if r.data.tags.get("pglab.role") == "parent"]
    assert len(spans) == len(SEEDS) and max(start for start, _ in spans) < min(end for _, end in spans), spans

    for seed in SEEDS:
        name = exp_name(seed)
        reference = queued["references"][name]
        parents = [r for r in by_exp[name] if r.data.tags.get("pglab.role") == "parent"]
        children = [r for r in by_exp[name] if r.data.tags.get("pglab.role") == "child"]
        # one child run per cell, one per lambda of each GAE sweep (env, budget) and one per exact-variance
        # unit (exact/<env>, garnet_sweep/d=<d>: their metrics are exact/*, not a cell's grad/*)
        gae = reference["results"].get("gae", {})
        sweeps = sum(len(by_budget) for by_budget in gae.get("best_lambda_by_budget", {}).values())
        exact = [r for r in children if any(metric.startswith("exact/") for metric in r.data.metrics)]
        assert exact, name
        assert len(children) == reference["run"]["child_runs"], name
        expected = reference["run"]["cells"] + sweeps * len(gae.get("lambdas", []))
        assert len(parents) == 1 and len(children) - len(exact) == expected, name
        assert all(r.data.tags["mlflow.parentRunId"] == parents[0].info.run_id for r in children), name
        cells = [r for r in children if r not in exact]
        assert {r.data.params["seed"] for r in cells} == {str(seed)}, name
        m = experiment_metrics(repo, env, name)
        assert m["run"]["mlflow_parent_run_id"] == parents[0].info.run_id, name
        assert m["headline"] == reference["headline"], f"{name}: headline differs from a serial run's"
        assert m["results"] == reference["results"], f"{name}: results differ from a serial run's"
    # the seeds make different experiments (the check above compares something)
    assert len({json.dumps(queued["references"][exp_name(s)]["headline"], sort_keys=True) for s in SEEDS}) == len(SEEDS)
