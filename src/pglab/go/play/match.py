"""The match referee: two players (GTP engines or in-process agents) play one game.

OpenSpiel's state is the referee's board: every move is checked against it, so
an illegal move, a crash or a timeout forfeits the game ('B+F' / 'W+F') with
the record kept up to that point. The game ends at two passes, a
resignation, OpenSpiel's length limit (2 N^2 moves) or the caller's
``max_moves`` (a move cap: the game stops there and is scored as it stands,
like a finished game, ``info['end'] = 'move cap'``). A finished game is
scored by a GTP scorer's ``final_score`` (GNU Go removes dead stones first),
or, without one, by Tromp-Taylor area on the board as it stands.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
import pyspiel

from pglab.go.play.agents import Agent
from pglab.go.play.gtp_client import RESIGN, GtpClient, GtpError
from pglab.go.rules.board import (
    BLACK,
    WHITE,
    action_to_gtp,
    area_score,
    board_from_state,
    color_of_player,
    make_game,
    result_string,
)
from pglab.go.rules.record import GameRecord


class Player(Protocol):
    name: str

    def new_game(self, board_size: int, komi: float) -> None: ...
    def genmove(self, color: int) -> int: ...
    def play(self, color: int, action: int) -> None: ...


class AgentPlayer:
    """An in-process agent behind the Player interface (it keeps its own state)."""

    def __init__(self, agent: Agent):
        self.agent = agent
        self.name = agent.name
        self.state: pyspiel.State | None = None

    def new_game(self, board_size: int, komi: float) -> None:
        self.state = make_game(board_size, komi).new_initial_state()
        if hasattr(self.agent, "reset"):
            self.agent.reset()

    def _game(self) -> pyspiel.State:
        if self.state is None:
            raise ValueError(f"{self.name}: no game: call new_game(board_size, komi) first")
        return self.state

    def genmove(self, color: int) -> int:
        state = self._game()
        if color_of_player(state.current_player()) != color:
            raise ValueError(f"{self.name}: asked to move out of turn")
        action = int(self.agent.select_action(state.clone()))
        if action in state.legal_actions():  # else the referee forfeits the game
            state.apply_action(action)
        return action

    def play(self, color: int, action: int) -> None:
        state = self._game()
        if action not in state.legal_actions():
            raise ValueError(f"{self.name}: illegal move {action}")
        state.apply_action(action)


class GtpPlayer:
    """A GTP engine (a supervised ``GtpClient``) behind the Player interface."""

    def __init__(self, client: GtpClient, name: str | None = None):
        self.client = client
        self.name = name or client.name

    def new_game(self, board_size: int, komi: float) -> None:
        self.client.new_game(board_size, komi)

    def genmove(self, color: int) -> int:
        return self.client.genmove(color)

    def play(self, color: int, action: int) -> None:
        self.client.play(color, action)


def gtp_score(client: GtpClient, record: GameRecord) -> str:
    """``final_score`` of the record's game; the engine's board is replayed unless it matches."""
    played = [(BLACK if i % 2 == 0 else WHITE, a) for i, a in enumerate(record.moves)]
    if client.board_size != record.board_size or client.komi_value != record.komi or client.moves != played:
        client.new_game(record.board_size, record.komi)
        for color, action in played:
            client.play(color, action)
    return client.final_score()


def play_game(
    black: Player,
    white: Player,
    board_size: int = 9,
    komi: float = 7.5,
    scorer: GtpClient | None = None,
    max_moves: int = 0,
) -> GameRecord:
    """Referee one game (at most ``max_moves`` moves if > 0); returns the record with the result and info['end']."""
    state = make_game(board_size, komi).new_initial_state()
    record = GameRecord(board_size=board_size, komi=komi, black=black.name, white=white.name)
    players = {BLACK: black, WHITE: white}
    for p in (black, white):
        p.new_game(board_size, komi)
    while not state.is_terminal() and not (max_moves and len(record.moves) >= max_moves):
        color = color_of_player(state.current_player())
        mover, other = players[color], players[-color]
        loser_result = "W+F" if color == BLACK else "B+F"
        try:
            action = mover.genmove(color)
        except (GtpError, ValueError) as err:
            record.result, record.info["end"] = loser_result, f"{mover.name} failed: {err}"
            return record
        if action == RESIGN:
            record.result, record.info["end"] = ("W+R" if color == BLACK else "B+R"), "resign"
            return record
        if action not in state.legal_actions():
            record.result = loser_result
            record.info["end"] = f"illegal move {action_to_gtp(action, board_size)} by {mover.name}"
            return record
        state.apply_action(action)
        record.moves.append(action)
        try:
            other.play(color, action)
        except (GtpError, ValueError) as err:
            record.result = "B+F" if color == BLACK else "W+F"
            record.info["end"] = f"{other.name} rejected {action_to_gtp(action, board_size)}: {err}"
            return record
    passes = record.moves[-2:] == [board_size * board_size] * 2
    record.info["end"] = "passes" if passes else "length limit" if state.is_terminal() else "move cap"
    if scorer is not None:
        record.result = gtp_score(scorer, record)
        record.info["scorer"] = scorer.name
    else:
        record.result = result_string(area_score(board_from_state(state, board_size), komi))
        record.info["scorer"] = "tromp-taylor"
    return record


def wilson_interval(wins: float, games: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of a win rate (draws counted as half a win by the caller)."""
    if games <= 0:
        return float("nan"), float("nan")
    phat = wins / games
    denom = 1 + z * z / games
    centre = (phat + z * z / (2 * games)) / denom
    half = z * np.sqrt(phat * (1 - phat) / games + z * z / (4 * games * games)) / denom
    return float(max(0.0, centre - half)), float(min(1.0, centre + half))
