"""Fuzz the GTP engine: random, malformed and hostile input never corrupts its state.

Each seed sends ``COMMANDS_PER_SEED`` commands: legal and illegal play, genmove,
undo, boardsize, komi, clock commands, queries, wrong argument counts, bad
numbers and vertices, random bytes, control characters and (rarely) lines
longer than the engine's limit, most with a command id. After EVERY command the
engine must equal a reference built from the commands it accepted only:

* board size, komi, clock, the moves (colour, action), history length and the
  colour to move (the opposite of the last move's colour);
* the board of an independent model that places stones of any colour in any
  order (captures; occupied points and suicide refused);
* pyspiel, as referee, replays the engine's realised actions from the empty
  board: every one must be legal, the game must not be over, and the board and
  the player to move must be the reference's.

A refused command must leave everything exactly as it was. One more test runs
``pglab go gtp`` as a subprocess and feeds it binary junk and a 10 MB line.
"""

from __future__ import annotations

import io
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import pglab.go
from pglab.go.play.agents import RandomAgent
from pglab.go.play.gtp_engine import MAX_LINE_BYTES, Clock, GtpEngine
from pglab.go.rules.board import BLACK, GTP_COLUMNS, WHITE, board_from_state, make_game, state_from_moves

SEEDS = tuple(range(8))
COMMANDS_PER_SEED = 1000
BAD_TOKENS = ("nan", "inf", "-inf", "1e309", "1_000", "0x1f", "--1", "i5", "\u00fc", "9" * 40, "+-3", "\x00", "1e")
QUERIES = (
    "name",
    "version",
    "protocol_version",
    "showboard",
    "final_score",
    "list_commands",
    "final_status_list alive",
    "final_status_list dead",
    "final_status_list seki",
    "known_command play",
    "known_command frobnicate",
)


# ------------------------------------------------------- independent board model
def _group(board: np.ndarray, n: int, point: int) -> tuple[set[int], bool]:
    """The string through ``point`` and whether it has a liberty (flood fill)."""
    color, stones, todo, free = board[point], {point}, [point], False
    while todo:
        row, col = divmod(todo.pop(), n)
        for r, c in ((row + 1, col), (row - 1, col), (row, col + 1), (row, col - 1)):
            if 0 <= r < n and 0 <= c < n:
                q = r * n + c
                if board[q] == 0:
                    free = True
                elif board[q] == color and q not in stones:
                    stones.add(q)
                    todo.append(q)
    return stones, free


def place(board: np.ndarray, n: int, color: int, action: int) -> np.ndarray | None:
    """The board after ``color`` plays ``action`` (pass: unchanged), or None if occupied or suicide."""
    if action == n * n:
        return board
    if board[action] != 0:
        return None
    new = board.copy()
    new[action] = color
    row, col = divmod(action, n)
    for r, c in ((row + 1, col), (row - 1, col), (row, col + 1), (row, col - 1)):
        if 0 <= r < n and 0 <= c < n and new[r * n + c] == -color:
            stones, free = _group(new, n, r * n + c)
            if not free:
                new[list(stones)] = 0
    return new if _group(new, n, action)[1] else None


class Reference:
    """What the engine must hold: replayed from the accepted state-changing commands only."""

    def __init__(self, board_size: int, komi: float):
        self.komi, self.clock, self.time_left = komi, None, {}
        self.new_board(board_size)

    def new_board(self, board_size: int) -> None:
        self.size, self.moves, self.boards = board_size, [], [np.zeros(board_size * board_size, np.int8)]

    @property
    def to_play(self) -> int:
        return -self.moves[-1][0] if self.moves else BLACK

    def play(self, color: int, action: int) -> None:
        board = place(self.boards[-1], self.size, color, action)
        assert board is not None, f"the engine accepted an occupied point or a suicide: {color} {action}"
        assert action == self.size**2 or not self.repeats(board), "the engine accepted a repeated board"
        self.moves.append((color, action))
        self.boards.append(board)

    def repeats(self, board: np.ndarray) -> bool:
        """Whether ``board`` was on the board before in this game (ko and positional superko)."""
        return any(np.array_equal(board, earlier) for earlier in self.boards)

    def undo(self) -> None:
        self.moves.pop()
        self.boards.pop()


