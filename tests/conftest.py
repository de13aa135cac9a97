import os

import pytest
import torch

os.environ.setdefault("MPLBACKEND", "Agg")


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
