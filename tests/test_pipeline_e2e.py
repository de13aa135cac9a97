"""End to end: the real pipeline (tiny profile) in a temporary copy of the repository.

`dvc repro` succeeds, a second one does nothing, MLflow holds tagged runs, both
reports exist, bad params fail fast naming the key, an MLflow server over the
store answers its REST API, the ray backend gives the same results and plots,
and results travel through a DVC remote.

Same params + seed give the same metrics: the ray rerun here recomputes three
stages from scratch to the processes run's results, test_kill_anywhere.py reruns
gradient_study serially from scratch and every other pooled stage after a kill,
resuming what the killed run stored (test_learning_stage.py: a rerun that
resumes every unit).
"""

import json
import shutil
import socket
import subprocess
import time
import urllib.request
from pathlib import Path

import pytest
import yaml
from mlflow.tracking import MlflowClient
from repo_copy import BIN, ROOT, run
from stage_results import plot_rows, read_stage_results, results_file

pytestmark = pytest.mark.slow


RAY = {"PGLAB_EXECUTOR": "ray", "PGLAB_WORKERS": "2"}
"""The other backend the whole pipeline runs on (the shared run is on processes, 2 workers)."""


@pytest.fixture(scope="module")
def repo(tiny_pipeline):
    """The tiny pipeline, run once per session with `dvc repro` on the processes backend (2 workers)."""
    return tiny_pipeline


def test_tiny_repro_runs_every_stage_within_budget(repo):
    """Every stage runs, on the tiny profile's budget: the units of work its tiny params plan, each computed
    once (none resumed, none extra), fewer than the default profile's.  The budget is counted in units of
    work, not seconds: no wall-clock assert (the machine's load is not the pipeline's)."""
    from pglab.config import load_params
    from pglab.plan import WORK, _work_fn

    stages = yaml.safe_load((repo["path"] / "dvc.yaml").read_text())["stages"]
    for stage in stages:
        assert f"Running stage '{stage}'" in repo["stdout"]
    tiny = load_params(repo["path"] / "params.yaml", profile="tiny")
    default = load_params(ROOT / "params.yaml", profile="default")
    for stage in WORK:
        run = read_stage_results(repo["path"], stage)["run"]
        planned = _work_fn(stage)(tiny).units_by_kind
        assert run["profile"] == "tiny", stage
        assert run["units"]["computed_by_kind"] == planned and run["units"]["resumed"] == 0, stage
        assert sum(planned.values()) < sum(_work_fn(stage)(default).units_by_kind.values()), stage
    for stage, key in (
        ("go_rollout", "rollout_test_accuracy"),
        ("go_sl", "rollout_test_accuracy"),
        ("go_rl", "rl_vs_sl_winrate"),
        ("go_value", "value_mse_test_one_per_game"),
    ):
        assert key in read_stage_results(repo["path"], stage)["headline"], stage
    m = read_stage_results(repo["path"], "gradient_study")
    for env in ("short_corridor", "aliased_gridworld"):
        iv = m["headline"]["baseline_variance_ratio"][env]
        assert iv["lo"] <= iv["value"] <= iv["hi"]
    h = read_stage_results(repo["path"], "learning")["headline"]
    assert h["aliased_stochastic_success_rate"]["value"] > h["aliased_best_deterministic_success_rate"]


def test_dvc_metrics_show_lists_only_the_headline_numbers(repo):
    """Every stage's DVC metric is the view of its headline: a file per number, numbers only, no spaces."""
    from test_dvc_views import MAX_METRICS_PER_STAGE, ROW_KEYS, is_number

    from pglab.tracking.dvc_outputs import stage_metric_view

    (revision,) = json.loads(
        run([str(BIN / "dvc"), "metrics", "show", "--json"], repo["path"], repo["env"]).stdout
    ).values()
    shown: dict[str, dict] = {}
    for path, entry in revision["data"].items():
        stage, name = Path(path).parent.name, Path(path).stem
        shown.setdefault(stage, {})[name] = entry["data"]
    stages = [s for s in yaml.safe_load((repo["path"] / "dvc.yaml").read_text())["stages"] if s != "report"]
    assert set(shown) == {*stages, "claims"}
    for stage in stages:
        assert shown[stage] == stage_metric_view(stage, read_stage_results(repo["path"], stage)["headline"]), stage
    for name, view in shown.items():
        assert all(" " not in row for row in view), name
        assert all(set(r) <= ROW_KEYS | {"verdict_rank"} and all(map(is_number, r.values())) for r in view.values())
        assert name == "claims" or len(view) <= MAX_METRICS_PER_STAGE, (name, len(view))


