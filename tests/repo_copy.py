"""A temporary copy of this repository as a fresh git repo on the tiny profile, for end-to-end tests.

Imported by the tests that run the real pipeline with ``dvc`` (the session fixture
``tiny_pipeline`` in conftest.py, test_pipeline_e2e, test_concurrent_experiments,
test_tracking_server, test_kill_anywhere).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


def run(cmd, cwd, env, timeout=600, check=True):
    out = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    if check and out.returncode != 0:
        raise AssertionError(f"{cmd} failed ({out.returncode}):\n{out.stdout[-3000:]}\n{out.stderr[-3000:]}")
    return out


def tiny_copy(dst: Path, executor: dict[str, str]) -> tuple[Path, dict]:
    """A copy of the work tree (tracked + untracked, not ignored files) as a fresh git repo, tiny profile.

    Its stages import the copy's own ``src`` (PYTHONPATH), so the code they run is the code DVC
    tracks there, whatever editable install the test's interpreter has.
    """
    files = (
        subprocess.run(
            ["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=ROOT, capture_output=True, check=True
        )
        .stdout.decode()
        .split("\0")
    )
    for f in filter(None, files):
        src = ROOT / f
        if (
            src.is_file()
            and not f.startswith(("metrics/", "results/", "plots/", "reports/", "data/"))
            and f != "dvc.lock"
        ):
            (dst / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dst / f)
    params = yaml.safe_load((dst / "params.yaml").read_text())
    params["profile"] = "tiny"
    (dst / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    env = {k: v for k, v in os.environ.items() if not k.startswith(("MLFLOW_", "PGLAB_", "RAY_"))}
    env.update(
        PATH=f"{BIN}:{env.get('PATH', '')}:/usr/games",
        DVC_NO_ANALYTICS="1",
        MPLBACKEND="Agg",
        PYTHONPATH=str(dst / "src"),
        **executor,
    )
    for cmd in (
        ["git", "init", "-q"],
        ["git", "add", "-A"],
        ["git", "-c", "user.email=t@t", "-c", "user.name=t", "commit", "-qm", "copy"],
    ):
        run(cmd, dst, env)
    return dst, env
