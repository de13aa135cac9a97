"""Stage gait's plan: one unit per (method, seed), work() without building them, thread counts that change no result."""

import os

import numpy as np
import pytest

from pglab.executor.serial import SerialExecutor
from pglab.gait.gait import EPSILON
from pglab.gait.plan import best_run, configs, plan, rollout_threads, search_unit, work
from pglab.gait.search import run_method
from pglab.units import UnitStore, kind_of, run_units

SECTION = {
    "methods": ["kohl_stone", "hill_climb"],
    "seeds": 2,
    "evaluations": 32,
    "threads": 0,
    "search": {
        "eta": 2.0,
        "n_policies": 15,
        "repeats": 1,
        "epsilon_scale": 0.5,
        "monitor_repeats": 0,
        "final_repeats": 2,
    },
    "evaluation": {"duration": 0.6, "settle": 0.3, "ramp": 0.1},
    "filmstrip": {"frames": 1, "width": 64, "height": 48},
}


def test_plan_is_methods_by_seeds_with_readable_keys():
    units = plan(SECTION, seed=7)
    assert [u.key for u in units] == [
        "search/kohl_stone/s7",
        "search/kohl_stone/s8",
        "search/hill_climb/s7",
        "search/hill_climb/s8",
    ]
    assert {kind_of(u.key) for u in units} == {"search"}
    assert [(u.meta["method"], u.meta["seed"]) for u in units] == [
        ("kohl_stone", 7),
        ("kohl_stone", 8),
        ("hill_climb", 7),
        ("hill_climb", 8),
    ]
    assert all(u.fn is search_unit and u.args[2] == 32 for u in units)


def test_work_counts_what_plan_builds():
    params = {"seed": 0, "gait": {**SECTION, "methods": ["kohl_stone", "central", "hill_climb"], "seeds": 3}}
    assert work(params).units_by_kind == {"search": 9}
    assert work(params).units_by_kind["search"] == len(plan(params["gait"], params["seed"]))


def test_configs_scale_epsilon():
    search, evaluation = configs(SECTION)
    assert np.allclose(search.epsilon, 0.5 * EPSILON)
    assert search.final_repeats == 2 and evaluation.duration == 0.6


def test_rollout_threads_are_the_param_or_this_workers_share(monkeypatch):
    assert rollout_threads(3) == 3
    monkeypatch.setenv("PGLAB_EXECUTOR", "processes")
    monkeypatch.setenv("PGLAB_WORKERS", "64")
    assert rollout_threads(0) == 1  # many workers: one thread each, never zero
    monkeypatch.setenv("PGLAB_EXECUTOR", "serial")
    assert rollout_threads(0) == len(os.sched_getaffinity(0))


def test_search_result_does_not_depend_on_rollout_threads():
    search, evaluation = configs(SECTION)
    one, three = (run_method("hill_climb", 5, 32, search, evaluation, n_threads=n) for n in (1, 3))
    assert one == three and len(one["records"]) == 2


def test_units_run_resume_and_match_the_search(tmp_path):
    units = plan({**SECTION, "methods": ["kohl_stone"], "seeds": 1}, seed=3)
    store = UnitStore(tmp_path / "units")
    with SerialExecutor() as executor:  # closing it closes the cached Evaluator's thread pool
        first = run_units(units, executor, store)
        again = run_units(units, lambda: pytest.fail("a stored search was recomputed"), store)
    result = first["search/kohl_stone/s3"]
    assert again == first
    search, evaluation = configs(SECTION)
    assert result == run_method("kohl_stone", 3, 32, search, evaluation, n_threads=1)
    assert [r["evaluations"] for r in result["records"]] == [15, 30]  # the per-iteration curve comes back too


def test_best_run_is_the_fastest_learned_gait_first_on_ties():
    runs = [{"speed_final": 1.0, "seed": 0}, {"speed_final": 2.0, "seed": 1}, {"speed_final": 2.0, "seed": 2}]
    assert best_run(runs)["seed"] == 1
