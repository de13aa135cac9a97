"""The ``go_expert_data``, ``go_rollout`` and ``go_sl`` sections of params.yaml (lecture §9.5.2, AlphaGo phase 1).

Every key is known (a typo is an error naming it), and the ``go_sl.sl`` block
and the ``go_rollout`` section are also checked by constructing the library's own ``SLConfig`` /
``RolloutConfig`` and a ``PolicyNet`` on the smallest board allowed, so a
combination the library would reject fails here, before any game is played.
"""

from __future__ import annotations

from typing import Any

from pglab.config.validate import Bool, Custom, Dict, Float, Int, List, ParamsError

MIN_BOARD, MAX_BOARD = 5, 19
"""GNU Go plays 5x5 .. 19x19 here; smaller boards leave the SL net's 5x5 first kernel no room."""


def _check_opening(value: Any, path: str) -> list[int]:
    out = List(Int(min=0, max=20), min_len=2).check(value, path)
    if len(out) != 2 or out[0] > out[1]:
        raise ParamsError(f"{path}: must be [lo, hi] with 0 <= lo <= hi <= 20, got {value!r}")
    return out


EXPERT_DATA = Dict(
    {
        "n_games": Int(min=2),
        "level": Int(min=0, max=10),
        "board_size": Int(min=MIN_BOARD, max=MAX_BOARD),
        "komi": Float(min=-50.0, max=50.0),
        "opening_moves": Custom(_check_opening),
        "opening_in_tables": Bool(),  # tabulate the random opening moves as if they were expert moves
        "test_fraction": Float(min=0.0, max=0.5, min_exclusive=True),
    },
    optional=frozenset({"opening_in_tables"}),  # opening_in_tables absent: true (earlier runs' tables)
)


def _library_check(node: Dict, build: str):
    """A Dict node whose result must also be accepted by the library's config class."""

    def check(value: Any, path: str) -> dict:
        out = node.check(value, path)
        try:
            if build == "sl":
                from pglab.go.models.networks import PolicyNet
                from pglab.go.training.sl import SLConfig

                SLConfig(**out)
                PolicyNet(
                    board_size=MIN_BOARD, filters=out["filters"], layers=out["layers"], first_kernel=out["first_kernel"]
                )
            else:
                from pglab.go.models.rollout_numpy import RolloutConfig

                RolloutConfig(**out)
        except (TypeError, ValueError) as e:
            raise ParamsError(f"{path}: {e}") from None
        return out

    return Custom(check)


SL = _library_check(
    Dict(
        {
            "filters": Int(min=1, max=512),
            "layers": Int(min=2, max=20),
            "first_kernel": Int(min=1, max=MIN_BOARD),
            "epochs": Int(min=1),
            "batch_size": Int(min=1),
            "lr": Float(min=0.0, min_exclusive=True),
            "weight_decay": Float(min=0.0),
            "symmetries": Bool(),
            "max_seconds": Float(min=0.0, min_exclusive=True),
        }
    ),
    "sl",
)

ROLLOUT = _library_check(
    Dict(
        {
            "epochs": Int(min=1),
            "batch_size": Int(min=1),
            "lr": Float(min=0.0, min_exclusive=True),
            "l2": Float(min=0.0),
            "tactical": Bool(),
        }
    ),
    "rollout",
)
"""p_pi's training: the whole ``go_rollout`` section (a flat ``RolloutConfig`` without the seed)."""

EVALUATION = Dict(
    {
        "games": Int(min=0),  # per policy vs GNU Go, colors alternating; 0 skips the games
        "level": Int(min=0, max=10),
        "timing_states": Int(min=1),
        "compiled_rollout": Bool(),  # p_pi agent and playout timings on the numba board (first use compiles)
    },
    optional=frozenset({"compiled_rollout"}),  # absent: true
)


GO_EXPERT_DATA = EXPERT_DATA
"""The ``go_expert_data`` section: GNU Go self-play games."""

GO_ROLLOUT = ROLLOUT
"""The ``go_rollout`` section: the fast rollout policy p_pi on the expert tables."""

GO_SL = Dict({"sl": SL, "evaluation": EVALUATION})
"""The ``go_sl`` section: p_sigma's training and the phase-1 measurements of p_sigma beside go_rollout's p_pi."""
