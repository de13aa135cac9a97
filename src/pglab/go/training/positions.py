"""The position table of expert games: one row per position (an I/O module for .npz).

Arrays (n positions, P = N*N, H = history length):
    boards   int8  (n, N, N)  BLACK = 1, WHITE = -1, EMPTY = 0, before the move
    to_play  int8  (n,)       color to move
    moves    int16 (n,)       the expert's action (pass = P)
    game_id  int32 (n,)       which game (splits are by game, never by position)
    result   int8  (n,)       the game's winner (BLACK / WHITE / 0), Black's view
    history  int16 (n, H)     previous actions, most recent first (-1 = none)
    legal    bool  (n, P + 1) legal actions from OpenSpiel (ko included)
Features are computed from these (``features.encode_batch``), so the table
does not change when the planes do.
"""

from __future__ import annotations

import io
import os
from collections.abc import Iterable
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from pglab.errors import UserError, corrupt
from pglab.go.models.features_compiled import encode_batch
from pglab.go.rules.board import board_from_state, make_game, to_play
from pglab.go.rules.record import GameRecord
from pglab.io import atomic_write_bytes

HISTORY = 8


@dataclass
class PositionTable:
    board_size: int
    komi: float
    boards: np.ndarray
    to_play: np.ndarray
    moves: np.ndarray
    game_id: np.ndarray
    result: np.ndarray
    history: np.ndarray
    legal: np.ndarray

    def __len__(self) -> int:
        return int(self.moves.shape[0])

    def subset(self, index: np.ndarray) -> PositionTable:
        arrays = {
            table_field.name: getattr(self, table_field.name)[index]
            for table_field in fields(self)
            if isinstance(getattr(self, table_field.name), np.ndarray)
        }
        return PositionTable(board_size=self.board_size, komi=self.komi, **arrays)

    def features(self, bins: int = 4) -> np.ndarray:
        """uint8 (n, C, N, N) input planes (``features.encode_batch``'s, by its compiled twin: ~50x faster)."""
        return encode_batch(self.boards, self.to_play, self.history, self.legal, bins)

    def outcome(self) -> np.ndarray:
        """z in {-1, 0, +1} from the player to move's view (for value nets and RL)."""
        return (self.result * self.to_play).astype(np.int8)


def positions_from_records(
    records: Iterable[GameRecord],
    game_ids: Iterable[int] | None = None,
    history: int = HISTORY,
    skip_opening: bool = False,
) -> PositionTable:
    """Replay the games in OpenSpiel and tabulate every position before each move.

    With ``skip_opening`` the first ``info['opening_moves']`` moves of each game
    (the uniformly random moves that diversify the GNU Go self-play games) are
    played but not tabulated: they are not expert moves, and as targets they
    are noise no policy can predict (≈ 7% of the positions on 9x9).
    """
    records = list(records)
    if not records:
        raise ValueError("no games to tabulate")
    ids = list(range(len(records))) if game_ids is None else list(game_ids)
    n, komi = records[0].board_size, records[0].komi
    game = make_game(n, komi)
    p = n * n
    rows: dict[str, list] = {key: [] for key in ("boards", "to_play", "moves", "game_id", "result", "history", "legal")}
    for gid, rec in zip(ids, records):
        if rec.board_size != n:
            raise ValueError(f"game {gid} is {rec.board_size}x{rec.board_size}, expected {n}x{n}")
        state = game.new_initial_state()
        past: list[int] = []
        skip = int(rec.info.get("opening_moves", 0) or 0) if skip_opening else 0
        for i, action in enumerate(rec.moves):
            if state.is_terminal():
                break
            legal = np.asarray(state.legal_actions_mask(), dtype=bool)
            if not legal[action]:
                raise ValueError(f"game {gid}: move {i} ({action}) is illegal")
            if i < skip:
                state.apply_action(int(action))
                past.append(int(action))
                continue
            rows["boards"].append(board_from_state(state, n))
            rows["to_play"].append(to_play(state))
            rows["moves"].append(action)
            rows["game_id"].append(gid)
            rows["result"].append(rec.winner)
            recent = past[::-1][:history]
            rows["history"].append(recent + [-1] * (history - len(recent)))
            rows["legal"].append(legal[: p + 1])
            state.apply_action(int(action))
            past.append(int(action))
    dtypes = dict(
        boards=np.int8, to_play=np.int8, moves=np.int16, game_id=np.int32, result=np.int8, history=np.int16, legal=bool
    )
    arrays = {key: np.asarray(value, dtype=dtypes[key]) for key, value in rows.items()}
    return PositionTable(board_size=n, komi=float(komi), **arrays)


