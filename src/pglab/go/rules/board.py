"""Go rules and coordinates: OpenSpiel's Go (pyspiel, C++) plus numpy boards.

Conventions (shared by every module of ``pglab.go``):
    * action = row * N + col, row 0 = GTP row 1 (the bottom), col 0 = GTP 'A';
      the pass action is N * N (OpenSpiel's numbering).
    * a numpy board is int8 (N, N) indexed [row, col] with BLACK = 1,
      WHITE = -1, EMPTY = 0; sgfmill's (row, col) points use the same axes.
    * ``to_play`` is BLACK or WHITE; pyspiel player 0 is Black.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import pyspiel
from scipy import ndimage

BLACK, WHITE, EMPTY = 1, -1, 0
GTP_COLUMNS = "ABCDEFGHJKLMNOPQRST"  # GTP skips the letter I
MAX_BOARD_SIZE = 19
_FOUR = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], dtype=bool)


def check_board_size(board_size: int) -> int:
    if not isinstance(board_size, (int, np.integer)) or not 2 <= board_size <= MAX_BOARD_SIZE:
        raise ValueError(f"board_size must be an integer in [2, {MAX_BOARD_SIZE}], got {board_size!r}")
    return int(board_size)


def make_game(board_size: int = 9, komi: float = 7.5) -> pyspiel.Game:
    """OpenSpiel's Go with area (Tromp-Taylor) scoring; max length 2 * N * N."""
    check_board_size(board_size)
    komi = float(komi)
    if not np.isfinite(komi) or abs(komi) > board_size * board_size:
        raise ValueError(f"komi must be finite and at most N*N in size, got {komi}")
    return pyspiel.load_game("go", {"board_size": int(board_size), "komi": komi})


def game_board_size(game: pyspiel.Game) -> int:
    return int(game.get_parameters()["board_size"])


def game_komi(game: pyspiel.Game) -> float:
    return float(game.get_parameters()["komi"])


def pass_action(board_size: int) -> int:
    return board_size * board_size


def color_of_player(player: int) -> int:
    """pyspiel player id (0 = Black, 1 = White) -> BLACK / WHITE."""
    if player not in (0, 1):
        raise ValueError(f"no color for pyspiel player {player} (terminal state?)")
    return BLACK if player == 0 else WHITE


def to_play(state: pyspiel.State) -> int:
    return color_of_player(state.current_player())


def board_from_state(state: pyspiel.State, board_size: int | None = None) -> np.ndarray:
    """The stones of a pyspiel Go state as an int8 (N, N) board (BLACK=1, WHITE=-1)."""
    if board_size is None:
        board_size = game_board_size(state.get_game())
    planes = np.asarray(state.observation_tensor(0), dtype=np.float32)
    planes = planes.reshape(-1, board_size, board_size)
    return (planes[0] - planes[1]).astype(np.int8)


def state_from_moves(game: pyspiel.Game, moves: Iterable[int]) -> pyspiel.State:
    """Replay actions (Black first, colors alternate) from the empty board."""
    state = game.new_initial_state()
    for i, action in enumerate(moves):
        if state.is_terminal():
            raise ValueError(f"move {i} ({action}) is played after the game ended")
        if action not in state.legal_actions():
            n = game_board_size(game)
            raise ValueError(f"move {i} ({action_to_gtp(action, n)}) is illegal in this position")
        state.apply_action(int(action))
    return state


# ----------------------------------------------------------------- coordinates
def _check_action(action: int, board_size: int) -> int:
    if not 0 <= action <= board_size * board_size:
        raise ValueError(f"action {action} is out of range for a {board_size}x{board_size} board")
    return int(action)


def action_to_point(action: int, board_size: int) -> tuple[int, int] | None:
    """Action -> sgfmill point (row, col), or None for pass."""
    _check_action(action, board_size)
    if action == board_size * board_size:
        return None
    return divmod(int(action), board_size)


def point_to_action(point: tuple[int, int] | None, board_size: int) -> int:
    if point is None:
        return board_size * board_size
    row, col = point
    if not (0 <= row < board_size and 0 <= col < board_size):
        raise ValueError(f"point {point} is off a {board_size}x{board_size} board")
    return row * board_size + col


def action_to_gtp(action: int, board_size: int) -> str:
    """Action -> GTP vertex, e.g. 0 -> 'A1', N*N -> 'pass'."""
    point = action_to_point(action, board_size)
    if point is None:
        return "pass"
    row, col = point
    return f"{GTP_COLUMNS[col]}{row + 1}"


def gtp_to_action(vertex: str, board_size: int) -> int:
    """GTP vertex ('D4', 'd4', 'pass') -> action; ValueError if malformed or off-board."""
    v = vertex.strip().upper()
    if v == "PASS":
        return board_size * board_size
    if len(v) < 2 or v[0] not in GTP_COLUMNS[:board_size] or not v[1:].isdigit():
        raise ValueError(f"invalid GTP vertex {vertex!r} for a {board_size}x{board_size} board")
    col, row = GTP_COLUMNS.index(v[0]), int(v[1:]) - 1
    if not 0 <= row < board_size:
        raise ValueError(f"invalid GTP vertex {vertex!r} for a {board_size}x{board_size} board")
    return row * board_size + col


