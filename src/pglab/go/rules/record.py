"""The record of one game, shared by the SGF writer, the match referee and the
expert-data generator."""

from __future__ import annotations

from dataclasses import dataclass, field

from pglab.go.rules.board import BLACK, EMPTY, WHITE, parse_result


@dataclass
class GameRecord:
    """A game from the empty board; Black moves first and colors alternate.

    Attributes:
        board_size: N.
        komi: points given to White.
        moves: actions (row * N + col, pass = N * N), one per turn.
        result: 'B+3.5', 'W+R', '0' (jigo) or '' (unknown / unfinished).
        black, white: player names.
        info: free-form facts (seed, level, end reason, illegal move ...).
    """

    board_size: int
    komi: float
    moves: list[int] = field(default_factory=list)
    result: str = ""
    black: str = "black"
    white: str = "white"
    info: dict = field(default_factory=dict)

    @property
    def winner(self) -> int:
        """BLACK, WHITE, or EMPTY for a jigo or an unknown result."""
        if not self.result:
            return EMPTY
        return parse_result(self.result)[0]

    def color_of_move(self, i: int) -> int:
        return BLACK if i % 2 == 0 else WHITE
