"""One x86-64 code path for every math library, so the same params and seed give the same bits.

Floating-point sums are not associative, and each library picks its kernels (and their blocking)
from the processor it runs on: two machines with the same instruction set but other cache sizes or
another vendor can train a network to different weights, and a chaotic training run then diverges
(docs/DESIGN.md, *Pinned numerics*, has the measurements). The environment variables below pin each
library to one code path that every x86-64 processor with AVX2 has:

=======================  ===============  ==================================================================
variable                 value            what it pins
=======================  ===============  ==================================================================
``ATEN_CPU_CAPABILITY``  ``avx2``         torch's own vectorised kernels (never AVX-512, where a CPU has it)
``ONEDNN_MAX_CPU_ISA``   ``AVX2``         oneDNN (torch's convolutions) caps its JIT kernels at AVX2
``MKL_CBWR``             ``COMPATIBLE``   MKL (torch's matrix products): its SSE2 branch, the one branch MKL
                                          honours on non-Intel processors (its AVX2 branch silently becomes
                                          AUTO there, measured: AVX2 and AUTO give the same bits on AMD)
``MKL_DYNAMIC``          ``FALSE``        MKL never changes its thread count at run time
``OPENBLAS_CORETYPE``    ``Haswell``      numpy's OpenBLAS kernels (Haswell = AVX2 + FMA)
``NUMBA_CPU_NAME``       ``haswell``      numba compiles its kernels for the generic Haswell target
``NPY_DISABLE_CPU_       ``X86_V4         numpy's own ufunc loops never take their AVX-512 branches (its
FEATURES``               AVX512_ICL       ``np.exp`` gives other last bits there: measured on an AVX-512 AMD
                         AVX512_SPR``     EPYC, where gait's search diverged until this pin; names a CPU
                                          lacks are ignored)
=======================  ===============  ==================================================================

The variables are read when each library loads, so they must be in the environment before numpy,
torch or numba are imported. :func:`pin_environment` sets any that are unset (an explicit value,
e.g. a platform's own ``OPENBLAS_CORETYPE``, is kept and shows in :func:`code_path`); importing
``pglab`` calls it, and spawned pool workers and Ray workers inherit the environment (Ray on a
cluster gets :data:`PINS` in its ``runtime_env``). A driver that imported numpy before pglab is
re-executed with the pins by :func:`reexec_if_loaded_unpinned` (the stage runner and the CLI call it).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Mapping, MutableMapping

PINS: dict[str, str] = {
    "ATEN_CPU_CAPABILITY": "avx2",
    "ONEDNN_MAX_CPU_ISA": "AVX2",
    "MKL_CBWR": "COMPATIBLE",
    "MKL_DYNAMIC": "FALSE",
    "OPENBLAS_CORETYPE": "Haswell",
    "NUMBA_CPU_NAME": "haswell",
    "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR",
}
"""The pinned code path: variable -> value (module docstring)."""

NUMERIC_MODULES = ("numpy", "torch", "numba", "scipy")
"""Modules that read the pins when they load."""

_LOADED_BEFORE_PINS: tuple[str, ...] = ()


def pin_environment(environ: MutableMapping[str, str] | None = None) -> dict[str, str]:
    """Set every pin that ``environ`` (default ``os.environ``) lacks; returns the ones it set."""
    target = os.environ if environ is None else environ
    added = {key: value for key, value in PINS.items() if key not in target}
    target.update(added)
    return added


def _pin_at_import() -> None:
    """What ``import pglab`` does: pin, and remember which numeric modules had loaded without the pins."""
    global _LOADED_BEFORE_PINS
    if pin_environment():
        _LOADED_BEFORE_PINS = tuple(name for name in NUMERIC_MODULES if name in sys.modules)


def loaded_before_pins() -> tuple[str, ...]:
    """The numeric modules this process loaded before the pins were in its environment."""
    return _LOADED_BEFORE_PINS


def reexec_if_loaded_unpinned() -> None:
    """Restart this process with the pins if numpy/torch/numba loaded before them (a driver that
    imported numpy before pglab). A no-op once pinned, so it cannot loop. Never call it inside an
    interactive session or a test process: it replaces the process."""
    if _LOADED_BEFORE_PINS:
        sys.stdout.flush()
        sys.stderr.flush()
        os.execv(sys.executable, [sys.executable, *sys.orig_argv[1:]])


def differs_from_pins(environ: Mapping[str, str] | None = None) -> dict[str, str]:
    """The pins ``environ`` overrides with another value: variable -> its value there."""
    source = os.environ if environ is None else environ
    return {key: source[key] for key, value in PINS.items() if source.get(key, value) != value}


def _numpy_cpu_features() -> dict[str, bool]:
    """numpy's runtime CPU features as its dispatcher sees them (after ``NPY_DISABLE_CPU_FEATURES``)."""
    import importlib

    return dict(getattr(importlib.import_module("numpy._core._multiarray_umath"), "__cpu_features__", {}))


