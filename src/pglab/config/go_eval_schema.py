"""The ``go_eval`` section of params.yaml: MCTS settings and the tournament (lecture §9.5.2, AlphaGo phase 3).

Unknown keys are errors naming them; the ``mcts`` block is also checked by
building the library's own ``MCTSConfig``, and the entrant names used in
``skip_pairs`` must be entrants of the tournament, so a typo fails here,
before any game is played.
"""

from __future__ import annotations

from typing import Any

from pglab.config.validate import Bool, Custom, Dict, Float, Int, List, ParamsError, Str

POLICIES = ("random", "rollout", "sl", "rl")
"""Agents without search: uniform random, p_pi, p_sigma, p_rho."""


def _check_mcts(value: Any, path: str) -> dict:
    out = Dict({
        "simulations": Int(min=1),
        "c_puct": Float(min=0.0),
        "batch_size": Int(min=1),
        "virtual_loss": Float(min=0.0),
        "max_seconds": Float(min=0.0),
        "reuse_tree": Bool(),
    }).check(value, path)
    try:
        from pglab.go.search.mcts import MCTSConfig

        MCTSConfig(**out)
    except (TypeError, ValueError) as e:
        raise ParamsError(f"{path}: {e}") from None
    return out


def _check_lambdas(value: Any, path: str) -> list[float]:
    return List(Float(min=0.0, max=1.0), min_len=0, unique=True).check(value, path)


CHECKPOINTS = Dict({"sl": Str(), "rollout": Str(), "rl": Str(), "value": Str()})

ELO = Dict({
    "anchor_rating": Float(),         # the Elo given to GNU Go at the lowest level in gnugo_levels
    "bootstrap": Int(min=10),         # bootstrap resamples of the games for the CIs
    "ridge": Float(min=0.0, min_exclusive=True),
})

_FIELDS = Dict({
    "checkpoints": CHECKPOINTS,
    "policies": List(Str(choices=POLICIES), unique=True),
    "lambdas": Custom(_check_lambdas),
    "mcts": Custom(_check_mcts),
    "gnugo_levels": List(Int(min=0, max=10), min_len=1, unique=True),
    "games_per_pair": Int(min=1),
    "skip_pairs": List(List(Str(), min_len=2)),
    "policy_sampling": Bool(),
    "rollout_impl": Str(choices=("numpy", "fast")),  # fast = pglab.go.models.rollout_compiled (compiled p_pi playouts)
    "elo": ELO,
})


def entrant_names(section: dict) -> list[str]:
    """The tournament's entrants in a fixed order (the names used in skip_pairs and the metrics)."""
    from pglab.go.play.tournament import mcts_name

    return (list(section["policies"]) + [mcts_name(lam) for lam in section["lambdas"]]
            + [f"gnugo_l{level}" for level in sorted(section["gnugo_levels"])])


def _check(value: Any, path: str) -> dict:
    out = _FIELDS.check(value, path)
    names = entrant_names(out)
    if len(names) < 2:
        raise ParamsError(f"{path}: a tournament needs at least two entrants, got {names!r}")
    for i, pair in enumerate(out["skip_pairs"]):
        if len(pair) != 2:
            raise ParamsError(f"{path}.skip_pairs[{i}]: must be a pair of entrant names, got {pair!r}")
        for j, name in enumerate(pair):
            if name not in names:
                raise ParamsError(f"{path}.skip_pairs[{i}][{j}]: must be one of {', '.join(names)}, got {name!r}")
    return out


GO_EVAL = Custom(_check)
"""The ``go_eval`` section: the MCTS agents and the tournament among them, the policies and GNU Go."""
