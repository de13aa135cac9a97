"""The ``go_eval`` section of params.yaml: MCTS settings and the tournament (lecture §9.5.2, AlphaGo phase 3).

Unknown keys are errors naming them; the ``mcts`` block is also checked by
building the library's own ``MCTSConfig``, and the entrant names used in
``featured.pairs`` must be entrants of the tournament, so a typo fails here,
before any game is played. Two rules keep the results a function of the
params: the search budget is ``mcts.simulations`` per move (``max_seconds``
must be 0: a wall-clock cap would make games depend on the machine), and
every pair plays (``skip_pairs`` is gone: a tournament with holes biases the
Bradley-Terry fit towards the pairs that played).
"""

from __future__ import annotations

from typing import Any

from pglab.config.validate import Bool, Custom, Dict, Float, Int, List, ParamsError, Str

POLICIES = ("random", "rollout", "sl", "rl")
"""Agents without search: uniform random, p_pi, p_sigma, p_rho."""


def _check_mcts(value: Any, path: str) -> dict:
    out = Dict(
        {
            "simulations": Int(min=1),
            "c_puct": Float(min=0.0),
            "batch_size": Int(min=1),
            "virtual_loss": Float(min=0.0),
            "max_seconds": Float(min=0.0),
            "reuse_tree": Bool(),
            "expand_threshold": Int(min=0),
        }
    ).check(value, path)
    try:
        from pglab.go.search.mcts import MCTSConfig

        MCTSConfig(**out)
    except (TypeError, ValueError) as e:
        raise ParamsError(f"{path}: {e}") from None
    return _check_fixed_budget(out, path)


def _check_fixed_budget(out: dict, path: str) -> dict:
    if out["max_seconds"] != 0:
        raise ParamsError(
            f"{path}.max_seconds: must be 0 in go_eval (a fixed number of simulations per move, "
            f"never a wall-clock cap, so games do not depend on the machine), got {out['max_seconds']}"
        )
    return out


def _check_lambdas(value: Any, path: str) -> list[float]:
    return List(Float(min=0.0, max=1.0), min_len=0, unique=True).check(value, path)


CHECKPOINTS = Dict({"sl": Str(), "rollout": Str(), "rl": Str(), "value": Str()})

ELO = Dict(
    {
        "anchor_rating": Float(),  # the Elo given to GNU Go at the lowest level in gnugo_levels
        "bootstrap": Int(min=10),  # bootstrap resamples of the games for the CIs
        "ridge": Float(min=0.0, min_exclusive=True),
    }
)

_FIELDS = Dict(
    {
        "checkpoints": CHECKPOINTS,
        "policies": List(Str(choices=POLICIES), unique=True),
        "lambdas": Custom(_check_lambdas),
        "mcts": Custom(_check_mcts),
        "gnugo_levels": List(Int(min=0, max=10), min_len=1, unique=True),
        "games_per_pair": Int(min=1),  # every pair: the Elo round robin
        "featured": Dict(
            {
                "games": Int(min=1),  # games in all (round robin's included) of each featured pair
                "pairs": List(List(Str())),  # the pairs the headline claims rest on
            }
        ),
        "max_moves": Int(min=0),  # 0: OpenSpiel's 2 N^2 only; else a game stops here and is scored
        "policy_sampling": Bool(),
        "rollout_impl": Str(
            choices=("numpy", "fast")
        ),  # fast = pglab.go.models.rollout_compiled (compiled p_pi playouts)
        "elo": ELO,
    }
)


def entrant_names(section: dict) -> list[str]:
    """The tournament's entrants in a fixed order (the names used in featured.pairs and the metrics)."""
    from pglab.go.play.tournament import mcts_name

    return (
        list(section["policies"])
        + [mcts_name(lam) for lam in section["lambdas"]]
        + [f"gnugo_l{level}" for level in sorted(section["gnugo_levels"])]
    )


def _check_featured(featured: dict, names: list[str], games_per_pair: int, path: str) -> None:
    if featured["games"] < games_per_pair:
        raise ParamsError(
            f"{path}.featured.games: must be >= games_per_pair ({games_per_pair}): a featured pair "
            f"plays more games than the round robin, got {featured['games']}"
        )
    seen = set()
    for i, pair in enumerate(featured["pairs"]):
        if len(pair) != 2 or pair[0] == pair[1]:
            raise ParamsError(f"{path}.featured.pairs[{i}]: must be a pair of two entrant names, got {pair!r}")
        for j, name in enumerate(pair):
            if name not in names:
                raise ParamsError(f"{path}.featured.pairs[{i}][{j}]: must be one of {', '.join(names)}, got {name!r}")
        if frozenset(pair) in seen:
            raise ParamsError(f"{path}.featured.pairs[{i}]: {pair!r} is listed twice")
        seen.add(frozenset(pair))


def _check(value: Any, path: str) -> dict:
    if isinstance(value, dict) and "skip_pairs" in value:
        raise ParamsError(
            f"{path}.skip_pairs: removed: every pair plays (give the pairs the claims rest on more "
            "games with featured.pairs / featured.games)"
        )
    out = _FIELDS.check(value, path)
    names = entrant_names(out)
    if len(names) < 2:
        raise ParamsError(f"{path}: a tournament needs at least two entrants, got {names!r}")
    _check_featured(out["featured"], names, out["games_per_pair"], path)
    return out


GO_EVAL = Custom(_check)
"""The ``go_eval`` section: the MCTS agents and the tournament among them, the policies and GNU Go."""