def parse_color(color: str) -> int:
    name = color.strip().lower()
    if name in ("b", "black"):
        return BLACK
    if name in ("w", "white"):
        return WHITE
    raise ValueError(f"invalid color {color!r}: expected b, w, black or white")


def color_to_gtp(color: int) -> str:
    if color not in (BLACK, WHITE):
        raise ValueError(f"invalid color {color!r}: expected BLACK (1) or WHITE (-1)")
    return "b" if color == BLACK else "w"


# ---------------------------------------------------------------- ASCII boards
def board_from_ascii(text: str) -> np.ndarray:
    """Parse rows of 'X' (Black), 'O' (White) and '.'/'+' (empty), top row first.

    Spaces are ignored, so both ``"X.O"`` and ``"X . O"`` work. The first line
    is the highest GTP row, as a board is drawn.
    """
    rows = [line.replace(" ", "") for line in text.strip().splitlines() if line.strip()]
    n = len(rows)
    check_board_size(n)
    board = np.zeros((n, n), dtype=np.int8)
    values = {"X": BLACK, "O": WHITE, ".": EMPTY, "+": EMPTY}
    for i, line in enumerate(rows):
        if len(line) != n:
            raise ValueError(f"ASCII board row {i} has {len(line)} points, expected {n}")
        for col, char in enumerate(line.upper()):
            if char not in values:
                raise ValueError(f"invalid character {char!r} in ASCII board row {i}")
            board[n - 1 - i, col] = values[char]
    return board


def board_to_ascii(board: np.ndarray) -> str:
    symbols = {BLACK: "X", WHITE: "O", EMPTY: "."}
    return "\n".join("".join(symbols[int(v)] for v in row) for row in board[::-1])


# -------------------------------------------------------------------- scoring
def area_ownership(board: np.ndarray) -> np.ndarray:
    """Tromp-Taylor owner of every point, int8 (N, N): BLACK, WHITE or EMPTY (0: a region touching both).

    A stone is owned by its color; an empty region by the one color it
    touches. The final owners are KataGo's ownership targets (Wu 2019), 81 per
    position on 9 x 9 where the outcome z is one; their sum is the area score.
    """
    board = np.asarray(board)
    owner = np.where(board == EMPTY, EMPTY, board).astype(np.int8)
    regions, n_regions = ndimage.label(board == EMPTY, structure=_FOUR)
    if n_regions:
        near_black = ndimage.binary_dilation(board == BLACK, structure=_FOUR)
        near_white = ndimage.binary_dilation(board == WHITE, structure=_FOUR)
        idx = np.arange(1, n_regions + 1)
        touches_b = ndimage.maximum(near_black, regions, idx).astype(bool)
        touches_w = ndimage.maximum(near_white, regions, idx).astype(bool)
        # region_owner[r] for label r (0 = stones, already set)
        region_owner = np.zeros(n_regions + 1, dtype=np.int8)
        region_owner[1:][touches_b & ~touches_w] = BLACK
        region_owner[1:][touches_w & ~touches_b] = WHITE
        owner = np.where(regions > 0, region_owner[regions], owner).astype(np.int8)
    return owner


def area_score(board: np.ndarray, komi: float) -> float:
    """Tromp-Taylor area score, Black minus White minus komi, of the board as it stands.

    Stones count for their color; an empty region counts for a color if it
    touches only that color (``area_ownership``). Remove dead stones first to score a finished game
    as GNU Go's ``final_score`` does.
    """
    return float(np.sum(area_ownership(board), dtype=np.int64)) - float(komi)


def result_string(score: float) -> str:
    """SGF/GTP result from Black's margin: 'B+3.5', 'W+0.5' or '0' (jigo)."""
    if score > 0:
        return f"B+{score:g}"
    if score < 0:
        return f"W+{-score:g}"
    return "0"


def parse_result(result: str) -> tuple[int, float | None]:
    """'B+3.5' -> (BLACK, 3.5), 'W+R' -> (WHITE, None), '0' -> (EMPTY, 0.0)."""
    r = result.strip().upper()
    if r in ("0", "DRAW", "JIGO", "B+0", "W+0"):
        return EMPTY, 0.0
    if len(r) >= 3 and r[0] in "BW" and r[1] == "+":
        winner = BLACK if r[0] == "B" else WHITE
        margin = r[2:]
        if margin in ("R", "RESIGN", "T", "TIME", "F", "FORFEIT"):
            return winner, None
        try:
            return winner, float(margin)
        except ValueError:
            pass
    raise ValueError(f"invalid game result {result!r}: expected e.g. 'B+3.5', 'W+R' or '0'")
