"""Stage ``learning`` as units of work: its plan, its child runs, and the driver on a small budget.

A rerun (e.g. after a kill) reuses every stored unit and writes the same
metrics; one or two worker processes write the same metrics too.
"""

from pathlib import Path

import pytest
import yaml
from stage_driver import ROOT, metrics, run_driver, save_params

from pglab.config.load import deep_merge, read_yaml
from pglab.config.params import validate_section
from pglab.learning import plan
from pglab.learning.children import ChildRuns

SMALL = {  # over the tiny profile: fewer estimators, runs and episodes, two pendulum seeds
    "curves": {"estimators": ["reinforce", "reinforce_baseline"], "seeds": 3, "updates": 3, "bootstrap": 100},
    "sutton_barto": {"runs": 3, "episodes": 60, "final_window": 10},
    "aliased": {"runs": 3, "q_learning": {"episodes": 100}, "softmax": {"episodes": 100}},
    "pennies": {"iterations": 200, "runs": 3},
    "pendulum": {"seeds": 2, "max_env_steps": 600, "final_episodes": 2},
}
PLANNED = 2 + 2 * 2 + 3 + 2  # optima, curves, the three single units, pendulum runs


def small_section() -> dict:
    base = read_yaml(ROOT / "params.yaml")["learning"]
    tiny = deep_merge(base, read_yaml(ROOT / "experiments" / "profiles" / "tiny.yaml")["learning"])
    return validate_section("learning", deep_merge(tiny, SMALL))


def test_plan_keys_start_with_their_kind_and_work_counts_them():
    section = small_section()
    units = plan.units(section, seed=7)
    keys = [u.key for u in units]
    assert keys == [
        "optimum/short_corridor",
        "optimum/aliased_gridworld",
        "sutton_barto/all",
        "pendulum/reinforce_baseline/s7",
        "pendulum/reinforce_baseline/s8",
        "aliased/all",
        "curve/short_corridor/reinforce",
        "curve/short_corridor/reinforce_baseline",
        "curve/aliased_gridworld/reinforce",
        "curve/aliased_gridworld/reinforce_baseline",
        "pennies/all",
    ]
    counts = {}
    for key in keys:
        counts[key.split("/")[0]] = counts.get(key.split("/")[0], 0) + 1
    assert plan.work({"seed": 7, "learning": section}).units_by_kind == counts
    # a curve's arguments hold only its own step-size override and not the aggregate's bootstrap
    curve = next(u for u in units if u.key == "curve/short_corridor/reinforce")
    assert "alpha_overrides" not in curve.args[1] and "bootstrap" not in curve.args[3]


def test_a_curve_child_run_waits_for_its_envs_optimum():
    section = small_section()
    children = ChildRuns(section)
    curve = {
        "env": "short_corridor",
        "estimator": "reinforce",
        "alpha": 0.05,
        "final": {"value": -20.0, "lo": -21.0, "hi": -19.0},
        "episodes": [0, 8],
        "J_mean": [-30.0, -20.0],
        "J_iqm": [-30.0, -20.0],
    }
    assert children.arrived("curve/short_corridor/reinforce", curve) == []
    ready = children.arrived("optimum/short_corridor", {"env": "short_corridor", "J_star_loglinear": -11.7})
    assert [c.name for c in ready] == ["curves/short_corridor/reinforce"]
    assert ready[0].metrics["learning/J_star"] == -11.7 and ready[0].steps[1] == (
        8,
        {"learning/J": -20.0, "learning/J_iqm": -20.0},
    )
    assert children.arrived("optimum/aliased_gridworld", {"env": "aliased_gridworld", "J_star_loglinear": 1.0}) == []


def _run_small(directory: Path, monkeypatch, section: dict | None = None, **env) -> dict:
    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    params["profile"] = "default"
    params["learning"] = section or small_section()
    save_params(directory, params)
    for name, value in env.items():
        monkeypatch.setenv(name, value)
    assert run_driver("learning", directory) == 0
    return metrics(directory, "learning")


@pytest.mark.slow  # runs the learning stage twice
def test_a_rerun_reuses_every_stored_unit_and_writes_the_same_metrics(tmp_path, monkeypatch):
    first = _run_small(tmp_path, monkeypatch, PGLAB_EXECUTOR="serial")
    assert first["run"]["units"]["planned"] == first["run"]["units"]["computed"] == PLANNED
    assert set(first["headline"]["inverted_pendulum_final_return"]) == {"reinforce_baseline"}
    assert first["headline"]["inverted_pendulum_final_return"]["reinforce_baseline"]["n"] == 2
    curves_csv = (tmp_path / "plots" / "learning" / "curves.csv").read_text()
    again = _run_small(tmp_path, monkeypatch, PGLAB_EXECUTOR="serial")  # as after a kill: all units stored
    assert again["run"]["units"]["resumed"] == again["run"]["resumed_units"] == PLANNED
    assert again["run"]["units"]["computed"] == 0
    assert again["headline"] == first["headline"] and again["results"] == first["results"]
    assert (tmp_path / "plots" / "learning" / "curves.csv").read_text() == curves_csv
    # the aggregate's bootstrap is a reduce param: no unit depends on it
    section = small_section()
    section["curves"]["bootstrap"] = 200
    rebooted = _run_small(tmp_path, monkeypatch, section, PGLAB_EXECUTOR="serial")
    assert (
        rebooted["run"]["units"]["resumed"] == PLANNED and rebooted["results"]["curves"] == first["results"]["curves"]
    )
