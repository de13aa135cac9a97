"""A local pool of worker processes forked from a fresh server, with a stall watchdog.

* ``forkserver``, not fork: the driver may hold torch's thread pools, which a
  forked child can deadlock on.  The server is a fresh interpreter that has
  run nothing but imports: it loads torch and the modules of the pool's unit
  functions once, and each worker is forked from it ready to work.  A spawned
  worker imported them itself: ≈ 6 CPU-s per worker per stage, paid twice by
  a two-worker pool (``benchmarks/pool_start.py``).  A
  ``ProcessPoolExecutor`` (unlike ``mp.Pool``) reports a dead worker instead
  of waiting for it forever.
* A worker gets the driver's environment as it is when the pool starts (the
  server's is the one of its own start, the first pool's in the process):
  GNU Go's ``PATH`` and the tracking settings are read at run time.  What is
  read at import (the pinned numerics) is the same in both: pglab.numerics
  sets it before torch first loads, and it never changes in a process.
* A stall watchdog turns a hung unit (nothing finished for ``stall_seconds``)
  into a clear error; the results already handed back are the caller's.
* Shared objects are written once to a temporary file that each worker reads
  once, instead of being pickled into every call.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import shutil
import sys
import tempfile
from collections.abc import Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from typing import Any

from pglab.executor.base import Call, Executor, ExecutorError, Shared, digest_of, invoke, unwrap
from pglab.io import atomic_write_bytes


@contextmanager
def without_main_module():
    """Workers skip re-running the parent's ``__main__`` (a stage driver).

    A new worker (spawned, or forked from the server and then prepared as a
    spawned one) imports the parent's main script before it unpickles its
    job; for a stage driver that is MLflow and the stage runner, ≈ 7 CPU-seconds
    per worker for nothing: the worker needs only the module of its function.
    Workers start on the first ``submit``, so hiding the path for it is enough.
    """
    main = sys.modules.get("__main__")
    path = getattr(main, "__file__", None)
    spec = getattr(main, "__spec__", None)
    if main is None or path is None or spec is not None:
        yield
        return
    del main.__file__
    try:
        yield
    finally:
        main.__file__ = path


def preloaded_modules(calls: Sequence[Call]) -> list[str]:
    """What the fork server imports before it forks a worker: torch and the units' own modules.

    A function of the driver's ``__main__`` is left to the worker (the server
    never runs a driver's script).
    """
    modules = {"torch", invoke.__module__}
    for call in calls:
        function = getattr(call.fn, "func", call.fn)  # a functools.partial's function
        module = getattr(function, "__module__", None)
        if module and module != "__main__":
            modules.add(module)
    return sorted(modules)


def adopt_environment(environment: dict[str, str]) -> None:
    """A pool worker's initializer: the driver's environment as it was when the pool started."""
    os.environ.clear()
    os.environ.update(environment)


class ProcessExecutor(Executor):
    name = "processes"

    def __init__(self, workers: int, stall_seconds: float = 900.0):
        super().__init__(workers)
        self.stall_seconds = stall_seconds
        self._pool: ProcessPoolExecutor | None = None
        self._shared_dir: str | None = None

    def _ensure_pool(self, calls: Sequence[Call]) -> ProcessPoolExecutor:
        if self._pool is None:
            context = mp.get_context("forkserver")
            # read only when the process's server starts (its first pool); later pools' workers import
            # what else they need themselves
            context.set_forkserver_preload(preloaded_modules(calls))
            self._pool = ProcessPoolExecutor(
                self.workers, mp_context=context, initializer=adopt_environment, initargs=(dict(os.environ),)
            )
        return self._pool

    def share(self, obj: Any) -> Shared:
        import pickle

        if self._shared_dir is None:
            self._shared_dir = tempfile.mkdtemp(prefix="pglab-shared-")
        data = pickle.dumps(obj, protocol=5)
        digest = digest_of(obj)
        path = os.path.join(self._shared_dir, digest + ".pkl")
        if not os.path.exists(path):
            atomic_write_bytes(path, data)
        return Shared(digest, path, "file")

    def run(self, calls: Sequence[Call]) -> Iterator[tuple[str, Any, float]]:
        if not calls:
            return
        pool = self._ensure_pool(calls)
        try:
            with without_main_module():
                pending = {pool.submit(invoke, call) for call in calls}
            while pending:
                finished, pending = wait(pending, timeout=self.stall_seconds, return_when=FIRST_COMPLETED)
                if not finished:
                    raise ExecutorError(
                        f"no unit finished within {self.stall_seconds:.0f} s (a hung worker?); "
                        "the finished units are kept: rerun to resume"
                    )
                for fut in finished:
                    key, succeeded, value, seconds = fut.result()
                    yield key, unwrap(key, succeeded, value), seconds
        except BrokenProcessPool as e:
            self._stop()
            raise ExecutorError(
                "a worker process died (killed, or out of memory); the finished units are kept: rerun to resume"
            ) from e
        except BaseException:
            self._stop()
            raise

    def _stop(self) -> None:
        """Stop the workers now: ``shutdown(wait=True)`` would wait for a hung unit forever.

        Python 3.11 has no public way to kill an executor's workers (3.14 adds
        ``terminate_workers``), hence the private ``_processes``.
        """
        pool, self._pool = self._pool, None
        if pool is None:
            return
        for process in list((getattr(pool, "_processes", None) or {}).values()):
            process.terminate()
        pool.shutdown(wait=False, cancel_futures=True)

    def close(self) -> None:
        # Every unit handed out has finished: stopping the idle workers is safe, and waiting for
        # workers that loaded torchrl to exit by themselves took 5-7 s per stage.
        self._stop()
        if self._shared_dir is not None:
            shutil.rmtree(self._shared_dir, ignore_errors=True)
            self._shared_dir = None
