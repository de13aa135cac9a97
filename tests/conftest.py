import os
import time

import pytest
import torch

os.environ.setdefault("MPLBACKEND", "Agg")

TINY_EXECUTOR = {"PGLAB_EXECUTOR": "processes", "PGLAB_WORKERS": "2"}


@pytest.fixture(autouse=True)
def _one_thread():
    torch.set_num_threads(1)
    yield


@pytest.fixture(scope="session")
def ray_local():
    """One local Ray instance (2 CPUs, loopback only) shared by the tests that need it (≈ 3 s to start)."""
    import ray

    from pglab.executor.ray_backend import init_ray

    init_ray(2)
    yield ray
    ray.shutdown()


@pytest.fixture(scope="session")
def tiny_pipeline(tmp_path_factory):
    """The tiny pipeline, run once with `dvc repro` on the processes backend (2 workers), in a copy.

    {"path": the copy, "env": its environment, "first": the repro's CompletedProcess, "seconds": its
    wall time}.  Shared by every test of the session: a test that changes files works on its own copy.
    """
    from repo_copy import BIN, run, tiny_copy

    dst, env = tiny_copy(tmp_path_factory.mktemp("pglab") / "repo", TINY_EXECUTOR)
    start = time.perf_counter()
    first = run([str(BIN / "dvc"), "repro"], dst, env, timeout=1800)
    return {"path": dst, "env": env, "first": first, "seconds": time.perf_counter() - start}