def test_go_eval_writes_mcts_elo_with_cis(repo):
    m = read_stage_results(repo["path"], "go_eval")
    for lam in yaml.safe_load((repo["path"] / "experiments" / "profiles" / "tiny.yaml").read_text())["go_eval"][
        "lambdas"
    ]:
        iv = m["headline"][f"mcts_lambda_{lam:g}_elo"]
        assert iv["lo"] <= iv["value"] <= iv["hi"]
    assert m["run"]["profile"] == "tiny"


def test_second_repro_does_nothing(repo):
    out = run([str(BIN / "dvc"), "repro"], repo["path"], repo["env"])
    assert "Running stage" not in out.stdout
    assert "up to date" in out.stdout.lower()


def test_mlflow_holds_tagged_runs(repo):
    client = MlflowClient(tracking_uri=f"sqlite:///{repo['path'] / 'mlflow.db'}")
    exp = client.get_experiment_by_name("gradient_study")
    runs = client.search_runs([exp.experiment_id], max_results=1000)
    children = [r for r in runs if r.data.tags.get("pglab.role") == "child"]
    m = read_stage_results(repo["path"], "gradient_study")
    assert m["run"]["cells"] == len(m["results"]["cells"]) > 0
    # one child per (env, estimator, budget), per lambda of each GAE sweep, and per exact-variance unit
    # (exact/<env>, garnet_sweep/d=<d>: their metrics are exact/*, not a cell's grad/*)
    exact_children = [r for r in children if any(name.startswith("exact/") for name in r.data.metrics)]
    assert exact_children
    assert len(children) == m["run"]["child_runs"]
    assert len(children) - len(exact_children) == m["run"]["cells"] + len(m["results"]["gae"]["rows"])
    children = [r for r in children if r not in exact_children]
    commit = run(["git", "rev-parse", "HEAD"], repo["path"], repo["env"]).stdout.strip()
    for r in runs:
        assert r.info.status == "FINISHED"
        assert r.data.tags["pglab.git_commit"] == commit
        assert r.data.tags["pglab.dvc_stage"] == "gradient_study"
        assert r.data.tags["pglab.profile"] == "tiny"
        assert r.data.tags["pglab.git_dirty"] == "false"
    names = {frozenset(r.data.metrics) for r in children}
    assert len(names) == 1 and "grad/mse" in next(iter(names))  # the same metric names: comparable in the UI


def test_results_travel_through_a_dvc_remote_without_recomputing(repo, tmp_path):
    """Push from one clone, pull into a fresh one: dvc status clean, dvc repro a no-op, the reports there."""
    path, env = repo["path"], repo["env"]
    dvc = str(BIN / "dvc")
    remote = tmp_path / "remote"
    # it runs before the tests that rerun stages here (file order), so this repro finds nothing to do; it
    # stays, so the test still holds when run alone after them
    run([dvc, "repro"], path, env)
    run([dvc, "remote", "add", "-d", "shared", str(remote)], path, env)
    run(["git", "add", "-A"], path, env)
    run(["git", "-c", "user.email=t@t", "-c", "user.name=t", "commit", "-qm", "a run and its remote"], path, env)
    run([dvc, "push"], path, env)
    clone = tmp_path / "clone"
    run(["git", "clone", "-q", str(path), str(clone)], tmp_path, env)
    assert not (clone / "reports" / "report.pdf").exists()
    run([dvc, "pull"], clone, env)
    status = run([dvc, "status"], clone, env)
    assert "up to date" in status.stdout.lower(), status.stdout
    again = run([dvc, "repro"], clone, env)
    assert "Running stage" not in again.stdout
    assert (clone / "reports" / "report.pdf").read_bytes().startswith(b"%PDF")
    assert (clone / "reports" / "index.html").stat().st_size > 0
    assert (clone / "data" / "go" / "sl" / "sl_policy.pt").is_file()


