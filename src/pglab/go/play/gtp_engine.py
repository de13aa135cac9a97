"""Serve any agent as a GTP engine on stdin/stdout (``pglab go gtp``).

GNU Go, GoGui, Sabaki or KGS's kgsGtp can play it. It speaks GTP 2
(https://www.lysator.liu.se/~gunnar/gtp/gtp2-spec-draft2/gtp2-spec.html):

* input: any bytes. Control characters other than tab are dropped, ``#``
  starts a comment, blank lines get no answer, a line longer than
  ``MAX_LINE_BYTES`` is read to its end and refused; a leading integer is the
  command id, echoed as ``=id`` / ``?id``. Every answer is ASCII.
* state: board size, komi, the moves (``gtp_state.Position``) and the clock
  settings. A command validates everything first and changes the state only
  when it succeeds, so a refused command (``? reason``) leaves the engine
  exactly as it was, and an unexpected error in one command is answered with
  ``? internal error`` (traceback on stderr) and the engine keeps serving.

Commands (``list_commands``):
    protocol_version, name, version, known_command, list_commands, quit
    boardsize N      2..19 and a size the agent's networks were built for,
                     else ``? unacceptable size``; clears the board
    clear_board, komi K (finite, |K| <= N*N)
    play C V         any colour, any order: consecutive moves of one colour
                     are accepted, the colour to move is then the other one;
                     passes never end the game. Illegal: occupied, suicide,
                     ko, a repeated board (positional superko), or past
                     OpenSpiel's 2 N^2 actions (``gtp_state`` says why)
    genmove C        the agent's move for C, played (a move that would repeat
                     a board is replaced by a pass); reg_genmove C: not played
    kgs-genmove_cleanup C
                     genmove that does not pass while a capture is legal (the
                     engine has no dead-stone estimate: capturing is how it
                     removes stones the opponent leaves on the board)
    undo             back to the position before the last move
    showboard, final_score (Tromp-Taylor area of the board as it stands:
                     every stone counts as alive), final_status_list alive |
                     dead | seki (all stones alive, none dead, none in seki,
                     consistent with final_score)
    time_settings M B S, time_left C T S
                     stored; the search uses them (a per-move time cap) only
                     if the engine runs with ``--use-time``, so by default a
                     game does not depend on the machine's speed.

Start: ``pglab go gtp`` checks its flags, params and checkpoint paths at once
(a bad one is one line on stderr, exit 2), then builds the agent (torch, the
checkpoints, the compiled playouts: seconds) in a background thread
(:class:`AgentLoader`) while it already answers. The commands that do not
touch the agent or the board (protocol_version, name, version, known_command,
list_commands, quit, time_settings, time_left) are answered at once; every
other command waits for the agent. A failure of the build is one line on
stderr and ``? the agent could not be built: ...`` for each command that needs
the agent, never a hang.
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import threading
import traceback
import zipfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO

import numpy as np
from scipy import ndimage

from pglab.go.play.agents import AGENT_KINDS, Agent, make_agent
from pglab.go.play.gtp_state import Position
from pglab.go.rules.board import (
    BLACK,
    GTP_COLUMNS,
    MAX_BOARD_SIZE,
    WHITE,
    action_to_gtp,
    area_score,
    board_from_state,
    result_string,
)

MAX_LINE_BYTES = 65536
"""longest command line accepted (GTP commands are a few dozen bytes)"""
MAX_MESSAGE = 200
"""error messages are cut to this many characters (they may quote the input)"""

_CONTROL = re.compile("[\x00-\x08\x0a-\x1f\x7f-\x9f]")  # every control character but HT
_ID = re.compile("[0-9]+")
_INT = re.compile("[+-]?[0-9]{1,12}")
_FLOAT = re.compile(r"[+-]?([0-9]{1,30}\.?[0-9]{0,30}|\.[0-9]{1,30})([eE][+-]?[0-9]{1,5})?")
_VERTEX = re.compile("([A-HJ-Z])([0-9]{1,2})")
_COLORS = {"b": BLACK, "black": BLACK, "w": WHITE, "white": WHITE}
_FOUR = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], dtype=bool)


# ----------------------------------------------------------------- parsing
def clean_line(line: str | bytes) -> str:
    """GTP 2's preprocessing: drop control characters but HT, cut the comment, HT -> space, strip."""
    if isinstance(line, bytes):
        line = line.decode("utf-8", errors="replace")
    line = _CONTROL.sub("", line).split("#", 1)[0]
    return line.replace("\t", " ").strip(" ")


