"""The Go game runner: in-process and pooled runs agree, and a hung game fails fast instead of hanging."""

import time

import pytest

from pglab.go.workers import run_jobs


def _collect_into(out):
    return lambda *result: out.append(result)


def test_pooled_and_in_process_runs_collect_the_same_results():
    jobs = [3, 1, 4, 1, 5]
    one, two = [], []
    run_jobs(jobs, divmod_by_two, _collect_into(one), workers=1, initializer=int)
    run_jobs(jobs, divmod_by_two, _collect_into(two), workers=2, initializer=int)
    assert one == [divmod(j, 2) for j in jobs]
    assert sorted(two) == sorted(one)


def test_a_hung_game_raises_after_the_stall_limit_and_the_workers_are_stopped():
    start = time.perf_counter()
    with pytest.raises(RuntimeError, match="no test game finished within 2 s"):
        run_jobs([60.0, 60.0], time.sleep, _collect_into([]), workers=2, initializer=int, stall_seconds=2.0,
                 what="test game")
    # shutdown(wait=True) would have waited the full 60 s for the sleeping workers.
    assert time.perf_counter() - start < 30


# divmod with a fixed divisor, importable by spawned workers (pytest puts tests/ on sys.path).
def divmod_by_two(job):
    return divmod(job, 2)
