"""SGF files with sgfmill (an I/O module).

GNU Go's ``printsgf`` writes the final position as setup stones, not the moves,
so game records are written here from the move list.
"""
from __future__ import annotations

import os
from pathlib import Path

from sgfmill import sgf

from pglab.io import atomic_write_bytes
from .board import action_to_point, check_board_size, point_to_action
from .record import GameRecord


def record_to_sgf(record: GameRecord) -> bytes:
    """Serialise a GameRecord (moves as B[]/W[] nodes, KM, RE, PB, PW)."""
    n = check_board_size(record.board_size)
    game = sgf.Sgf_game(size=n)
    root = game.get_root()
    root.set("KM", float(record.komi))
    root.set("RU", "Chinese")
    root.set("PB", record.black)
    root.set("PW", record.white)
    if record.result:
        root.set("RE", record.result)
    if record.info:
        root.set("GC", "; ".join(f"{k}={v}" for k, v in sorted(record.info.items())))
    for i, action in enumerate(record.moves):
        node = game.extend_main_sequence()
        node.set_move("b" if i % 2 == 0 else "w", action_to_point(int(action), n))
    return game.serialise()


def _parse_value(text: str):
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    return None if text == "None" else text


def _parse_info(comment: str) -> dict:
    """GC[k=v; k=v] as written by ``record_to_sgf`` -> dict (other comments: {'comment': text})."""
    pairs = [item.split("=", 1) for item in comment.split("; ")]
    if not all(len(p) == 2 for p in pairs):
        return {"comment": comment}
    return {k: _parse_value(v) for k, v in pairs}


def sgf_to_record(data: bytes, name: str = "<sgf>") -> GameRecord:
    """Parse SGF bytes into a GameRecord; ValueError naming ``name`` if malformed.

    Only games from the empty board with alternating moves (Black first) are
    accepted: setup stones (AB/AW) or two moves of one color are rejected.
    """
    try:
        game = sgf.Sgf_game.from_bytes(data)
        n = game.get_size()
        root = game.get_root()
        komi = float(game.get_komi())
        result = root.get("RE") if root.has_property("RE") else ""
        black = root.get("PB") if root.has_property("PB") else "black"
        white = root.get("PW") if root.has_property("PW") else "white"
        info = _parse_info(root.get("GC")) if root.has_property("GC") else {}
        if root.has_setup_stones():
            raise ValueError("setup stones (AB/AW/AE) are not supported")
        moves = []
        for i, node in enumerate(game.get_main_sequence()[1:]):
            color, point = node.get_move()
            if color is None:
                continue
            expected = "b" if len(moves) % 2 == 0 else "w"
            if color != expected:
                raise ValueError(f"node {i + 1} is a {color} move where {expected} was to play")
            moves.append(point_to_action(point, n))
    except ValueError as err:
        raise ValueError(f"corrupt SGF file {name}: {err}") from err
    return GameRecord(board_size=n, komi=komi, moves=moves, result=result, black=black, white=white, info=info)


def write_sgf(path: str | os.PathLike, record: GameRecord) -> Path:
    """Write atomically (temp file + rename) and return the path."""
    return atomic_write_bytes(path, record_to_sgf(record))


def read_sgf(path: str | os.PathLike) -> GameRecord:
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as err:
        raise ValueError(f"cannot read SGF file {path}: {err}") from err
    return sgf_to_record(data, name=str(path))