@pytest.mark.poppler
def test_reports_exist_and_the_pdf_has_pages(repo):
    html = (repo["path"] / "reports" / "index.html").read_text()
    assert "Baseline vs none" in html and "<svg" in html and "http" not in html.split("<body>")[0]
    assert "AlphaGo phases 2–3" in html
    pdf = (repo["path"] / "reports" / "report.pdf").read_bytes()
    assert pdf.startswith(b"%PDF")
    # pdftoppm (poppler, installed by make setup) rasterises every page: no weaker byte count in its place
    out_dir = repo["path"] / "pages"
    out_dir.mkdir()
    run(
        ["pdftoppm", "-png", "-r", "30", str(repo["path"] / "reports" / "report.pdf"), str(out_dir / "p")],
        repo["path"],
        repo["env"],
    )
    assert len(list(out_dir.glob("p*.png"))) >= 2


def test_bad_params_fail_fast_naming_the_key_and_write_nothing(repo):
    params_file = repo["path"] / "params.yaml"
    good = params_file.read_text()
    params = yaml.safe_load(good)
    params["gradient_study"]["envs"]["short_corridor"]["horizon"] = 0
    metrics = results_file(repo["path"], "gradient_study")
    before = metrics.read_bytes()
    client = MlflowClient(tracking_uri=f"sqlite:///{repo['path'] / 'mlflow.db'}")
    exp_id = client.get_experiment_by_name("gradient_study").experiment_id
    n_runs = len(client.search_runs([exp_id], max_results=1000))
    try:
        params_file.write_text(yaml.safe_dump(params, sort_keys=False))
        out = run([str(BIN / "dvc"), "repro"], repo["path"], repo["env"], check=False)
    finally:
        params_file.write_text(good)
    assert out.returncode != 0
    assert "gradient_study.envs.short_corridor.horizon: must be an integer >= 1, got 0" in out.stdout + out.stderr
    assert metrics.read_bytes() == before
    assert len(client.search_runs([exp_id], max_results=1000)) == n_runs


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_mlflow_server_answers_rest_api_with_the_runs(repo):
    port = _free_port()
    server = subprocess.Popen(
        [
            str(BIN / "mlflow"),
            "server",
            "--backend-store-uri",
            f"sqlite:///{repo['path'] / 'mlflow.db'}",
            "--host",
            "127.0.0.1",
            "--port",
            str(port),
            "--workers",
            "1",
        ],
        cwd=repo["path"],
        env=repo["env"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        client = MlflowClient(tracking_uri=f"sqlite:///{repo['path'] / 'mlflow.db'}")
        exp_id = client.get_experiment_by_name("gradient_study").experiment_id
        body = json.dumps({"experiment_ids": [exp_id], "max_results": 500}).encode()
        deadline = time.time() + 120
        while True:
            try:
                req = urllib.request.Request(
                    f"http://127.0.0.1:{port}/api/2.0/mlflow/runs/search",
                    data=body,
                    headers={"Content-Type": "application/json"},
                )
                with urllib.request.urlopen(req, timeout=5) as resp:
                    answer = json.loads(resp.read())
                break
            except OSError:
                if time.time() > deadline or server.poll() is not None:
                    raise
                time.sleep(1)
        runs = answer["runs"]
        assert len(runs) >= 1 + 2 * 2 * 3
        tags = {t["key"]: t["value"] for t in runs[0]["data"]["tags"]}
        assert tags["pglab.dvc_stage"] == "gradient_study"
    finally:
        server.terminate()
        server.wait(timeout=30)


def _results(path: Path) -> dict:
    """Every stage's ``results`` and ``headline`` (what a run's params + seed decide)."""
    out = {}
    for stage_file in sorted((path / "results").glob("*.json")):
        m = json.loads(stage_file.read_text())
        out[stage_file.stem] = {"headline": m.get("headline"), "results": m.get("results")}
    return out


def _series(path: Path) -> dict:
    """Every plot series the stages wrote, by path (``plot_rows``: without the timing columns)."""
    return {str(table.relative_to(path)): plot_rows(table) for table in sorted((path / "plots").rglob("*.csv"))}


RAY_STAGES = ("gradient_study", "gait", "go_expert_data")
"""The stages rerun on the ray backend, one per kind of unit: numbers and child runs (gradient_study), binary
artifacts from the workers (gait's filmstrip and gaits), GNU Go engines started in the workers (go_expert_data).
The other stages put units of the same kinds on the same executor API; deep_gradients runs on ray in
test_deep_stage.py, and the serial backend reruns every stage on an executor in test_kill_anywhere.py."""


def test_the_tiny_pipeline_gives_identical_results_on_the_ray_backend(repo, tmp_path):
    """Same params + seed, another executor: bit-identical results (docs/DESIGN.md, *Reproducibility*).

    A copy of the finished pipeline reruns RAY_STAGES on ray from scratch (their unit stores removed, so every
    unit is computed on ray), with the upstream outputs they read as the processes run left them.
    """
    dst = tmp_path / "repo"
    shutil.copytree(repo["pristine"], dst, symlinks=True)
    (dst / "mlflow.db").unlink(missing_ok=True)  # a fresh store: the original's artifacts live in its checkout
    shutil.rmtree(dst / "mlartifacts", ignore_errors=True)
    env = {**repo["env"], **RAY, "PYTHONPATH": str(dst / "src")}
    reference = _results(repo["pristine"])
    for stage in RAY_STAGES:
        stored = read_stage_results(dst, stage)["run"]["units"]["planned"]
        assert stored > 0, stage
        data = yaml.safe_load((dst / "dvc.yaml").read_text())["stages"][stage]["outs"]
        for out in data:
            path = dst / (out if isinstance(out, str) else next(iter(out)))
            if path.is_dir():
                shutil.rmtree(path)  # the unit store with the rest: nothing resumed
    run([str(BIN / "dvc"), "repro", "-f", "-s", *RAY_STAGES], dst, env, timeout=1200)
    other = _results(dst)
    series, reference_series = _series(dst), _series(repo["pristine"])
    for stage in RAY_STAGES:
        run_block = read_stage_results(dst, stage)["run"]
        assert run_block["executor"] == "ray", stage
        assert run_block["units"]["resumed"] == 0 and run_block["units"]["computed"] > 0, stage
        assert other[stage] == reference[stage], f"{stage}: results differ between processes and ray"
        names = [name for name in reference_series if name.startswith(f"plots/{stage}/")]
        assert bool(names) == bool(yaml.safe_load((dst / "dvc.yaml").read_text())["stages"][stage].get("plots")), stage
        for name in names:
            assert series[name] == reference_series[name], f"{name} differs between processes and ray"
    # every output the ray workers wrote (the filmstrip, the learned gaits, the games' tables) is byte-identical
    # to the processes run's: no later stage sees a changed dependency (the report reads the wall times)
    status = run([str(BIN / "dvc"), "status", "--json"], dst, env).stdout
    assert set(json.loads(status[status.index("{") :])) <= {"report"}


def test_the_docs_query_comparing_two_estimators_finds_their_child_runs(repo, capsys):
    import re

    text = (ROOT / "docs" / "pipeline.md").read_text()
    code = next(block for block in re.findall(r"```python\n(.*?)```", text, re.DOTALL) if "search_runs" in block)
    code = code.replace("sqlite:///mlflow.db", f"sqlite:///{repo['path'] / 'mlflow.db'}")
    exec(compile(code, "docs/pipeline.md", "exec"), {})
    lines = capsys.readouterr().out.splitlines()
    assert lines and {line.split()[0] for line in lines} == {"reinforce", "reinforce_baseline"}
