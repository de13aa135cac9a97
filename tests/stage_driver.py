"""Run a DVC stage's driver (experiments/<stage>.py) inside the test process.

The CLI's code path without a subprocess's ~10 s of imports; MLflow goes to a
sqlite store inside the test's directory.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest
from stage_results import read_stage_results

ROOT = Path(__file__).resolve().parents[1]


def load_driver(stage: str):
    """The module experiments/<stage>.py, freshly executed."""
    spec = importlib.util.spec_from_file_location(f"{stage}_driver", ROOT / "experiments" / f"{stage}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def run_driver(stage: str, directory: Path) -> int:
    """The driver's main on directory/params.yaml; returns its exit code."""
    module = load_driver(stage)
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("MLFLOW_TRACKING_URI", f"sqlite:///{directory / 'mlflow.db'}")
        return module.run_stage(
            module.STAGE, module.body, description=module.__doc__, argv=["--params", str(directory / "params.yaml")]
        )


def metrics(directory: Path, stage: str) -> dict:
    """The stage's whole document (results/<stage>.json)."""
    return read_stage_results(directory, stage)


def save_params(directory: Path, params: dict) -> Path:
    """Write ``params`` as directory/params.yaml (the file run_driver reads)."""
    import yaml

    directory.mkdir(parents=True, exist_ok=True)
    path = directory / "params.yaml"
    path.write_text(yaml.safe_dump(params, sort_keys=False))
    return path
