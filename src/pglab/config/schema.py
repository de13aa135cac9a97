"""The schema of params.yaml: one section per DVC stage, checked before any work."""

from __future__ import annotations

import inspect
from typing import Any

from pglab.config.gait_schema import GAIT
from pglab.config.go_eval_schema import GO_EVAL
from pglab.config.go_rl_schema import GO_RL, GO_VALUE
from pglab.config.go_schema import GO_EXPERT_DATA, GO_ROLLOUT, GO_SL
from pglab.config.learning_schema import LEARNING
from pglab.config.validate import Custom, Dict, Float, Int, List, Map, OneOf, ParamsError, Str
from pglab.estimators.registry import ESTIMATORS
from pglab.mdp.library import MDPS

PROFILES = ("default", "tiny", "paper")

THETA = OneOf(
    (
        List(Float(), min_len=1),
        Dict({"seed": Int(min=0), "scale": Float(min=0.0)}),
    )
)


ESTIMATOR_NAMES = List(Str(choices=lambda: sorted(ESTIMATORS)), min_len=1, unique=True)
BUDGETS = List(Int(min=1), min_len=1, unique=True)
ENV_OVERRIDES = {"estimators": ESTIMATOR_NAMES, "budgets": BUDGETS}


def _check_env(value: Any, path: str) -> dict:
    """An env entry: ``mdp`` (default: the entry's label), builder kwargs, and ``theta``."""
    if not isinstance(value, dict):
        raise ParamsError(f"{path}: must be a mapping, got {value!r}")
    label = path.rsplit(".", 1)[-1]
    name = value.get("mdp", label)
    if name not in MDPS:
        raise ParamsError(f"{path}.mdp: must be one of {', '.join(sorted(MDPS))}, got {name!r}")
    signature = inspect.signature(MDPS[name])
    out = {"mdp": name}
    for key, v in value.items():
        if key == "mdp":
            continue
        if key == "theta":
            out["theta"] = THETA.check(v, f"{path}.theta")
            continue
        if key in ENV_OVERRIDES:  # this env's own estimators / budgets instead of the section's
            out[key] = ENV_OVERRIDES[key].check(v, f"{path}.{key}")
            continue
        if key not in signature.parameters:
            known = ", ".join(["mdp", "theta", *ENV_OVERRIDES, *signature.parameters])
            raise ParamsError(f"{path}.{key}: unknown key for {name}; known keys: {known}, got {v!r}")
        default = signature.parameters[key].default
        if key == "horizon":
            out[key] = Int(min=1).check(v, f"{path}.{key}")
        elif key == "gamma":
            out[key] = Float(min=0.0, max=1.0, min_exclusive=True).check(v, f"{path}.{key}")
        elif key == "sigma":
            out[key] = Float(min=0.0, min_exclusive=True).check(v, f"{path}.{key}")
        elif isinstance(default, str):  # e.g. a gymnasium MDP's features; the builder checks the choice
            out[key] = Str().check(v, f"{path}.{key}")
        elif isinstance(default, int):
            out[key] = Int(min=0 if key == "seed" else 1).check(v, f"{path}.{key}")
        else:
            out[key] = Float().check(v, f"{path}.{key}")
    if "theta" not in out:
        raise ParamsError(f"{path}.theta: missing (required): the theta at which the gradient is measured")
    if (
        out.get("horizon", signature.parameters.get("horizon").default if "horizon" in signature.parameters else None)
        is None
    ):
        raise ParamsError(f"{path}.horizon: missing (required): sampling needs a finite horizon")
    # Building the MDP is cheap: errors that only its builder can see (garnet's
    # branching > n_states, ...) and theta's length are caught here, before any work.
    kwargs = {k: v for k, v in out.items() if k not in ("mdp", "theta", *ENV_OVERRIDES)}
    try:
        mdp = MDPS[name](**kwargs)
    except ValueError as e:
        raise ParamsError(f"{path}: {e}") from None
    theta = out["theta"]
    if isinstance(theta, list) and len(theta) != mdp.n_features:
        raise ParamsError(f"{path}.theta: must have {mdp.n_features} entries for {name}, got {theta!r}")
    return out


ENV = Custom(_check_env)

LAMBDA = Float(min=0.0, max=1.0)

# GAE(lambda): ac_gae's lambda in the cell grid, and the sweep over lambda on some envs
GAE = Dict(
    {
        "lam": LAMBDA,
        "lambdas": List(LAMBDA, min_len=2, unique=True),
        "envs": List(Str(), unique=True),
        "budgets": BUDGETS,
    }
)


def _check_gradient_study(value: Any, path: str) -> dict:
    """The section, and the GAE sweep's envs: labels of ``envs`` that are tabular MDPs."""
    out = Dict(
        {
            "envs": Map(ENV, min_len=1),
            "estimators": ESTIMATOR_NAMES,
            "budgets": BUDGETS,
            "repetitions": Int(min=10),
            "bootstrap": Int(min=100),
            "gae": GAE,
        },
        optional=frozenset({"gae"}),
    ).check(value, path)
    for i, env in enumerate(out.get("gae", {}).get("envs", [])):
        if env not in out["envs"] or out["envs"][env]["mdp"] == "lqr":
            tabular = [e for e, spec in out["envs"].items() if spec["mdp"] != "lqr"]
            raise ParamsError(
                f"{path}.gae.envs[{i}]: must be a tabular env of {path}.envs ({', '.join(tabular)}), got {env!r}"
            )
    return out


GRADIENT_STUDY = Custom(_check_gradient_study)

REPORT = Dict({"title": Str()})

PARAMS = Dict(
    {
        "profile": Str(choices=PROFILES),
        "seed": Int(min=0),
        "gradient_study": GRADIENT_STUDY,
        "learning": LEARNING,
        "gait": GAIT,
        "go_expert_data": GO_EXPERT_DATA,
        "go_rollout": GO_ROLLOUT,
        "go_sl": GO_SL,
        "go_rl": GO_RL,
        "go_value": GO_VALUE,
        "go_eval": GO_EVAL,
        "report": REPORT,
    }
)
