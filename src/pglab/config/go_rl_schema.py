"""The ``go_rl`` and ``go_value`` sections of params.yaml (lecture §9.5.2, AlphaGo phases 2 and 3).

Every key is known (a typo is an error naming it); the ``go_rl`` block is also
checked by constructing the library's ``RLConfig`` and the ``go_value`` net and
training blocks by ``ValueNet`` / ``ValueConfig``, so a combination the library
would reject fails here, before any game is played.
"""

from __future__ import annotations

from typing import Any

from pglab.config.go_schema import MIN_BOARD
from pglab.config.validate import Bool, Custom, Dict, Float, Int, List, ParamsError, Str


def _even(value: Any, path: str) -> int:
    out = Int(min=2).check(value, path)
    if out % 2:
        raise ParamsError(f"{path}: must be even (half the games with each color), got {value!r}")
    return out


EVEN = Custom(_even)


def _library(node: Dict, build):
    def check(value: Any, path: str) -> dict:
        out = node.check(value, path)
        try:
            build(out)
        except (TypeError, ValueError) as e:
            raise ParamsError(f"{path}: {e}") from None
        return out

    return Custom(check)


def _rl(out: dict) -> None:
    from pglab.go.training.rl import RLConfig

    RLConfig(**{k: v for k, v in out.items() if k != "final_eval_games"})


GO_RL = _library(
    Dict(
        {
            "iterations": Int(min=1),
            "games": EVEN,  # n games per iteration (AlphaGo: 128)
            "lr": Float(min=0.0, min_exclusive=True),
            "optimizer": Str(choices=("adam", "sgd")),
            "snapshot_every": Int(min=1),  # k (AlphaGo: 500)
            "eval_every": Int(min=1),
            "eval_games": EVEN,
            "final_eval_games": EVEN,
        }
    ),
    _rl,
)
"""The ``go_rl`` section: REINFORCE self-play of p_rho against the opponent pool."""


def _net(out: dict) -> None:
    from pglab.go.models.networks import ValueNet

    ValueNet(board_size=MIN_BOARD, **out)


def _train(out: dict) -> None:
    from pglab.go.training.value_fit import ValueConfig

    ValueConfig(**out)


GO_VALUE = Dict(
    {
        "games": Int(min=4),  # one position per game
        "u_max": Int(min=1),  # U ~ unif{1..u_max} (AlphaGo: 450 on 19x19)
        "batch": Int(min=1),  # games played at once
        "test_fraction": Float(min=0.0, max=0.5, min_exclusive=True),
        "net": _library(
            Dict(
                {
                    "filters": Int(min=1, max=512),
                    "layers": Int(min=2, max=20),
                    "first_kernel": Int(min=1, max=MIN_BOARD),
                    "hidden": Int(min=1),
                    "colour_plane": Bool(),
                    "bottleneck_relu": Bool(),
                }
            ),
            _net,
        ),
        "train": _library(
            Dict(
                {
                    "epochs": Int(min=1),
                    "batch_size": Int(min=1),
                    "lr": Float(min=0.0, min_exclusive=True),
                    "weight_decay": Float(min=0.0),
                    "symmetries": Bool(),
                    "validation_fraction": Float(min=0.0, max=0.45),
                }
            ),
            _train,
        ),
        "floor": Dict(
            {
                "positions": Int(min=2),  # held-out test positions continued
                "continuations": Int(min=2),
            }
        ),  # M games of p_rho from each (f_hat needs M >= 2)
        "curve": List(Float(min=0.0, max=1.0, min_exclusive=True), unique=True),  # shares of the training games
    }
)
"""The ``go_value`` section: AlphaGo's one-position-per-game data, the all-positions contrast, two v_theta."""
