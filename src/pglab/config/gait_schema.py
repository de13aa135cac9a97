"""The ``gait`` section of params.yaml (stage ``gait``, lecture §9.5.1).

Every key is known (a typo is an error naming it), method names come from
:data:`pglab.gait.search.METHODS`, and the whole ``evaluation`` / ``search``
blocks are also checked by constructing the library's own config objects,
so a combination the library would reject (e.g. ``ramp > settle``) fails
here, before any simulation, with the key named.
"""

from __future__ import annotations

from typing import Any

from pglab.config.validate import Custom, Dict, Float, Int, List, ParamsError, Str


def _methods() -> list[str]:
    from pglab.gait.search import METHODS

    return list(METHODS)


def _check_friction(value: Any, path: str) -> list[float]:
    out = List(Float(min=0.0, min_exclusive=True), min_len=2).check(value, path)
    if len(out) != 2 or out[0] > out[1]:
        raise ParamsError(f"{path}: must be [lo, hi] with 0 < lo <= hi, got {value!r}")
    return out


EVALUATION_FIELDS = {
    "duration": Float(min=0.0, min_exclusive=True),
    "settle": Float(min=0.0),
    "ramp": Float(min=0.0),
    "timestep": Float(min=0.0, max=0.02, min_exclusive=True),
    "position_noise": Float(min=0.0),
    "yaw_noise": Float(min=0.0),
    "joint_noise": Float(min=0.0),
    "friction_range": Custom(_check_friction),
    "gain_noise": Float(min=0.0),
    "ctrl_bias": Float(min=0.0),
    "ctrl_noise": Float(min=0.0),
    "fall_height": Float(min=0.0),
    "fall_up_min": Float(min=-1.0, max=1.0),
}
"""EvalConfig's fields (all but the robot geometry); any subset may be given."""

SEARCH_FIELDS = {
    "eta": Float(min=0.0),
    "n_policies": Int(min=1),
    "repeats": Int(min=1),
    "epsilon_scale": Float(min=0.0, min_exclusive=True),
    "monitor_repeats": Int(min=0),
    "final_repeats": Int(min=1),
}


def _library_check(node: Dict, build: str):
    """A Dict node whose result must also be accepted by the library's config class."""

    def check(value: Any, path: str) -> dict:
        out = node.check(value, path)
        try:
            if build == "evaluation":
                from pglab.gait.evaluate import EvalConfig

                EvalConfig(**out)
            else:
                from pglab.gait.search import SearchConfig

                kwargs = {k: v for k, v in out.items() if k != "epsilon_scale"}
                SearchConfig(**kwargs)
        except (TypeError, ValueError) as e:
            raise ParamsError(f"{path}: {e}") from None
        return out

    return Custom(check)


EVALUATION = _library_check(Dict(EVALUATION_FIELDS, optional=frozenset(EVALUATION_FIELDS)), "evaluation")

SEARCH = _library_check(Dict(SEARCH_FIELDS), "search")

FILMSTRIP = Dict(
    {
        "frames": Int(min=1, max=16),
        "width": Int(min=32, max=640),
        "height": Int(min=32, max=480),
    }
)


def _check_gait(value: Any, path: str) -> dict:
    out = Dict(
        {
            "methods": List(Str(choices=_methods), min_len=1, unique=True),
            "seeds": Int(min=1),
            "evaluations": Int(min=1),
            "threads": Int(min=0),  # rollout threads per search; 0 = this worker's share of the CPUs
            "search": SEARCH,
            "evaluation": EVALUATION,
            "filmstrip": FILMSTRIP,
        }
    ).check(value, path)
    from pglab.gait.search import SearchConfig

    cfg = SearchConfig(**{k: v for k, v in out["search"].items() if k != "epsilon_scale"})
    for method in out["methods"]:
        if out["evaluations"] < cfg.cost(method):
            raise ParamsError(
                f"{path}.evaluations: must be >= one {method} iteration ({cfg.cost(method)} traversals), "
                f"got {out['evaluations']}"
            )
    return out


GAIT = Custom(_check_gait)
"""The ``gait`` section: methods x seeds, each with the same traversal budget."""
