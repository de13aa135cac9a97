"""Run independent Go games over worker processes: a spawn pool with a stall watchdog.

Expert-game generation (GNU Go self-play) and the tournament both play many
independent games, each a pure function of its job, and write each game as it
ends so a killed run resumes.  What they share lives here:

* ``workers == 1`` plays in-process (no pickling, easy to debug);
* otherwise a ``spawn`` ``ProcessPoolExecutor``: not fork, because the caller
  may hold torch's thread pools, which a forked child can deadlock on; an
  executor (unlike ``mp.Pool``) reports a dead worker instead of waiting for it
  forever;
* a stall watchdog turns a hung engine (no game finished for ``stall_seconds``)
  into a clear error, and the games already collected are kept.
"""
from __future__ import annotations

import multiprocessing as mp
import sys
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager


@contextmanager
def without_main_module():
    """Spawned workers skip re-running the parent's ``__main__`` (a stage driver).

    A spawned child imports the parent's main script before it unpickles its
    job; for a stage driver that is MLflow and the stage runner, ≈ 7 CPU-seconds
    per worker (a minute of wall time on a loaded machine) for nothing: the
    worker needs only the module of its job function. The workers are started
    by the first ``submit``, so hiding the script's path for that call is enough.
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


def run_jobs(jobs: Iterable, play: Callable, collect: Callable, *, workers: int, initializer: Callable,
             initargs: tuple = (), close: Callable[[], None] | None = None, stall_seconds: float = 900.0,
             what: str = "game") -> None:
    """Call ``collect(*play(job))`` for every job, in the order the games finish.

    Args:
        play: a module-level function (picklable), run in the workers.
        collect: run in this process as each game's result arrives (e.g. write its SGF).
        initializer, initargs: set up a worker (start its engines); in-process too.
        close: in-process only, release what ``initializer`` opened.
        stall_seconds: with several workers, give up (RuntimeError) when no game
            finishes for this long.
        what: names the games in the errors ("expert game", "tournament game").
    Raises:
        RuntimeError: a stall or a dead worker; the games collected so far are kept.
    """
    jobs = list(jobs)
    if not jobs:
        return
    if workers == 1:
        initializer(*initargs)
        try:
            for job in jobs:
                collect(*play(job))
        finally:
            if close is not None:
                close()
        return
    ctx = mp.get_context("spawn")
    pool = ProcessPoolExecutor(min(workers, len(jobs)), mp_context=ctx, initializer=initializer, initargs=initargs)
    try:
        with without_main_module():
            pending = {pool.submit(play, job) for job in jobs}
        try:
            while pending:
                finished, pending = wait(pending, timeout=stall_seconds, return_when=FIRST_COMPLETED)
                if not finished:
                    raise RuntimeError(f"no {what} finished within {stall_seconds:.0f} s (a hung engine?); "
                                       "the games written so far are kept: rerun to resume")
                for fut in finished:
                    collect(*fut.result())
        except BrokenProcessPool as e:
            raise RuntimeError(f"a worker playing {what}s died; the games written so far are kept: "
                               "rerun to resume") from e
    except BaseException:
        _stop(pool)
        raise
    pool.shutdown(wait=True)


def _stop(pool: ProcessPoolExecutor) -> None:
    """Stop the workers now: ``shutdown(wait=True)`` would wait for a hung game forever.

    Python 3.11 has no public way to kill an executor's workers (3.14 adds
    ``terminate_workers``), hence the private ``_processes``.
    """
    for process in list((getattr(pool, "_processes", None) or {}).values()):
        process.terminate()
    pool.shutdown(wait=False, cancel_futures=True)
