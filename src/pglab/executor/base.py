"""The executor contract and what every backend shares: calls, failures, shared objects, worker caches."""

from __future__ import annotations

import contextlib
import hashlib
import pickle
import time
import traceback
from collections import OrderedDict
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any


class ExecutorError(RuntimeError):
    """The executor itself failed (a stall, a dead pool, a bad backend setting)."""


class UnitFailed(RuntimeError):
    """A unit raised: the message names its key; ``details`` holds the worker's traceback."""

    def __init__(self, key: str, error: str, details: str = ""):
        super().__init__(f"unit {key!r} failed: {error}")
        self.key = key
        self.error = error
        self.details = details


@dataclass(frozen=True)
class Call:
    """One unit as the executor sees it: a key and a module-level function with its arguments."""

    key: str
    fn: Callable[..., Any]
    args: tuple = ()


_WORKER_CACHE: dict[Any, Any] = {}
_SHARED: OrderedDict[str, Any] = OrderedDict()
SHARED_KEEP = 8
"""Shared objects a worker keeps (least recently used first out): go_rl ships new weights every iteration."""
_THREADS_SET = False


def cached(key: Any, factory: Callable[[], Any]) -> Any:
    """What a worker builds once and reuses across its units (a network, a GNU Go engine).

    The same in every backend: the driver process when serial, each pool
    process, each Ray worker.  ``key`` must say everything the object depends
    on (e.g. a checkpoint's content digest), so a cached object is never stale.
    """
    if key not in _WORKER_CACHE:
        _WORKER_CACHE[key] = factory()
    return _WORKER_CACHE[key]


def clear_cache() -> None:
    """Forget the worker cache, closing what has a ``close`` (GNU Go engines)."""
    for obj in list(_WORKER_CACHE.values()):
        close = getattr(obj, "close", None)
        if callable(close):
            with contextlib.suppress(Exception):  # a dying engine must not hide the error that stopped the stage
                close()
    _WORKER_CACHE.clear()
    _SHARED.clear()


def invoke(call: Call) -> tuple[str, bool, Any, float]:
    """Run one call in a worker: (key, ok, result or (error, traceback), seconds it took).

    Failures travel back as text, not as pickled exceptions: an exception
    class that does not unpickle would otherwise hide which unit failed.
    """
    global _THREADS_SET
    if not _THREADS_SET:
        import torch
        from threadpoolctl import threadpool_limits

        # One thread per worker, for torch and for numpy's BLAS alike, in every backend: these small
        # batched ops ran ~2x faster than with two, N workers on N cores must not each spawn N
        # threads, and the same thread count everywhere keeps every reduction in the same order.
        torch.set_num_threads(1)
        threadpool_limits(limits=1)
        _THREADS_SET = True
    started = time.perf_counter()
    try:
        result = call.fn(*call.args)
    except Exception as e:  # every unit failure is reported with its key
        return call.key, False, (f"{type(e).__name__}: {e}", traceback.format_exc()), time.perf_counter() - started
    return call.key, True, result, time.perf_counter() - started


class Shared:
    """An object shipped to the workers once (e.g. the current weights of a go_rl iteration).

    Units receive the handle in their arguments and call :meth:`get`; each
    worker process fetches and unpickles it at most once.  ``digest`` is the
    content hash, which is what a unit's fingerprint sees (never the handle).
    """

    def __init__(self, digest: str, payload: Any, kind: str):
        self.digest = digest
        self._payload = payload  # the object (serial), a file path (processes) or an ObjectRef (ray)
        self._kind = kind

    def get(self) -> Any:
        if self._kind == "object":
            return self._payload
        if self.digest in _SHARED:
            _SHARED.move_to_end(self.digest)
        else:
            _SHARED[self.digest] = self._fetch()
            while len(_SHARED) > SHARED_KEEP:
                _SHARED.popitem(last=False)
        return _SHARED[self.digest]

    def _fetch(self) -> Any:
        if self._kind == "file":
            with open(self._payload, "rb") as handle:
                return pickle.load(handle)
        import ray

        return ray.get(self._payload)

    def __repr__(self) -> str:
        return f"Shared({self.digest[:12]})"


def digest_of(obj: Any) -> str:
    return hashlib.sha256(pickle.dumps(obj, protocol=5)).hexdigest()


class Executor:
    """Runs calls and yields ``(key, result, seconds)`` in the order they finish.

    A unit that raises stops the run with :class:`UnitFailed` naming its key;
    the results yielded before it are the caller's to keep.
    """

    name = "base"

    def __init__(self, workers: int):
        self.workers = workers

    def run(self, calls: Sequence[Call]) -> Iterator[tuple[str, Any, float]]:
        raise NotImplementedError

    def share(self, obj: Any) -> Shared:
        return Shared(digest_of(obj), obj, "object")

    def close(self) -> None:
        """Release the workers (an executor may be reused for several runs until then)."""

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"{self.name}(workers={self.workers})"


def unwrap(key: str, ok: bool, value: Any) -> Any:
    if ok:
        return value
    error, details = value
    raise UnitFailed(key, error, details)