def split_words(line: str) -> tuple[str, list[str]]:
    """(command id or '', words) of a cleaned line; only spaces separate words."""
    words = [word for word in line.split(" ") if word]
    if words and _ID.fullmatch(words[0]):
        return words[0], words[1:]
    return "", words


def parse_color(word: str) -> int:
    color = _COLORS.get(word.lower())
    if color is None:
        raise ValueError(f"syntax error: invalid color {word[:20]!r}")
    return color


def parse_vertex(word: str, board_size: int) -> int:
    """'D4' / 'd4' / 'pass' -> action (row * N + col, pass = N*N); GTP skips the letter I."""
    if word.lower() == "pass":
        return board_size * board_size
    match = _VERTEX.fullmatch(word.upper())
    if match is None:
        raise ValueError(f"syntax error: invalid vertex {word[:20]!r}")
    col, row = GTP_COLUMNS.find(match[1]), int(match[2]) - 1
    if not (0 <= col < board_size and 0 <= row < board_size):
        raise ValueError(f"illegal move ({match[0]} is off the {board_size}x{board_size} board)")
    return row * board_size + col


def parse_int(word: str, what: str) -> int:
    if not _INT.fullmatch(word):
        raise ValueError(f"syntax error: {what} must be an integer")
    return int(word)


def parse_number(word: str, what: str) -> float:
    """A finite decimal number (no 'nan', 'inf', '1e309' or '1_0': float() would take them)."""
    value = float(word) if _FLOAT.fullmatch(word) else None
    if value is None or not np.isfinite(value):
        raise ValueError(f"syntax error: {what} must be a finite number")
    return value


def ascii_text(text: str) -> str:
    """Answer text that cannot break the protocol: ASCII, no CR, no empty line inside."""
    text = text.encode("ascii", errors="backslashreplace").decode("ascii").replace("\r", "")
    return "\n".join(line for line in text.split("\n") if line.strip())


# ------------------------------------------------------------------ clocks
@dataclass(frozen=True)
class Clock:
    """GTP ``time_settings``: main time (s), then byo-yomi periods of ``byo_yomi_time`` s per ``stones`` moves."""

    main_time: float
    byo_yomi_time: float
    byo_yomi_stones: int

    @property
    def unlimited(self) -> bool:
        """GTP: byo-yomi time > 0 with 0 stones means no limit; no time at all is read the same way."""
        return (self.byo_yomi_time > 0 and self.byo_yomi_stones == 0) or (
            self.main_time == 0 and self.byo_yomi_time == 0
        )


MAX_SECONDS = 1e9
"""longest time accepted by the clock commands (about 30 years)"""


def _check_time(seconds: float, stones: int) -> None:
    if not (0 <= seconds <= MAX_SECONDS and 0 <= stones <= MAX_SECONDS):
        raise ValueError(f"syntax error: times and stones must be in [0, {MAX_SECONDS:g}]")


def move_budget(clock: Clock | None, left: tuple[float, int] | None, moves_to_go: int) -> float | None:
    """Seconds for this move, or None for no limit.

    In byo-yomi (``left = (seconds, stones > 0)``) the period is spread over its
    stones; in main time over ``moves_to_go`` moves. 80% of that, less 50 ms
    of protocol overhead, keeps a margin (at least 10 ms).
    """
    if clock is None or clock.unlimited:
        return None
    if left is None:
        left = (clock.main_time, 0) if clock.main_time > 0 else (clock.byo_yomi_time, clock.byo_yomi_stones)
    seconds, stones = left
    share = seconds / stones if stones > 0 else seconds / max(moves_to_go, 1)
    return max(0.01, 0.8 * share - 0.05)


# ------------------------------------------------------------------ agents
def playable_sizes(agent: Agent) -> frozenset[int] | None:
    """Board sizes every network inside ``agent`` was built for; None if it has none (any size).

    Looks through the agent's attributes (pglab objects, lists, dicts) for
    torch modules with a ``board_size`` (attribute or ``config`` entry).
    """
    import torch

    sizes, seen, todo = set(), set(), [(agent, 0)]
    while todo:
        obj, depth = todo.pop()
        if id(obj) in seen or depth > 5:
            continue
        seen.add(id(obj))
        if isinstance(obj, torch.nn.Module):
            size = getattr(obj, "board_size", None)
            config = getattr(obj, "config", None)
            if size is None and isinstance(config, dict):
                size = config.get("board_size")
            if size is not None:
                sizes.add(int(size))
            continue
        if isinstance(obj, dict):
            children = list(obj.values())
        elif isinstance(obj, (list, tuple)):
            children = list(obj)
        elif type(obj).__module__.startswith("pglab") and hasattr(obj, "__dict__"):
            children = list(vars(obj).values())
        else:
            continue
        todo.extend((child, depth + 1) for child in children)
    if not sizes:
        return None
    return frozenset(sizes) if len(sizes) == 1 else frozenset()


