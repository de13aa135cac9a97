"""The ``learning`` section of params.yaml (stage ``learning``, lecture §9.1-9.4).

Every key is known, estimator names come from the registry, MDP names from
the library, pendulum methods from :data:`pglab.learning.pendulum.METHODS`,
and theta0 must have the MDP's feature count: all checked before any work.
"""

from __future__ import annotations

from typing import Any

from pglab.config.validate import Custom, Dict, Float, Int, List, Map, ParamsError, Str

POS = Float(min=0.0, min_exclusive=True)
PROB = Float(min=0.0, max=1.0)


def _estimators() -> list[str]:
    from pglab.estimators.registry import ESTIMATORS

    return sorted(ESTIMATORS)


def _check_env(value: Any, path: str) -> dict:
    out = Dict(
        {
            "mdp": Str(choices=("short_corridor", "aliased_gridworld")),
            "horizon": Int(min=1),
            "theta0": List(Float(), min_len=1),
            "alpha": POS,
            "alpha_overrides": Map(POS),
            "max_step_norm": POS,
        },
        optional=frozenset({"theta0", "alpha_overrides", "max_step_norm"}),
    ).check(value, path)
    from pglab.mdp.library import make

    mdp = make(out["mdp"], horizon=out["horizon"])
    if "theta0" in out and len(out["theta0"]) != mdp.n_features:
        raise ParamsError(f"{path}.theta0: must have {mdp.n_features} entries for {out['mdp']}, got {out['theta0']!r}")
    for name in out.get("alpha_overrides", {}):
        if name not in _estimators():
            raise ParamsError(f"{path}.alpha_overrides.{name}: unknown estimator; known: {', '.join(_estimators())}")
    return out


CURVES = Dict(
    {
        "envs": Map(Custom(_check_env), min_len=1),
        "estimators": List(Str(choices=_estimators), min_len=1, unique=True),
        "episodes": Int(min=1),
        "updates": Int(min=1),
        "seeds": Int(min=2),
        "bootstrap": Int(min=100),
    }
)


def _check_sb(value: Any, path: str) -> dict:
    out = Dict(
        {
            "runs": Int(min=2),
            "episodes": Int(min=1),
            "alphas": List(POS, min_len=1, unique=True),
            "baseline": Dict({"alpha_theta": POS, "alpha_w": POS}),
            "theta0": List(Float(), min_len=2),
            "min_prob": Float(min=0.0, max=0.49),
            "final_window": Int(min=1),
        }
    ).check(value, path)
    if len(out["theta0"]) != 2:
        raise ParamsError(f"{path}.theta0: must have 2 entries for short_corridor, got {out['theta0']!r}")
    if out["final_window"] > out["episodes"]:
        raise ParamsError(f"{path}.final_window: must be <= episodes ({out['episodes']}), got {out['final_window']}")
    return out


ALIASED = Dict(
    {
        "horizon": Int(min=1),
        "runs": Int(min=2),
        "softmax": Dict({"alpha": POS, "alpha_w": Float(min=0.0), "episodes": Int(min=1)}),
        "q_learning": Dict(
            {"alpha": Float(min=0.0, max=1.0, min_exclusive=True), "epsilon": PROB, "episodes": Int(min=1)}
        ),
    }
)


def _check_p0(value: Any, path: str) -> list[float]:
    out = List(Float(min=0.0, max=1.0, min_exclusive=True), min_len=2).check(value, path)
    if len(out) != 2 or max(out) >= 1.0:
        raise ParamsError(f"{path}: must be [Pr_row[Heads], Pr_col[Heads]], got {value!r}")
    return out


PENNIES = Dict(
    {
        "p0": Custom(_check_p0),
        "eta": POS,
        "iterations": Int(min=10),
        "runs": Int(min=2),
        "games": Int(min=1),
        "epsilon_greedy": List(PROB),
        "near_deterministic": List(PROB),
    }
)


def _methods() -> list[str]:
    from pglab.learning.pendulum import METHODS

    return list(METHODS)


PENDULUM = Dict(
    {
        "methods": List(Str(choices=_methods), min_len=1, unique=True),
        "seeds": Int(min=1),
        "iterations": Int(min=1),
        "episodes": Int(min=1),
        "horizon": Int(min=1, max=1000),  # InvertedPendulum-v5's TimeLimit is 1000 steps
        "max_env_steps": Int(min=1),
        "sigma": POS,
        "lr": POS,
        "gamma": Float(min=0.0, max=1.0, min_exclusive=True),
        "final_episodes": Int(min=1),
        "critic": Dict({"lmbda": PROB, "width": Int(min=1), "lr": POS, "epochs": Int(min=1)}),
    }
)

LEARNING = Dict(
    {
        "curves": CURVES,
        "sutton_barto": Custom(_check_sb),
        "aliased": ALIASED,
        "pennies": PENNIES,
        "pendulum": PENDULUM,
    }
)
"""The ``learning`` section: learning curves, S&B Figs. 13.1/13.2, aliased grid, pennies, pendulum."""
