"""SGF files with sgfmill (an I/O module).

GNU Go's ``printsgf`` writes the final position as setup stones, not the moves,
so game records are written here from the move list.

SGF is plain text without a checksum, and a flipped byte often leaves a valid
game (another move, komi or result).  So the files written here carry a
private root property ``PGSHA`` (viewers ignore unknown properties): the
SHA-256 of the game as it parses back.  ``read_sgf`` recomputes it and refuses
a file whose game no longer matches (damaged, or edited by hand: deleting the
property accepts the edit); files from elsewhere, without it, are read as they are.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Iterable
from pathlib import Path

from sgfmill import sgf

from pglab.errors import UserError, corrupt, one_line
from pglab.go.rules.board import action_to_point, check_board_size, point_to_action
from pglab.go.rules.record import GameRecord
from pglab.io import atomic_write_bytes

DIGEST = "PGSHA"
"""The private root property holding the SHA-256 of the game the file parses to."""
FIX = (
    "if it was edited on purpose, delete its PGSHA[...] property; otherwise regenerate it with the stage "
    "that wrote it (dvc repro)"
)


def record_digest(record: GameRecord) -> str:
    """SHA-256 of what a game record says (size, komi, moves, result, players, info)."""
    fields = (
        record.board_size,
        float(record.komi),
        [int(move) for move in record.moves],
        record.result,
        record.black,
        record.white,
        sorted((str(key), repr(value)) for key, value in record.info.items()),
    )
    return hashlib.sha256(repr(fields).encode()).hexdigest()


def _game(record: GameRecord) -> sgf.Sgf_game:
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
    return game


def record_to_sgf(record: GameRecord) -> bytes:
    """Serialise a GameRecord (moves as B[]/W[] nodes, KM, RE, PB, PW) with its ``PGSHA`` digest.

    The digest is of the game as the text parses back (an info value such as
    the string "3" reads back as the int 3), so an intact file always matches.
    """
    game = _game(record)
    parsed = sgf_to_record(game.serialise(), name="<written>")
    game.get_root().set_raw(DIGEST, record_digest(parsed).encode())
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
    if not all(len(pair) == 2 for pair in pairs):
        return {"comment": comment}
    return {k: _parse_value(v) for k, v in pairs}


def sgf_to_record(data: bytes, name: str = "<sgf>") -> GameRecord:
    """Parse SGF bytes into a GameRecord; ValueError naming ``name`` if malformed.

    Only games from the empty board with alternating moves (Black first) are
    accepted: setup stones (AB/AW) or two moves of one color are rejected.
    """
    try:
        record, stored = _parse(data)
    except Exception as err:  # sgfmill raises ValueError mostly, but a mangled node can raise others
        reason = one_line(err) or f"unparseable ({type(err).__name__})"
        raise corrupt("SGF file", name, reason, "regenerate it, or fix its syntax") from None
    if stored is None and f"{DIGEST}[".encode() in data:  # a flip merged the property into another's value
        raise corrupt("SGF file", name, f"its {DIGEST} property is damaged", FIX)
    if stored is not None and stored != record_digest(record):
        raise corrupt("SGF file", name, "its game does not match the SHA-256 pglab wrote in it", FIX)
    return record


def _parse(data: bytes) -> tuple[GameRecord, str | None]:
    """The game in SGF bytes and the digest the file carries (None if it has none)."""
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
    moves: list[int] = []
    for i, node in enumerate(game.get_main_sequence()[1:]):
        color, point = node.get_move()
        if color is None:
            continue
        expected = "b" if len(moves) % 2 == 0 else "w"
        if color != expected:
            raise ValueError(f"node {i + 1} is a {color} move where {expected} was to play")
        moves.append(point_to_action(point, n))
    stored = root.get_raw(DIGEST).decode("ascii", "replace") if root.has_property(DIGEST) else None
    record = GameRecord(board_size=n, komi=komi, moves=moves, result=result, black=black, white=white, info=info)
    return record, stored


def write_sgf(path: str | os.PathLike, record: GameRecord) -> Path:
    """Write atomically (temp file + rename) and return the path."""
    return atomic_write_bytes(path, record_to_sgf(record))


def remove_other_sgfs(folder: str | os.PathLike, keep: Iterable[str | os.PathLike]) -> int:
    """Delete the ``*.sgf`` files in ``folder`` that are not in ``keep``; how many.

    A stage whose output folder persists between runs (its unit store lives there) would otherwise keep
    the records of games an earlier, larger schedule played: files of another run beside this one's.
    """
    kept = {Path(path).name for path in keep}
    stale = [path for path in Path(folder).glob("*.sgf") if path.name not in kept]
    for path in stale:
        path.unlink()
    return len(stale)


def read_sgf(path: str | os.PathLike) -> GameRecord:
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as err:
        raise UserError(
            f"cannot read SGF file {path}: {err.strerror or err}",
            path,
            "check the path (SGF games are under data/go/...)",
        ) from None
    return sgf_to_record(data, name=str(path))
