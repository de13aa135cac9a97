"""The backend from the environment (``PGLAB_EXECUTOR``, ``PGLAB_WORKERS``), never from params."""

from __future__ import annotations

import os

from pglab.executor.base import Executor, ExecutorError

BACKENDS = ("serial", "processes", "ray")


def workers_from_env() -> int:
    raw = os.environ.get("PGLAB_WORKERS", "")
    if not raw:
        return len(os.sched_getaffinity(0))
    try:
        workers = int(raw)
    except ValueError:
        workers = 0
    if workers < 1:
        raise ExecutorError(f"PGLAB_WORKERS must be an integer >= 1, got {raw!r}")
    return workers


def from_env(stall_seconds: float | None = None) -> Executor:
    """The executor ``PGLAB_EXECUTOR`` names (default: processes, serial with one worker)."""
    workers = workers_from_env()
    name = os.environ.get("PGLAB_EXECUTOR", "") or ("serial" if workers == 1 else "processes")
    if name not in BACKENDS:
        raise ExecutorError(f"PGLAB_EXECUTOR must be one of {', '.join(BACKENDS)}, got {name!r}")
    stall = stall_seconds if stall_seconds is not None else float(os.environ.get("PGLAB_STALL_SECONDS", 900))
    if name == "serial":
        from pglab.executor.serial import SerialExecutor

        return SerialExecutor()
    if name == "processes":
        from pglab.executor.processes import ProcessExecutor

        return ProcessExecutor(workers, stall_seconds=stall)
    from pglab.executor.ray_backend import RayExecutor

    return RayExecutor(workers, stall_seconds=stall)
