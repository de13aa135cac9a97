"""The position a GTP engine keeps: immutable, so a refused command cannot change it.

GTP 2 lets a controller play any sequence of moves: consecutive moves of one
colour (handicap stones, set-ups), passes in any order, and more moves after
two passes (KGS's clean-up phase). OpenSpiel's Go (the rules engine every
agent reads) alternates colours and ends the game after two passes. A
``Position`` keeps both views:

* ``moves``: the GTP moves as received, ``(color, action)`` pairs; ``undo``
  removes the last one and ``len(moves)`` is the history length.
* ``actions``: the pyspiel actions that realise the same boards, built by
  ``realize``: before a move of the colour not to move, the colour to move
  passes; if the last realised action is already a pass, that pass is
  removed instead (the colour that passed is to move again). So the realised
  history never holds two consecutive passes and the pyspiel state is never
  over because of passes; the board after every GTP move, and the colour to
  move (the opposite of the last move's colour), are those GTP prescribes.

Legality is pyspiel's: an occupied point, suicide, a simple-ko recapture, or a
move that repeats an earlier board (positional superko, which ends OpenSpiel's
game) are illegal, and so is any move once the realised game has OpenSpiel's
2 N^2 actions. Removing passes keeps a ko ban that two passes would have lifted
under simple ko, so such a recapture is refused (it repeats a board anyway,
which positional superko forbids).

Every method that changes something returns a new ``Position`` (or raises
``ValueError`` and leaves this one as it was): commands validate, then apply.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pyspiel

from pglab.go.rules.board import BLACK, WHITE, board_from_state, make_game

Move = tuple[int, int]


def turn_actions(actions: tuple[int, ...], to_play: int, color: int, pass_action: int) -> tuple[int, ...]:
    """The realised actions with ``color`` to move: unchanged, one pass removed, or one pass added.

    ``to_play`` is the colour to move after ``actions``. If ``color`` is the
    other colour, the last action was ``color``'s: a pass is dropped (``color``
    takes its turn back), any other move gets a pass of ``to_play`` after it.
    """
    if color == to_play:
        return actions
    if actions and actions[-1] == pass_action:
        return actions[:-1]
    return actions + (pass_action,)


def realize_move(actions: tuple[int, ...], to_play: int, move: Move, pass_action: int) -> tuple[int, ...]:
    """The realised actions after GTP move ``move = (color, action)``.

    A pass right after a pass would end pyspiel's game: it removes the earlier
    pass instead, which leaves the same board with the other colour to move.
    """
    color, action = move
    actions = turn_actions(actions, to_play, color, pass_action)
    if action == pass_action and actions and actions[-1] == pass_action:
        return actions[:-1]
    return actions + (action,)


def realize(moves: tuple[Move, ...], pass_action: int) -> tuple[int, ...]:
    """The pyspiel actions (no two consecutive passes) realising GTP ``moves`` from the empty board."""
    actions: tuple[int, ...] = ()
    to_play = BLACK
    for move in moves:
        actions = realize_move(actions, to_play, move, pass_action)
        to_play = -move[0]
    return actions


def _replay(game: pyspiel.Game, actions: tuple[int, ...]) -> pyspiel.State:
    """The state after ``actions``, known to be legal (they were checked when they were played)."""
    state = game.new_initial_state()
    for action in actions:
        state.apply_action(action)
    return state


@dataclass(frozen=True)
class Position:
    """Board size, komi and the GTP moves, with the pyspiel state that realises them.

    ``state`` is never modified: callers get clones (``state_for``).
    """

    board_size: int
    komi: float
    moves: tuple[Move, ...] = ()
    actions: tuple[int, ...] = ()
    state: pyspiel.State = field(default=None, compare=False, repr=False)

    @classmethod
    def empty(cls, board_size: int, komi: float) -> Position:
        """An empty board; ValueError (from ``make_game``) for a bad size or a komi it cannot hold."""
        game = make_game(board_size, komi)
        return cls(int(board_size), float(komi), (), (), game.new_initial_state())

    # ------------------------------------------------------------ reading
    @property
    def pass_action(self) -> int:
        return self.board_size * self.board_size

    @property
    def to_play(self) -> int:
        """GTP's colour to move: the opposite of the last move's colour (Black on an empty history)."""
        return -self.moves[-1][0] if self.moves else BLACK

    @property
    def max_actions(self) -> int:
        return self.state.get_game().max_game_length()

    def board(self) -> np.ndarray:
        return board_from_state(self.state, self.board_size)

    def state_for(self, color: int) -> pyspiel.State:
        """A fresh pyspiel state of this board with ``color`` to move (what an agent is given)."""
        actions = turn_actions(self.actions, self.to_play, color, self.pass_action)
        return self._state_of(actions)

    def _state_of(self, actions: tuple[int, ...]) -> pyspiel.State:
        """The state after ``actions``: a clone extended when they extend ours, else a replay."""
        known = len(self.actions)
        if actions[:known] == self.actions:
            state = self.state.clone()
            for action in actions[known:]:
                state.apply_action(action)
            return state
        return _replay(self.state.get_game(), actions)

    # ----------------------------------------------------------- changing
    def check_move(self, color: int, action: int) -> tuple[tuple[int, ...], pyspiel.State]:
        """The realised actions and state after ``color`` plays ``action``; ValueError if illegal."""
        if color not in (BLACK, WHITE):
            raise ValueError(f"invalid color {color!r}")
        if not 0 <= action <= self.pass_action:
            raise ValueError("illegal move (off the board)")
        before = turn_actions(self.actions, self.to_play, color, self.pass_action)
        after = realize_move(self.actions, self.to_play, (color, action), self.pass_action)
        if len(after) <= len(before):  # a pass that takes back a pass: nothing is played
            return after, self._state_of(after)
        state = self._state_of(before)
        limit = self.max_actions
        if state.is_terminal():
            raise ValueError(f"illegal move (the game reached OpenSpiel's limit of {limit} actions)")
        if action not in state.legal_actions():
            raise ValueError("illegal move")
        state.apply_action(action)
        if state.is_terminal():  # no two passes in a row, so: the move limit or superko
            if len(after) >= limit:
                raise ValueError(f"illegal move (the game would reach OpenSpiel's limit of {limit} actions)")
            raise ValueError("illegal move (it repeats an earlier board: positional superko)")
        return after, state

    def play(self, color: int, action: int) -> Position:
        """This position after ``color`` plays ``action`` (pass = N*N); ValueError if illegal."""
        actions, state = self.check_move(color, action)
        return Position(self.board_size, self.komi, self.moves + ((color, int(action)),), actions, state)

    def undo(self) -> Position:
        """The position before the last move; ValueError at the start of the game."""
        if not self.moves:
            raise ValueError("cannot undo")
        moves = self.moves[:-1]
        actions = realize(moves, self.pass_action)
        return Position(self.board_size, self.komi, moves, actions, self._state_of(actions))

    def with_komi(self, komi: float) -> Position:
        """The same moves under another komi; ValueError if the board cannot take it."""
        game = make_game(self.board_size, komi)
        return Position(self.board_size, float(komi), self.moves, self.actions, _replay(game, self.actions))

    def cleared(self) -> Position:
        return Position.empty(self.board_size, self.komi)