def capturing_move(state) -> int | None:
    """The legal move that captures the most opponent stones (lowest action on ties), or None."""
    n = int(state.get_game().get_parameters()["board_size"])
    own_colour = BLACK if state.current_player() == 0 else WHITE
    theirs = int(np.sum(board_from_state(state, n) == -own_colour))
    best, best_taken = None, 0
    for action in state.legal_actions():
        if action == n * n:
            continue
        child = state.clone()
        child.apply_action(action)
        taken = theirs - int(np.sum(board_from_state(child, n) == -own_colour))
        if taken > best_taken:
            best, best_taken = action, taken
    return best


class AgentLoader:
    """Builds ``(agent, board size)`` in a daemon thread started at construction; ``result()`` waits for it.

    A failure is kept (and written to stderr once, as one line): ``result()``
    raises it as a one-line ValueError, so the engine answers ``? ...``.
    ``adopt`` runs once in the thread that first gets the result (the one that will run the agent).
    """

    def __init__(
        self,
        build: Callable[[], tuple[Agent, int]],
        name: str,
        stderr: IO | None = None,
        adopt: Callable[[], None] | None = None,
    ):
        self.name = name
        self._build = build
        self._adopt = adopt
        self._stderr = stderr
        self._done = threading.Event()
        self._built: tuple[Agent, int] | None = None
        self._error: str | None = None
        self._thread = threading.Thread(target=self._run, name="pglab-gtp-agent", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        try:
            self._built = self._build()
        except BaseException as err:  # whatever it was, the engine must answer, not hang
            self._error = f"the agent could not be built: {type(err).__name__}: {err}".replace("\n", " ")
            print(f"pglab go gtp: error: {self._error}", file=self._stderr or sys.stderr, flush=True)
        finally:
            self._done.set()

    @property
    def done(self) -> bool:
        """The build has finished (built or failed)."""
        return self._done.is_set()

    def result(self) -> tuple[Agent, int]:
        self._done.wait()
        if self._built is None:
            raise ValueError(self._error or "the agent could not be built")
        adopt, self._adopt = self._adopt, None
        if adopt is not None:
            adopt()
        return self._built


# ------------------------------------------------------------------ engine
@dataclass(frozen=True)
class Command:
    run: Callable[[GtpEngine, list[str]], str]
    args: tuple[int, int]  # least and most arguments
    usage: str
    needs_agent: bool = True  # waits for a background-built agent (it reads the agent or the board)


class GtpEngine:
    """GTP state machine around an agent; ``handle(line)`` returns the full answer text.

    The engine's state is ``position`` (board size, komi, moves), ``clock``
    and ``time_left``; commands replace them with new values only on success.
    """

    def __init__(
        self,
        agent: Agent | AgentLoader,
        board_size: int | None = 9,
        komi: float = 7.5,
        name: str | None = None,
        use_time: bool = False,
        seconds_per_move: float | None = None,
    ):
        """``agent`` is built, or an :class:`AgentLoader` building it; ``board_size`` None: the loader's size."""
        check_seconds_per_move(seconds_per_move)
        self.name = name or f"pglab-{agent.name}"
        self.clock: Clock | None = None
        self.time_left: dict[int, tuple[float, int]] = {}
        self.use_time = bool(use_time)
        self.seconds_per_move = seconds_per_move
        self.quit = False
        self._loader: AgentLoader | None = None
        self._load_error: str | None = None
        if isinstance(agent, AgentLoader):
            # until the agent is built only commands that touch neither it nor the board run
            self._loader, self._requested = agent, (board_size, komi)
            self.position = Position.empty(board_size or 9, komi)
            return
        self._adopt(agent, 9 if board_size is None else board_size, komi)

    def _adopt(self, agent: Agent, board_size: int, komi: float) -> None:
        self._agent = agent
        self.sizes = playable_sizes(agent)
        if not self._playable(board_size):
            why = (
                f"its networks are for {self._sizes_text()}"
                if self.sizes is not None
                else f"sizes are 2 to {MAX_BOARD_SIZE}"
            )
            raise ValueError(f"agent {agent.name!r} cannot play on a {board_size}x{board_size} board ({why})")
        self.position = Position.empty(board_size, komi)

    @property
    def agent_ready(self) -> bool:
        """The agent is built and adopted (always, unless a loader is still building it)."""
        return self._loader is None

    @property
    def agent(self) -> Agent:
        """The agent (waits for a background build; a failed one is a ValueError)."""
        self._wait_for_agent()
        return self._agent

    def _wait_for_agent(self) -> None:
        if self._loader is None:
            return
        if self._load_error is None:
            try:
                agent, built_size = self._loader.result()
                requested_size, komi = self._requested
                self._adopt(agent, built_size if requested_size is None else requested_size, komi)
            except ValueError as err:
                self._load_error = str(err)
            else:
                self._loader = None
                return
        raise ValueError(self._load_error)

    # --------------------------------------------------------- reading
    @property
    def board_size(self) -> int:
        return self.position.board_size

    @property
    def komi(self) -> float:
        return self.position.komi

    @property
    def state(self):
        """The pyspiel state realising the position (do not modify it)."""
        return self.position.state

    def _playable(self, size) -> bool:
        valid_size = isinstance(size, int) and 2 <= size <= MAX_BOARD_SIZE
        return valid_size and (self.sizes is None or size in self.sizes)

    def _sizes_text(self) -> str:
        if not self.sizes:
            return "boards of different sizes"
        return ", ".join(f"{n}x{n}" for n in sorted(self.sizes)) + " boards"

    # ------------------------------------------------------- protocol
    def handle(self, line: str | bytes) -> str | None:
        """Answer one GTP line ('=id text\\n\\n' or '?id reason\\n\\n'); None for blank/comment lines."""
        cmd_id, words = split_words(clean_line(line))
        if not words:
            return f"?{cmd_id} missing command\n\n" if cmd_id else None
        try:
            text = self._dispatch(words[0].lower(), words[1:])
        except ValueError as err:
            return self._failure(cmd_id, str(err))
        except Exception as err:  # a bug: say so, keep serving, leave the state (never assigned) alone
            traceback.print_exc(file=sys.stderr)
            return self._failure(cmd_id, f"internal error ({type(err).__name__}: {err})")
        lead = "\n" if text.startswith("\n") else " "  # a multi-line board starts on its own line
        text = ascii_text(text)
        return f"={cmd_id}{lead + text if text else ''}\n\n"

    def handle_too_long(self, head: str | bytes) -> str | None:
        """The answer to a line cut after ``MAX_LINE_BYTES`` (``head`` is its start): refused, or none for a comment."""
        cmd_id, words = split_words(clean_line(head))
        if not words and not cmd_id:
            return None
        return self._failure(cmd_id, f"line too long (more than {MAX_LINE_BYTES} bytes)")

    @staticmethod
    def _failure(cmd_id: str, reason: str) -> str:
        reason = ascii_text(reason).replace("\n", " ")
        if len(reason) > MAX_MESSAGE:
            reason = reason[: MAX_MESSAGE - 3] + "..."
        return f"?{cmd_id} {reason or 'failed'}\n\n"

    def _dispatch(self, name: str, args: list[str]) -> str:
        command = COMMANDS.get(name)
        if command is None:
            raise ValueError("unknown command")
        least, most = command.args
        if not least <= len(args) <= most:
            raise ValueError(f"syntax error: usage: {name} {command.usage}".rstrip())
        if command.needs_agent:
            self._wait_for_agent()
        return command.run(self, args)

    # ------------------------------------------------------ commands
    def cmd_known_command(self, args: list[str]) -> str:
        return "true" if args[0].lower() in COMMANDS else "false"

    def cmd_quit(self, args: list[str]) -> str:
        self.quit = True
        return ""

    def cmd_boardsize(self, args: list[str]) -> str:
        size = parse_int(args[0], "the board size")
        if not self._playable(size):
            raise ValueError("unacceptable size")
        try:
            position = Position.empty(size, self.komi)
        except ValueError:
            raise ValueError(
                f"unacceptable size (komi {self.komi:g} is more than a {size}x{size} board's "
                f"{size * size} points: set komi first)"
            ) from None
        self.position = position
        self._reset_agent()
        return ""

    def cmd_clear_board(self, args: list[str]) -> str:
        self.position = self.position.cleared()
        self._reset_agent()
        return ""

    def cmd_komi(self, args: list[str]) -> str:
        komi = parse_number(args[0], "komi")
        points = self.board_size**2
        if abs(komi) > points:
            size = self.board_size
            raise ValueError(f"komi {komi:g} is more than the {size}x{size} board's {points} points")
        self.position = self.position.with_komi(komi)
        return ""

    def cmd_play(self, args: list[str]) -> str:
        color = parse_color(args[0])
        self.position = self.position.play(color, parse_vertex(args[1], self.board_size))
        return ""

    def cmd_undo(self, args: list[str]) -> str:
        self.position = self.position.undo()
        return ""

    def cmd_genmove(self, args: list[str]) -> str:
        return self._genmove(parse_color(args[0]), cleanup=False, play=True)

    def cmd_reg_genmove(self, args: list[str]) -> str:
        return self._genmove(parse_color(args[0]), cleanup=False, play=False)

    def cmd_kgs_genmove_cleanup(self, args: list[str]) -> str:
        return self._genmove(parse_color(args[0]), cleanup=True, play=True)

    def cmd_showboard(self, args: list[str]) -> str:
        n, board = self.board_size, self.position.board()
        columns = "   " + " ".join(GTP_COLUMNS[:n])
        symbols = {BLACK: "X", WHITE: "O", 0: "."}
        rows = [
            f"{row + 1:2d} " + " ".join(symbols[int(v)] for v in board[row]) + f" {row + 1}"
            for row in range(n - 1, -1, -1)
        ]
        to_play = "black" if self.position.to_play == BLACK else "white"
        footer = f"komi {self.komi:g}, {to_play} to play, {len(self.position.moves)} moves"
        return "\n" + "\n".join([columns, *rows, columns, footer])

    def cmd_final_score(self, args: list[str]) -> str:
        return result_string(area_score(self.position.board(), self.komi))

    def cmd_final_status_list(self, args: list[str]) -> str:
        status = args[0].lower()
        if status not in ("alive", "dead", "seki"):
            raise ValueError("syntax error: status must be alive, dead or seki")
        if status != "alive":
            return ""
        return "\n".join(" ".join(action_to_gtp(int(a), self.board_size) for a in string) for string in self._strings())

    def cmd_time_settings(self, args: list[str]) -> str:
        main_time = parse_number(args[0], "main time")
        byo_yomi_time = parse_number(args[1], "byo-yomi time")
        stones = parse_int(args[2], "byo-yomi stones")
        _check_time(main_time, stones)
        _check_time(byo_yomi_time, stones)
        self.clock = Clock(main_time, byo_yomi_time, stones)
        return ""

    def cmd_time_left(self, args: list[str]) -> str:
        color = parse_color(args[0])
        seconds = parse_number(args[1], "time")
        stones = parse_int(args[2], "stones")
        _check_time(seconds, stones)
        self.time_left = {**self.time_left, color: (seconds, stones)}
        return ""

    # ------------------------------------------------------- helpers
    def _reset_agent(self) -> None:
        """A new game: agents that keep a search tree drop it."""
        if hasattr(self.agent, "reset"):
            self.agent.reset()

    def _strings(self) -> list[np.ndarray]:
        """The actions of each string (connected stones of one colour), in board order."""
        flat = self.position.board().reshape(-1)
        n = self.board_size
        strings = []
        for color in (BLACK, WHITE):
            labels, count = ndimage.label((flat == color).reshape(n, n), structure=_FOUR)
            labels = labels.reshape(-1)
            strings += [np.flatnonzero(labels == k) for k in range(1, count + 1)]
        return sorted(strings, key=lambda actions: int(actions[0]))

    def _genmove(self, color: int, cleanup: bool, play: bool) -> str:
        """Ask the agent on a copy of the position; play its move (a move that would end OpenSpiel's game:
        superko or the move limit, becomes a pass)."""
        position = self.position
        state = position.state_for(color)
        if state.is_terminal():
            raise ValueError(f"the game reached OpenSpiel's limit of {position.max_actions} actions")
        action = self._ask_agent(state)
        if action not in state.legal_actions():
            raise ValueError(f"the agent chose an illegal move ({action})")
        if cleanup and action == position.pass_action:
            capture = capturing_move(state)
            action = action if capture is None else capture
        try:
            after = position.play(color, action)
        except ValueError:
            if action == position.pass_action:
                raise
            action = position.pass_action
            after = position.play(color, action)
        if play:
            self.position = after
        return action_to_gtp(action, position.board_size)

    def _ask_agent(self, state) -> int:
        """The agent's action, with a per-move time budget for the search: ``--seconds-per-move``, or the GTP clock
        if ``--use-time`` is on and ``time_settings`` set one (then a game depends on the machine's speed)."""
        budget = None
        if self.use_time:
            color = BLACK if state.current_player() == 0 else WHITE
            moves_to_go = max(10, (self.board_size**2 - len(self.position.moves)) // 2)
            budget = move_budget(self.clock, self.time_left.get(color), moves_to_go)
        if budget is None:
            budget = self.seconds_per_move
        budgeted = getattr(self.agent, "budgeted", None)
        if budgeted is not None:
            return int(budgeted(state.clone(), budget))
        config = getattr(getattr(self.agent, "mcts", None), "config", None)
        if budget is None or config is None or not hasattr(config, "max_seconds"):
            return int(self.agent.select_action(state.clone()))
        saved = config.max_seconds
        config.max_seconds = budget
        try:
            return int(self.agent.select_action(state.clone()))
        finally:
            config.max_seconds = saved

    # ------------------------------------------------------- serving
    def serve(self, stdin: IO, stdout: IO) -> None:
        """Answer every line of ``stdin`` (text or bytes) until ``quit`` or end of input."""
        for head, too_long in read_lines(stdin, MAX_LINE_BYTES):
            answer = self.handle_too_long(head) if too_long else self.handle(head)
            if answer is not None:
                try:
                    stdout.write(answer)
                    stdout.flush()
                except (BrokenPipeError, ValueError, OSError):  # the controller went away
                    return
            if self.quit:
                return


def read_lines(stream: IO, limit: int) -> Iterator[tuple[str | bytes, bool]]:
    """Yield (line, False) for each line, or (its first ``limit`` units, True) for a longer one.

    A long line is read to its end in ``limit``-sized pieces, so memory stays
    bounded whatever the input.
    """
    while True:
        chunk = stream.readline(limit + 1)
        if not chunk:
            return
        newline = b"\n" if isinstance(chunk, bytes) else "\n"
        if len(chunk) <= limit or chunk.endswith(newline):
            yield chunk, False
            continue
        rest = chunk
        while rest and not rest.endswith(newline):
            rest = stream.readline(limit)
        yield chunk[:limit], True


def _simple(text: str) -> Callable[[GtpEngine, list[str]], str]:
    return lambda engine, args: text


COMMANDS: dict[str, Command] = {
    "protocol_version": Command(_simple("2"), (0, 0), "", needs_agent=False),
    "name": Command(lambda engine, args: engine.name, (0, 0), "", needs_agent=False),
    "version": Command(_simple("0.1"), (0, 0), "", needs_agent=False),
    "known_command": Command(GtpEngine.cmd_known_command, (1, 1), "<command>", needs_agent=False),
    "list_commands": Command(lambda engine, args: "\n".join(COMMANDS), (0, 0), "", needs_agent=False),
    "quit": Command(GtpEngine.cmd_quit, (0, 0), "", needs_agent=False),
    "boardsize": Command(GtpEngine.cmd_boardsize, (1, 1), "<size>"),
    "clear_board": Command(GtpEngine.cmd_clear_board, (0, 0), ""),
    "komi": Command(GtpEngine.cmd_komi, (1, 1), "<komi>"),
    "play": Command(GtpEngine.cmd_play, (2, 2), "<color> <vertex>"),
    "genmove": Command(GtpEngine.cmd_genmove, (1, 1), "<color>"),
    "reg_genmove": Command(GtpEngine.cmd_reg_genmove, (1, 1), "<color>"),
    "kgs-genmove_cleanup": Command(GtpEngine.cmd_kgs_genmove_cleanup, (1, 1), "<color>"),
    "undo": Command(GtpEngine.cmd_undo, (0, 0), ""),
    "showboard": Command(GtpEngine.cmd_showboard, (0, 0), ""),
    "final_score": Command(GtpEngine.cmd_final_score, (0, 0), ""),
    "final_status_list": Command(GtpEngine.cmd_final_status_list, (1, 1), "alive|dead|seki"),
    "time_settings": Command(
        GtpEngine.cmd_time_settings, (3, 3), "<main_time> <byo_yomi_time> <byo_yomi_stones>", needs_agent=False
    ),
    "time_left": Command(GtpEngine.cmd_time_left, (3, 3), "<color> <time> <stones>", needs_agent=False),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="pglab go gtp",
        description="Serve a pglab Go agent over GTP on stdin/stdout. The mcts agent is go_eval's search: its "
        "settings and checkpoints come from the go_eval section of --params (flags override them).",
    )
    parser.add_argument("--agent", choices=AGENT_KINDS, default="sl", help="which policy plays (default: sl)")
    parser.add_argument(
        "--checkpoint", help="checkpoint file for the sl / rollout agents (mcts: the priors, default go_eval's sl)"
    )
    parser.add_argument(
        "--params",
        default="params.yaml",
        help="params file whose go_eval section sets the mcts agent (default: params.yaml, if present)",
    )
    parser.add_argument(
        "--board-size",
        type=int,
        default=None,
        help="initial board size (default: the networks' size, 9 for the random agent)",
    )
    parser.add_argument("--komi", type=float, default=None, help="initial komi (default: go_expert_data's, else 7.5)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the agent's sampling (default: 0)")
    parser.add_argument("--sample", action="store_true", help="sample moves instead of playing the policy's argmax")
    parser.add_argument(
        "--use-time",
        action="store_true",
        help="let the mcts search spend the time GTP time_settings / time_left give it "
        "(off by default: then a game does not depend on the machine's speed)",
    )
    parser.add_argument(
        "--seconds-per-move",
        type=float,
        default=None,
        help="mcts: search each move for this many seconds (a clocked search; --simulations, if given, caps it)",
    )
    mcts = parser.add_argument_group("mcts agent (default: go_eval's settings and checkpoints)")
    mcts.add_argument("--value-checkpoint", help="value network v_theta (needed if --lam < 1)")
    mcts.add_argument("--rollout-checkpoint", help="rollout policy p_pi (needed if --lam > 0)")
    mcts.add_argument("--lam", type=float, default=None, help="leaf value (1 - lam) v + lam z (default: 0.5)")
    mcts.add_argument("--simulations", type=int, default=None, help="simulations per move")
    mcts.add_argument("--c-puct", type=float, default=None, help="PUCT exploration constant")
    mcts.add_argument("--batch-size", type=int, default=None, help="leaves per network call")
    mcts.add_argument("--expand-threshold", type=int, default=None, help="AlphaGo's n_thr")
    mcts.add_argument("--virtual-loss", type=float, default=None, help="virtual loss per pending leaf")
    return parser


ParamsLoader = Callable[[str], "dict | None"]
"""params file -> the validated params (None if there is no such file): given by the command line layer"""


def build_engine(args: argparse.Namespace, params: dict | None = None, root: str = ".") -> GtpEngine:
    """The agent and engine of parsed arguments, built now; ValueError (one line) for a bad option or checkpoint.

    ``params`` (the validated params file, or None) gives the mcts agent go_eval's
    settings and checkpoints (resolved under ``root``) and the initial komi. A checkpoint may be a
    registered model, ``models:/<name>/<version|latest>``: the file inside it is read.
    """
    name, komi = check_arguments(args, params, root)
    agent, board_size = build_agent(args, params, root, komi)
    return GtpEngine(agent, board_size, komi, use_time=args.use_time, seconds_per_move=args.seconds_per_move)


def start_engine(
    args: argparse.Namespace, params: dict | None = None, root: str = ".", stderr: IO | None = None
) -> GtpEngine:
    """The engine of parsed arguments, its agent (the same one :func:`build_engine` builds) built in the background.

    What is cheap to check (flags, params, checkpoint paths) is checked here: ValueError (one line).
    An explicit ``--board-size`` for an agent with networks waits for them (whether they play that
    size is known only then), so a size they cannot play is still refused at start.
    """
    if args.board_size is not None and args.agent != "random":
        return build_engine(args, params, root)
    name, komi = check_arguments(args, params, root)

    def one_torch_thread() -> None:
        import torch

        torch.set_num_threads(1)  # batch-1 inference: extra threads only add latency (set per OpenMP thread)

    def build() -> tuple[Agent, int]:
        one_torch_thread()
        return build_agent(args, params, root, komi)

    loader = AgentLoader(build, name, stderr, adopt=one_torch_thread)
    return GtpEngine(loader, args.board_size, komi, use_time=args.use_time, seconds_per_move=args.seconds_per_move)


def check_arguments(args: argparse.Namespace, params: dict | None, root: str) -> tuple[str, float]:
    """(the agent's name, the initial komi), with no network loaded; ValueError (one line) for a bad option.

    Resolves registered checkpoints (``models:/...``) to their files in ``args``; the mcts
    agent's settings and checkpoints are validated by go_eval's own :func:`search_choice`.
    """
    from pglab.go.play.gtp_search import search_choice
    from pglab.tracking import checkpoint_file

    for option in ("checkpoint", "value_checkpoint", "rollout_checkpoint"):
        setattr(args, option, checkpoint_file(getattr(args, option, None)))
    check_seconds_per_move(args.seconds_per_move)
    if args.board_size is not None and not 2 <= args.board_size <= MAX_BOARD_SIZE:
        size = args.board_size
        raise ValueError(f"agent {args.agent!r} cannot play on a {size}x{size} board (sizes are 2 to {MAX_BOARD_SIZE})")
    expert = (params or {}).get("go_expert_data", {})
    komi = args.komi if args.komi is not None else float(expert.get("komi", 7.5))
    if args.agent == "mcts":  # the size is a stand-in: the choice is made again once the prior's size is read
        choice = search_choice((params or {}).get("go_eval"), vars(args), args.board_size or 9, komi, root)
        name, paths = choice.name, list(choice.setup.checkpoints.values())
    elif args.agent != "random" and args.checkpoint is None:
        raise ValueError(f"agent {args.agent!r} needs a checkpoint file (--checkpoint)")
    else:
        name, paths = args.agent, [] if args.checkpoint is None else [args.checkpoint]
    for path in paths:
        check_checkpoint_file(path)
    return name, komi


def check_seconds_per_move(seconds: float | None) -> None:
    """``--seconds-per-move`` is unset or in (0, MAX_SECONDS]; ValueError (one line) otherwise."""
    if seconds is not None and not (0 < seconds <= MAX_SECONDS):
        raise ValueError(f"--seconds-per-move must be in (0, {MAX_SECONDS:g}], got {seconds:g}")


def check_checkpoint_file(path: str) -> None:
    """A checkpoint that is missing, unreadable or not a torch file (a zip) is a one-line UserError, without torch.

    The same first checks as ``load_checkpoint``'s; a file that passes them may still fail to load
    (then the background build reports it).
    """
    from pglab.errors import UserError, corrupt

    fix = "check the path, or rerun the stage that writes it (dvc repro)"
    if not Path(path).is_file():
        raise UserError(f"checkpoint file {path} does not exist", path, fix)
    if not os.access(path, os.R_OK):
        raise UserError(f"checkpoint file {path} is not readable", path, fix)
    if not zipfile.is_zipfile(path):  # torch.save writes a zip, whose directory is at the end
        raise corrupt("checkpoint file", path, "it is cut short or not a torch file (no zip directory at its end)", fix)


def build_agent(args: argparse.Namespace, params: dict | None, root: str, komi: float) -> tuple[Agent, int]:
    """(the agent, the initial board size: --board-size, else its networks' size): the slow part of a start."""
    from pglab.go.play.gtp_search import GoEvalSearchAgent, search_choice

    agent: Agent
    if args.agent == "mcts":
        board_size = args.board_size if args.board_size is not None else _probe_size(args, params, root)
        choice = search_choice((params or {}).get("go_eval"), vars(args), board_size, komi, root)
        agent = GoEvalSearchAgent(choice, seed=args.seed)
    else:
        greedy = None if args.agent == "random" else not args.sample
        agent = make_agent(args.agent, args.checkpoint, seed=args.seed, greedy=greedy)
    board_size = args.board_size
    if board_size is None:
        sizes = playable_sizes(agent)
        board_size = min(sizes) if sizes else 9
    return agent, board_size


def _probe_size(args: argparse.Namespace, params: dict | None, root: str) -> int:
    """The board size of the mcts agent's prior network (9 if it cannot be read: the search reports why)."""
    from pglab.go.models.checkpoint import load_model

    path = args.checkpoint
    if path is None:
        rel = ((params or {}).get("go_eval", {}).get("checkpoints", {})).get("sl")
        path = None if rel is None else str(Path(root) / rel)
    if path is None or not Path(path).is_file():
        return 9
    return int(getattr(load_model(path, "policy"), "board_size", 9))


def main(argv: list[str] | None = None, load_params: ParamsLoader | None = None) -> int:
    """Entry point of ``pglab go gtp``: serve until ``quit`` or end of input.

    ``load_params`` reads ``--params`` (the command line layer passes it; None:
    no params, the library's defaults). Returns 0 (also after --help), or 2 for
    a bad argument, params file or checkpoint.
    """
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exit_:  # argparse exits on --help and on errors
        return int(exit_.code or 0)
    try:
        params = load_params(args.params) if load_params is not None else None
        root = str(Path(args.params).resolve().parent)
        engine = start_engine(args, params, root)
    except ValueError as err:
        print(f"pglab go gtp: error: {err}", file=sys.stderr)
        return 2
    stdin = getattr(sys.stdin, "buffer", sys.stdin)  # bytes: invalid UTF-8 cannot stop the loop
    engine.serve(stdin, sys.stdout)
    return 0


if __name__ == "__main__":
    sys.exit(main())
