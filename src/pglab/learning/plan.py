"""The plan of stage ``learning``: its params section + seed -> units of work (docs/DESIGN.md, "Units of work").

One unit per exact optimum (``optimum/<env>``), per learning curve
(``curve/<env>/<estimator>``, all its seeds in one batch), one each for the
Sutton & Barto batch, the aliased grid world and matching pennies
(``<kind>/all``), and one per InvertedPendulum run (``pendulum/<method>/s<seed>``).
All of them are independent, so the stage runs them in one go on any executor.
A unit's arguments hold only the params it reads, so changing one param
recomputes only the units that depend on it.
"""

from __future__ import annotations

from typing import Any

from pglab.learning import units as unit_fns
from pglab.units import StageWork, Unit

OPTIMUM_KEYS = ("mdp", "horizon", "theta0")
"""What of a curve env the exact optimum depends on (not its step sizes)."""
CURVE_KEYS = ("episodes", "updates", "seeds")
"""What of ``curves`` one learning curve depends on (not the bootstrap of the aggregate)."""


def _curve_env(spec: dict[str, Any], estimator: str) -> dict[str, Any]:
    """The env entry as one curve sees it: only its own step-size override."""
    out = {key: value for key, value in spec.items() if key != "alpha_overrides"}
    if estimator in spec.get("alpha_overrides", {}):
        out["alpha_overrides"] = {estimator: spec["alpha_overrides"][estimator]}
    return out


def pendulum_seeds(section: dict[str, Any], seed: int) -> list[int]:
    """The seeds of the pendulum runs of each method: seed, seed + 1, ..."""
    return [seed + k for k in range(section["pendulum"]["seeds"])]


def units(section: dict[str, Any], seed: int) -> list[Unit]:
    """Every unit of the stage; :mod:`pglab.learning.reduce` reads each kind in this order.

    The executor starts units in plan order, so the long single units (the
    Sutton & Barto batch, the pendulum runs, the aliased grid world) go first
    and the many short curves fill the workers at the end (longest first
    balances a pool); the optima go before them all because each curve's
    child run waits for its env's optimum.
    """
    curves = section["curves"]
    curve_params = {k: curves[k] for k in CURVE_KEYS}
    pendulum = {key: value for key, value in section["pendulum"].items() if key not in ("methods", "seeds")}

    def pendulum_params(method: str) -> dict[str, Any]:
        # only the GAE actor-critic reads the critic's params
        if method == "actor_critic_gae":
            return pendulum
        return {key: value for key, value in pendulum.items() if key != "critic"}

    return [
        *(
            Unit(f"optimum/{env}", unit_fns.optimum_unit, (env, {k: spec[k] for k in OPTIMUM_KEYS if k in spec}))
            for env, spec in curves["envs"].items()
        ),
        Unit("sutton_barto/all", unit_fns.sutton_barto_unit, (section["sutton_barto"], seed)),
        *(
            Unit(f"pendulum/{method}/s{run_seed}", unit_fns.pendulum_unit, (method, run_seed, pendulum_params(method)))
            for method in section["pendulum"]["methods"]
            for run_seed in pendulum_seeds(section, seed)
        ),
        Unit("aliased/all", unit_fns.aliased_unit, (section["aliased"], seed)),
        *(
            Unit(f"curve/{env}/{est}", unit_fns.curve_unit, (env, _curve_env(spec, est), est, curve_params, seed))
            for env, spec in curves["envs"].items()
            for est in curves["estimators"]
        ),
        Unit("pennies/all", unit_fns.pennies_unit, (section["pennies"], seed)),
    ]


def work(params: dict[str, Any]) -> StageWork:
    """How many units of each kind ``params`` (all of params.yaml, merged) would plan (``pglab plan``)."""
    section = params["learning"]
    curves, sutton_barto, aliased, pennies = (section[key] for key in ("curves", "sutton_barto", "aliased", "pennies"))
    envs = len(curves["envs"])
    # a unit's cost grows with the episodes (or iterations, env steps) it simulates
    sizes = {
        "curve": curves["seeds"] * curves["updates"] * curves["episodes"],
        "sutton_barto": sutton_barto["runs"] * sutton_barto["episodes"] * (len(sutton_barto["alphas"]) + 1),
        "aliased": aliased.get("runs", 1) * (aliased["softmax"]["episodes"] + aliased["q_learning"]["episodes"]),
        "pennies": pennies.get("runs", 1) * pennies["iterations"],
        "pendulum": section["pendulum"]["max_env_steps"],
    }
    return StageWork(
        {
            "optimum": envs,
            "curve": envs * len(curves["estimators"]),
            "sutton_barto": 1,
            "aliased": 1,
            "pennies": 1,
            "pendulum": len(section["pendulum"]["methods"]) * section["pendulum"]["seeds"],
        },
        size_by_kind=sizes,
    )