def split_by_game(table: PositionTable, test_fraction: float, seed: int) -> tuple[PositionTable, PositionTable]:
    """Random train/test split of whole games (positions of one game never straddle it)."""
    if not 0.0 < test_fraction < 1.0:
        raise ValueError(f"test_fraction must be in (0, 1), got {test_fraction}")
    games = np.unique(table.game_id)
    if len(games) < 2:
        raise ValueError(f"need at least 2 games to split, got {len(games)}")
    rng = np.random.default_rng(seed)
    n_test = min(len(games) - 1, max(1, int(round(test_fraction * len(games)))))
    test_games = rng.choice(games, size=n_test, replace=False)
    is_test = np.isin(table.game_id, test_games)
    return table.subset(~is_test), table.subset(is_test)


def save_table(path: str | os.PathLike, table: PositionTable) -> Path:
    """Write a compressed .npz atomically."""
    buf = io.BytesIO()
    np.savez_compressed(
        buf,
        board_size=table.board_size,
        komi=table.komi,
        **{
            table_field.name: getattr(table, table_field.name)
            for table_field in fields(table)
            if table_field.name not in ("board_size", "komi")
        },
    )
    return atomic_write_bytes(path, buf.getvalue())


TABLE_FIX = "delete it and run go_expert_data again (dvc repro go_expert_data, or python experiments/go_expert_data.py)"
"""What to do about a missing or damaged table: the stage go_expert_data writes them."""


ARRAY_DIMS = {"boards": 3, "to_play": 1, "moves": 1, "game_id": 1, "result": 1, "history": 2, "legal": 2}


def _check_table(table: PositionTable) -> str | None:
    """Why ``table``'s arrays cannot be a table ``save_table`` wrote (None if they can).

    The zip's CRC-32s already caught flipped bytes in the data; this catches
    a table of another layout (another board size, a write by other code).
    """
    size = table.board_size
    if not 2 <= size <= 25:
        return f"board size {size} is not a Go board's"
    for name, dims in ARRAY_DIMS.items():
        if getattr(table, name).ndim != dims:
            return f"{name} has {getattr(table, name).ndim} dimensions, expected {dims}"
    n = len(table)
    if any(getattr(table, name).shape[0] != n for name in ARRAY_DIMS):
        return "arrays of different lengths"
    for name, shape in {"boards": (n, size, size), "legal": (n, size * size + 1)}.items():
        if getattr(table, name).shape != shape:
            return f"{name} has shape {getattr(table, name).shape}, expected {shape} for a {size}x{size} board"
    if n and not (np.isin(table.to_play, (-1, 1)).all() and ((table.moves >= 0) & (table.moves <= size * size)).all()):
        return "colours or moves out of range"
    return None


def load_table(path: str | os.PathLike) -> PositionTable:
    """Read a table written by ``save_table``; UserError naming the file if missing or corrupt.

    ``np.load`` reads the compressed zip members through ``zipfile``, whose
    CRC-32 check catches a bit flip in any array's data; a truncated file
    loses its central directory (BadZipFile).  Every exception of the read is
    the file's fault, never a result: a damaged table is never half-read.
    """
    path = Path(path)
    if not path.is_file():
        raise UserError(f"position table {path} does not exist", path, TABLE_FIX.removeprefix("delete it and "))
    try:
        with np.load(path, allow_pickle=False) as data:
            kwargs = {table_field.name: data[table_field.name] for table_field in fields(PositionTable)}
        kwargs["board_size"] = int(kwargs["board_size"])
        kwargs["komi"] = float(kwargs["komi"])
    except Exception as err:  # BadZipFile, zlib.error, KeyError, ValueError, EOFError, OSError...
        name = type(err).__name__ if type(err).__name__ != "error" else f"{type(err).__module__}.error"  # zlib.error
        raise corrupt("position table", path, f"{name}: {err}", TABLE_FIX) from None
    table = PositionTable(**kwargs)
    why = _check_table(table)
    if why is not None:
        raise corrupt("position table", path, why, TABLE_FIX)
    return table