def check(engine: GtpEngine, ref: Reference) -> None:
    """The engine's state equals the reference's, and pyspiel accepts the engine's realised game."""
    position = engine.position
    assert (position.board_size, position.komi, engine.clock, engine.time_left) == (
        ref.size,
        ref.komi,
        ref.clock,
        ref.time_left,
    )
    assert list(position.moves) == ref.moves and position.to_play == ref.to_play
    state = state_from_moves(make_game(ref.size, ref.komi), position.actions)  # raises on an illegal action
    assert not state.is_terminal()
    assert (BLACK if state.current_player() == 0 else WHITE) == ref.to_play
    assert np.array_equal(board_from_state(state, ref.size).reshape(-1), ref.boards[-1])
    assert np.array_equal(position.board().reshape(-1), ref.boards[-1])


# ------------------------------------------------------------- command generator
def _vertex(action: int, n: int, rng: np.random.Generator) -> str:
    if action == n * n:
        return rng.choice(["pass", "PASS", "Pass"])
    row, col = divmod(action, n)
    text = f"{GTP_COLUMNS[col]}{row + 1}"
    return text.lower() if rng.random() < 0.5 else text


def _color(rng: np.random.Generator) -> tuple[str, int]:
    word = str(rng.choice(["b", "w", "black", "white", "B", "W", "Black", "WHITE"]))
    return word, BLACK if word.lower().startswith("b") else WHITE


def _junk(rng: np.random.Generator) -> bytes:
    """Bytes that are no command: random bytes, control characters, non-ASCII, bad names."""
    kind = rng.integers(4)
    if kind == 0:
        return bytes(rng.integers(0, 256, size=int(rng.integers(1, 300)), dtype=np.uint8)).replace(b"\n", b"")
    if kind == 1:
        return bytes(rng.choice([0, 1, 7, 8, 13, 27, 127, 0x80, 0x9B, 0xFF], size=int(rng.integers(1, 20))))
    if kind == 2:
        return "\u00e9\u4e2d\U0001f600 play".encode() + b"\xc3\x28"
    return rng.choice([b"plays b c3", b"genmov b", b"%komi 5", b"boardsize\x00", b"undo_all", b"=", b"?"])


def _malformed(rng: np.random.Generator, n: int) -> str:
    """A known command with a wrong argument count or an argument no command accepts."""
    color, _ = _color(rng)
    good = {
        "play": [color, "c3"],
        "genmove": [color],
        "boardsize": ["5"],
        "komi": ["6.5"],
        "undo": [],
        "clear_board": [],
        "time_settings": ["60", "5", "1"],
        "time_left": [color, "30", "0"],
        "final_status_list": ["dead"],
        "kgs-genmove_cleanup": [color],
        "quit": [],
        "showboard": [],
    }
    name = str(rng.choice(list(good)))
    args = list(good[name])
    if args and rng.random() < 0.6:
        args[int(rng.integers(len(args)))] = str(rng.choice(BAD_TOKENS))
    elif args and rng.random() < 0.5:
        args.pop(int(rng.integers(len(args))))
    else:
        args.append(str(rng.choice(["extra", "1", "b", "pass"])))
    return " ".join([name, *args])


