"""The pinned code path (pglab.numerics): it matters, it reaches every process that computes, and it repeats.

Each check runs a fresh interpreter, because the math libraries read their variables once, when they load.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from pglab import numerics

# p_sigma's network trained a few AdamW steps by the library's own fit (pglab.go.training.sl), then a
# numpy matrix product: the two kinds of work the pins govern (torch's kernels, numpy's OpenBLAS).
TRAIN = r"""
import hashlib, json, sys
import numpy as np
import torch
import pglab
from pglab.go.models.networks import PolicyNet
from pglab.go.training.sl import SLConfig, fit_sl
from pglab.numerics import code_path

torch.manual_seed(0)
torch.set_num_threads(1)
rng = np.random.default_rng(0)
x = (rng.random((96, 6, 5, 5)) < 0.3).astype(np.float32)
y = rng.integers(0, 26, 96)
net = PolicyNet(board_size=5, in_planes=6, filters=16, layers=2, first_kernel=3)
config = SLConfig(epochs=2, batch_size=32, lr=1e-2, weight_decay=1e-4, symmetries=False, seed=0)
list(fit_sl(net, x[:64], y[:64], x[64:], y[64:], config))
weights = b"".join(p.detach().numpy().tobytes() for p in net.parameters())
product = (lambda a: a @ a.T)(rng.standard_normal((200, 200)))
print(json.dumps({"torch": hashlib.sha256(weights).hexdigest(), "numpy": hashlib.sha256(product.tobytes()).hexdigest(),
                  "path": code_path()}))
"""

LOWER_CAP = {
    "ATEN_CPU_CAPABILITY": "default",
    "ONEDNN_MAX_CPU_ISA": "SSE41",
    "MKL_CBWR": "SSE2",
    "OPENBLAS_CORETYPE": "Nehalem",
    "NUMBA_CPU_NAME": "nehalem",
}
"""A lower code path every x86-64 machine with AVX2 also has (SSE4.1 / SSE2 kernels)."""


def run_training(env_overrides: dict[str, str]) -> dict:
    env = {key: value for key, value in os.environ.items() if key not in numerics.PINS}
    env.update(env_overrides)
    out = subprocess.run(
        [sys.executable, "-c", TRAIN], env=env, capture_output=True, text=True, timeout=600, check=True
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def pinned_runs() -> list[dict]:
    return [run_training(numerics.PINS), run_training(numerics.PINS)]


@pytest.mark.slow  # trains p_sigma in three subprocesses (the pinned_runs fixture and a lower cap)
def test_the_code_path_matters(pinned_runs) -> None:
    """Without the pins, the lower cap trains the same network to other weights: the pins are not a no-op."""
    lower = run_training(LOWER_CAP)
    assert lower["path"]["torch_capability"] == "default"
    assert lower["torch"] != pinned_runs[0]["torch"]
    assert lower["numpy"] != pinned_runs[0]["numpy"]


@pytest.mark.slow  # trains p_sigma twice in subprocesses (the pinned_runs fixture)
def test_two_pinned_runs_are_bit_identical(pinned_runs) -> None:
    first, second = pinned_runs
    assert (first["torch"], first["numpy"]) == (second["torch"], second["numpy"])
    assert numerics.mismatches(first["path"]) == {}


def test_pglab_pins_a_process_that_imports_it_first() -> None:
    """A bare interpreter with none of the variables set: importing pglab first puts it on the pinned path."""
    env = {key: value for key, value in os.environ.items() if key not in numerics.PINS}
    code = "import pglab, json; from pglab.numerics import code_path; print(json.dumps(code_path()))"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300, check=True)
    assert numerics.mismatches(json.loads(out.stdout)) == {}


def test_a_driver_that_imported_numpy_first_is_restarted_pinned(tmp_path) -> None:
    """numpy loaded before pglab read no pins; the stage runner's re-exec gives the driver the pinned path."""
    script = tmp_path / "driver.py"
    script.write_text(
        "import numpy, json, sys\nimport pglab\nfrom pglab import numerics\n"
        "print('loaded early:', numerics.loaded_before_pins(), file=sys.stderr)\n"
        "numerics.reexec_if_loaded_unpinned()\n"
        "print(json.dumps(numerics.code_path()))\n"
    )
    env = {key: value for key, value in os.environ.items() if key not in numerics.PINS}
    out = subprocess.run(
        [sys.executable, str(script)], env=env, capture_output=True, text=True, timeout=300, check=True
    )
    assert "loaded early: ('numpy',)" in out.stderr  # the first execution saw numpy unpinned ...
    assert "loaded early: ()" in out.stderr  # ... and the second, re-executed, did not
    assert numerics.mismatches(json.loads(out.stdout)) == {}


def test_an_explicit_value_is_kept_and_reported() -> None:
    environ = {"OPENBLAS_CORETYPE": "Nehalem"}
    added = numerics.pin_environment(environ)
    assert environ["OPENBLAS_CORETYPE"] == "Nehalem" and "OPENBLAS_CORETYPE" not in added
    assert numerics.differs_from_pins(environ) == {"OPENBLAS_CORETYPE": "Nehalem"}
    path = {**numerics.expected_code_path(), "openblas_coretype": "Nehalem"}
    assert numerics.mismatches(path) == {"openblas_coretype": ("Haswell", "Nehalem")}
    assert numerics.tags(path)["pglab.numerics.pinned"] == "false"


def test_this_test_process_is_pinned() -> None:
    """pytest loads pglab.numerics as a plugin (pyproject's addopts) before anything imports numpy."""
    assert numerics.loaded_before_pins() == ()
    assert numerics.mismatches() == {}
