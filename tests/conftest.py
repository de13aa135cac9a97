import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

os.environ.setdefault("MPLBACKEND", "Agg")

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
TINY_EXECUTOR = {"PGLAB_EXECUTOR": "processes", "PGLAB_WORKERS": "2"}


@pytest.fixture(autouse=True)
def _one_thread():
    torch.set_num_threads(1)
    yield


@pytest.fixture(scope="session")
def ray_local():
    """One local Ray instance (2 CPUs, loopback only) shared by the tests that need it (≈ 3 s to start)."""
    from pglab.executor.ray_backend import init_ray

    import ray

    init_ray(2)
    yield ray
    ray.shutdown()


def run_checked(cmd, cwd, env, timeout=600, check=True) -> subprocess.CompletedProcess:
    """Run ``cmd``; a failure shows the tail of its output."""
    out = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    if check and out.returncode != 0:
        raise AssertionError(f"{cmd} failed ({out.returncode}):\n{out.stdout[-3000:]}\n{out.stderr[-3000:]}")
    return out


def tiny_pipeline_copy(dst: Path, executor: dict[str, str]) -> tuple[Path, dict]:
    """A copy of the work tree (tracked + untracked, not ignored files) as a fresh git repo, tiny profile.

    Its stages import the copy's own ``src`` (PYTHONPATH), so the code they run is the code DVC
    tracks there, whatever editable install the test's interpreter has.
    """
    import yaml

    files = subprocess.run(
        ["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=ROOT, capture_output=True, check=True
    ).stdout.decode().split("\0")
    for f in filter(None, files):
        src = ROOT / f
        if src.is_file() and not f.startswith(("metrics/", "plots/", "reports/", "data/")) and f != "dvc.lock":
            (dst / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dst / f)
    params = yaml.safe_load((dst / "params.yaml").read_text())
    params["profile"] = "tiny"
    (dst / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    env = {k: v for k, v in os.environ.items() if not k.startswith(("MLFLOW_", "PGLAB_", "RAY_"))}
    env.update(PATH=f"{BIN}:{env.get('PATH', '')}:/usr/games", DVC_NO_ANALYTICS="1", MPLBACKEND="Agg",
               PYTHONPATH=str(dst / "src"), **executor)
    for cmd in (["git", "init", "-q"], ["git", "add", "-A"],
                ["git", "-c", "user.email=t@t", "-c", "user.name=t", "commit", "-qm", "copy"]):
        run_checked(cmd, dst, env)
    return dst, env


@pytest.fixture(scope="session")
def tiny_pipeline(tmp_path_factory):
    """The tiny pipeline, run once with `dvc repro` on the processes backend (2 workers), in a copy.

    {"path": the copy, "env": its environment, "first": the repro's CompletedProcess, "seconds": its
    wall time}.  Shared by every test of the session: a test that changes files works on its own copy.
    """
    dst, env = tiny_pipeline_copy(tmp_path_factory.mktemp("pglab") / "repo", TINY_EXECUTOR)
    start = time.perf_counter()
    first = run_checked([str(BIN / "dvc"), "repro"], dst, env, timeout=1800)
    return {"path": dst, "env": env, "first": first, "seconds": time.perf_counter() - start}
