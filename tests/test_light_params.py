"""Params validation loads no TorchRL: every stage reads its params first, most never sample with TorchRL.

The estimator and deep-gradient names that validation checks live in light modules
(``pglab.estimators.names``, ``pglab.deep.names``, ``pglab.go.training.rl_params``); these tests keep each
list equal to what it names and check that loading the whole params file imports neither TorchRL nor
tensordict (≈ 4 s of every stage's start on these machines).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from pglab.config import ParamsError, load_params

ROOT = Path(__file__).resolve().parents[1]


def test_the_built_in_estimator_names_are_the_registrys():
    from pglab.estimators import names, registry

    assert tuple(registry.ESTIMATORS) == names.BUILT_IN


def test_the_deep_names_are_the_deep_stages():
    from pglab.deep import gradients, names, plan, tasks

    assert tuple(tasks.TASKS) == names.TASK_IDS
    assert gradients.BUILT_IN == names.BUILT_IN and plan.PPO_SIGNAL == names.PPO_SIGNAL == gradients.PPO_SIGNAL


@pytest.mark.slow  # a fresh interpreter loads the params
def test_loading_the_params_imports_no_torchrl():
    probe = (
        "import sys; from pglab.config import load_params; "
        f"load_params({str(ROOT / 'params.yaml')!r}); "
        "print(sorted(m for m in ('torchrl', 'tensordict') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True, timeout=300)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr


def test_a_name_not_built_in_still_goes_to_the_registry(tmp_path):
    import yaml

    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    params["gradient_study"]["estimators"] = ["reinforce", "reinforce_typo"]
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump(params))
    with pytest.raises(ParamsError, match=r"gradient_study.estimators\[1\]: must be one of the registered estimators"):
        load_params(path)