def code_path() -> dict[str, str]:
    """The code path this process computes on, as each library reports it, and the libraries' versions.

    ``torch_capability`` is what ATen dispatches to; ``openblas_coretype`` the kernel set numpy's
    OpenBLAS chose (threadpoolctl); ``numba_cpu`` numba's compile target; ``numpy_x86_v4`` whether
    numpy's ufuncs may take their AVX-512 (x86-64-v4) branches, "off" on a CPU without AVX-512 too; the
    MKL and oneDNN branches are what their variables ask for (neither library reports its choice).
    """
    import numpy
    import torch
    from threadpoolctl import threadpool_info

    blas = [info for info in threadpool_info() if info.get("internal_api") == "openblas"]
    path = {
        "torch_capability": str(torch.backends.cpu.get_cpu_capability()).lower(),
        "openblas_coretype": str(blas[0].get("architecture", "unknown")) if blas else "none",
        "mkl_cbwr": os.environ.get("MKL_CBWR", "unset"),
        "onednn_max_isa": os.environ.get("ONEDNN_MAX_CPU_ISA", "unset"),
        "numpy_x86_v4": "on" if _numpy_cpu_features().get("X86_V4") else "off",
        "torch": torch.__version__,
        "numpy": numpy.__version__,
        "openblas": str(blas[0].get("version", "unknown")) if blas else "none",
    }
    try:
        import numba

        path["numba_cpu"] = str(getattr(numba.config, "CPU_NAME", None) or "host")
        path["numba"] = numba.__version__
    except ImportError:
        path["numba_cpu"] = "none"
    return path


def expected_code_path() -> dict[str, str]:
    """What :func:`code_path` reports under the pins (the library-reported keys only)."""
    return {
        "torch_capability": PINS["ATEN_CPU_CAPABILITY"],
        "openblas_coretype": PINS["OPENBLAS_CORETYPE"],
        "mkl_cbwr": PINS["MKL_CBWR"],
        "onednn_max_isa": PINS["ONEDNN_MAX_CPU_ISA"],
        "numba_cpu": PINS["NUMBA_CPU_NAME"],
        "numpy_x86_v4": "off",
    }


def mismatches(path: Mapping[str, str] | None = None) -> dict[str, tuple[str, str]]:
    """Keys where ``path`` (default: this process's) is not the pinned path: key -> (expected, actual)."""
    actual = code_path() if path is None else path
    return {
        key: (value, actual.get(key, "missing"))
        for key, value in expected_code_path().items()
        if actual.get(key, "missing").lower() != value.lower()
    }


def tags(path: Mapping[str, str] | None = None) -> dict[str, str]:
    """MLflow tags recording the code path and each library's version (``pglab.numerics.<key>``)."""
    actual = code_path() if path is None else path
    out = {f"pglab.numerics.{key}": value for key, value in actual.items()}
    out["pglab.numerics.pinned"] = str(not mismatches(actual)).lower()
    return out