def make_command(rng: np.random.Generator, ref: Reference) -> tuple[str | bytes, tuple | None, bool]:
    """(line, effect if accepted, must be refused). Effects: ("play", color, action), ("genmove", color),
    ("undo",), ("boardsize", n), ("clear",), ("komi", k), ("clock", Clock), ("time_left", color, (t, s))."""
    n = ref.size
    roll = rng.random()
    color_word, color = _color(rng)
    if roll < 0.36:
        empty = np.flatnonzero(ref.boards[-1] == 0)
        pick = rng.random()
        if pick < 0.65 and len(empty):
            action = int(rng.choice(empty))
        elif pick < 0.9:
            action = int(rng.integers(n * n))
        else:
            action = n * n
        return f"play {color_word} {_vertex(action, n, rng)}", ("play", color, action), False
    if roll < 0.46:
        return f"genmove {color_word}", ("genmove", color), False
    if roll < 0.48:
        return f"kgs-genmove_cleanup {color_word}", ("genmove", color), False
    if roll < 0.49:
        return f"reg_genmove {color_word}", None, False
    if roll < 0.57:
        return "undo", ("undo",), False
    if roll < 0.60:
        size = int(rng.choice([2, 3, 4, 5, 5, 6, 7, 9, 9, 13, 19, 0, 1, 20, 25, -3]))
        return f"boardsize {size}", ("boardsize", size), False
    if roll < 0.62:
        return "clear_board", ("clear",), False
    if roll < 0.67:
        komi = float(rng.choice([0.5, 6.5, 7.5, -3.0, 0.0, 20.5, 100.0, 1e6, 2.25]))
        return f"komi {komi:g}", ("komi", komi), False
    if roll < 0.69:
        clock = Clock(float(rng.integers(0, 600)), float(rng.integers(0, 60)), int(rng.integers(0, 25)))
        return (
            f"time_settings {clock.main_time:g} {clock.byo_yomi_time:g} {clock.byo_yomi_stones}",
            ("clock", clock),
            False,
        )
    if roll < 0.71:
        left = (float(rng.integers(0, 300)), int(rng.integers(0, 10)))
        return f"time_left {color_word} {left[0]:g} {left[1]}", ("time_left", color, left), False
    if roll < 0.78:
        return str(rng.choice(QUERIES)), None, False
    if roll < 0.88:
        return _malformed(rng, n), None, True
    if roll < 0.995:
        return _junk(rng), None, True
    return b"play b " + b"c3" * int(rng.integers(MAX_LINE_BYTES // 2, 400_000)), None, True


# ------------------------------------------------------------------- the drive
def _answer(engine: GtpEngine, line: str | bytes) -> str | None:
    """One line through ``handle``; a line longer than the limit goes through ``serve`` (which cuts it)."""
    if len(line) <= MAX_LINE_BYTES:
        return engine.handle(line)
    out = io.StringIO()
    engine.serve(io.BytesIO(line + b"\n"), out)
    return out.getvalue() or None


def _apply(ref: Reference, effect: tuple, answer: str, cmd_id: str) -> None:
    """Replay an accepted command on the reference (checking what acceptance implies)."""
    kind = effect[0]
    if kind == "play":
        ref.play(effect[1], effect[2])
    elif kind == "genmove":
        vertex = answer[len(cmd_id) + 2 : -2]
        if vertex.lower() == "pass":
            action = ref.size * ref.size
        else:
            action = (int(vertex[1:]) - 1) * ref.size + GTP_COLUMNS.index(vertex[0])
        ref.play(effect[1], action)
    elif kind == "undo":
        ref.undo()
    elif kind == "boardsize":
        assert 2 <= effect[1] <= 19 and abs(ref.komi) <= effect[1] ** 2
        ref.new_board(effect[1])
    elif kind == "clear":
        ref.new_board(ref.size)
    elif kind == "komi":
        assert np.isfinite(effect[1]) and abs(effect[1]) <= ref.size**2
        ref.komi = effect[1]
    elif kind == "clock":
        ref.clock = effect[1]
    elif kind == "time_left":
        ref.time_left = {**ref.time_left, effect[1]: effect[2]}


def check_refused_play(engine: GtpEngine, ref: Reference, color: int, action: int, answer: str) -> None:
    """A well-formed ``play`` is refused only for a reason the reference confirms.

    Occupied points and suicide are illegal; any other refused move must
    repeat an earlier board (simple ko is the immediate repetition, positional
    superko any other) or meet OpenSpiel's limit of 2 N^2 realised actions.
    """
    reason = answer.split(" ", 1)[1]
    board = place(ref.boards[-1], ref.size, color, action)
    if "limit" in reason:
        assert len(engine.position.actions) + 2 >= engine.position.max_actions, answer
    elif board is not None:
        assert reason.startswith("illegal move") and action < ref.size**2 and ref.repeats(board), answer


def _snapshot(engine: GtpEngine) -> tuple:
    return engine.position, engine.clock, dict(engine.time_left), engine.quit


def fuzz(seed: int, count: int) -> dict[str, int]:
    """Drive one engine with ``count`` random commands, checking it after each; returns answer counts."""
    rng = np.random.default_rng(seed)
    size = int(rng.choice([5, 7, 9]))
    engine = GtpEngine(RandomAgent(seed), board_size=size, komi=0.5)
    ref = Reference(size, 0.5)
    counts = {"accepted": 0, "refused": 0, "ignored": 0}
    for _ in range(count):
        line, effect, must_refuse = make_command(rng, ref)
        cmd_id = ""
        if rng.random() < 0.3:
            cmd_id = str(int(rng.integers(0, 10**6)))
            line = (cmd_id.encode() + b" " + line) if isinstance(line, bytes) else f"{cmd_id} {line}"
        before = _snapshot(engine)
        answer = _answer(engine, line)
        if answer is None:
            assert must_refuse, line
            counts["ignored"] += 1
            assert _snapshot(engine) == before
            continue
        assert answer.endswith("\n\n") and "\n\n" not in answer[:-2] and answer.isascii(), answer
        assert answer[0] in "=?", answer
        if cmd_id:
            assert answer[1 + len(cmd_id)] in " \n" and answer[1:].startswith(cmd_id), answer
        elif not must_refuse:  # (junk may start with digits: an id)
            assert answer[1] in " \n", answer
        if answer.startswith("?"):
            counts["refused"] += 1
            assert _snapshot(engine) == before, (line, answer)
            if effect is not None and effect[0] == "play":
                check_refused_play(engine, ref, effect[1], effect[2], answer)
        else:
            assert not must_refuse, (line, answer)
            counts["accepted"] += 1
            if effect is None:
                assert _snapshot(engine) == before, line
            else:
                _apply(ref, effect, answer, cmd_id)
        check(engine, ref)
        assert not engine.quit
    return counts


@pytest.mark.parametrize("seed", SEEDS)
def test_fuzzed_engine_state_equals_the_reference_replay(seed):
    counts = fuzz(seed, COMMANDS_PER_SEED)
    assert sum(counts.values()) == COMMANDS_PER_SEED
    assert counts["accepted"] > COMMANDS_PER_SEED // 3 and counts["refused"] > COMMANDS_PER_SEED // 10, counts


def test_independent_board_model():
    n = 3
    board = np.zeros(9, np.int8)
    for color, action in ((WHITE, 0), (BLACK, 1)):
        board = place(board, n, color, action)
    assert place(board, n, BLACK, 0) is None  # occupied
    board = place(board, n, BLACK, 3)  # captures A1
    assert board[0] == 0 and board[1] == board[3] == BLACK
    assert place(board, n, WHITE, 0) is None  # suicide
    assert place(board, n, BLACK, 9) is board  # pass


# --------------------------------------------------------------- end to end
@pytest.mark.slow  # the engine as a subprocess
def test_subprocess_engine_answers_after_binary_junk_and_a_huge_line():
    rng = np.random.default_rng(17)
    junk = bytes(rng.integers(0, 256, size=4096, dtype=np.uint8))
    stdin = (
        b"\x00\xff\xfe\x80 garbage\r\n"
        + junk
        + b"\n"
        + b"9 play b "
        + b"d" * 10_000_000
        + b"\n"
        + b"101 name\n102 play b c3\n103 play b d4\n104 genmove w\n105 komi 1e309\n106 komi nan\n"
        + b"107 final_score\n108 undo\n109 showboard\n110 quit\n111 name\n"
    )
    env = dict(os.environ)
    src = str(Path(pglab.go.__file__).resolve().parents[2])
    env["PYTHONPATH"] = os.pathsep.join(p for p in (src, env.get("PYTHONPATH")) if p)
    proc = subprocess.run(
        [sys.executable, "-m", "pglab.cli", "go", "gtp", "--agent", "random", "--board-size", "5", "--komi", "0.5"],
        input=stdin,
        capture_output=True,
        timeout=300,
        env=env,
    )
    assert proc.returncode == 0, proc.stderr.decode(errors="replace")
    assert b"Traceback" not in proc.stderr
    answers = proc.stdout.decode("ascii").split("\n\n")[:-1]
    by_id = {a.split()[0][1:]: a for a in answers if a[:1] in "=?" and a[1:2].isdigit()}
    assert by_id["9"] == f"?9 line too long (more than {MAX_LINE_BYTES} bytes)"
    assert by_id["101"] == "=101 pglab-random" and by_id["102"] == "=102" and by_id["103"] == "=103"
    assert by_id["104"].startswith("=104 ")
    assert by_id["105"].startswith("?105 ") and by_id["106"].startswith("?106 ")
    assert by_id["107"].startswith("=107 B+") and by_id["108"] == "=108"
    assert by_id["109"].startswith("=109\n") and "komi 0.5, white to play, 2 moves" in by_id["109"]
    assert answers[-1] == "=110" and "111" not in by_id
    assert all(a[0] in "=?" for a in answers)
