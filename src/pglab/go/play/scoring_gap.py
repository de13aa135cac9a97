"""What a referee that removes dead stones takes from a policy: its games scored two ways.

go_rl's self-play rewards z = ±1 from OpenSpiel's Tromp-Taylor area score of the board as it stands
(``pglab.go.rules.board.area_score``: every stone on the board counts for its colour). A game against
GNU Go is scored by GNU Go's ``final_score``, which first removes the stones it judges dead. A policy
whose stones are alive only by the first count (groups without two eyes left standing at the end) wins
under the rule it was trained on and loses under the referee's. For each game of ``agent`` against
``opponent`` this module replays the record and returns both margins from the agent's side; their
paired difference (Tromp-Taylor minus referee) estimates the points the referee's dead-stone removal
takes from the agent, with a t interval over games. It also counts the agent's stones captured during
the game and the moves it played after the opponent's first pass.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from pglab.analysis.intervals import t_interval
from pglab.go.rules.board import BLACK, WHITE, area_score, board_from_state, make_game, parse_result
from pglab.go.rules.record import GameRecord


@dataclass(frozen=True)
class GameScores:
    """One game from the agent's side (points; positive: the agent is ahead)."""

    tromp_taylor: float  # area score of the final board, every stone counted
    referee: float  # the recorded result (GNU Go's final_score: dead stones removed)
    captured: int  # the agent's stones captured during the game
    moves_after_opponent_passed: int  # the agent's board moves once the opponent had passed


def _agent_color(record: GameRecord, agent: str) -> int:
    if record.black == agent:
        return BLACK
    if record.white == agent:
        return WHITE
    raise ValueError(f"{agent!r} did not play this game ({record.black} vs {record.white})")


def game_scores(record: GameRecord, agent: str) -> GameScores:
    """Replay ``record`` and score it both ways from ``agent``'s side."""
    color = _agent_color(record, agent)
    winner, margin = parse_result(record.result)
    if margin is None:
        raise ValueError(f"result {record.result!r} has no margin (a resignation or an unknown result)")
    state = make_game(record.board_size, record.komi).new_initial_state()
    pass_move = record.board_size * record.board_size
    captured = after_pass = 0
    opponent_passed = False
    for index, move in enumerate(record.moves):
        mover = BLACK if index % 2 == 0 else WHITE
        own_before = int(np.sum(board_from_state(state, record.board_size) == color))
        state.apply_action(int(move))
        if mover == color:
            after_pass += int(opponent_passed and move != pass_move)
        else:
            opponent_passed |= move == pass_move
            # the agent's stones can only leave the board through the opponent's captures
            captured += own_before - int(np.sum(board_from_state(state, record.board_size) == color))
    final = board_from_state(state, record.board_size)
    tromp_taylor = area_score(final, record.komi) * color
    referee = (margin if winner == color else -margin) if winner in (BLACK, WHITE) else 0.0
    return GameScores(float(tromp_taylor), float(referee), captured, after_pass)


def scoring_gap(records: Iterable[GameRecord], agent: str, opponent: str) -> dict:
    """Both scores of every game of ``agent`` against ``opponent``, and their paired difference with a 95% t interval.

    Returns ``{"games", "wins_tromp_taylor", "wins_referee", "margin_tromp_taylor", "margin_referee",
    "gap": {value, lo, hi, n} (Tromp-Taylor minus referee, points per game), "captured_per_game",
    "moves_after_opponent_passed_per_game"}``.
    """
    games = [game_scores(r, agent) for r in records if {r.black, r.white} == {agent, opponent}]
    if len(games) < 2:
        raise ValueError(f"{len(games)} game(s) of {agent} against {opponent}: an interval needs at least 2")
    tromp_taylor = np.array([g.tromp_taylor for g in games])
    referee = np.array([g.referee for g in games])
    return {
        "games": len(games),
        "wins_tromp_taylor": int(np.sum(tromp_taylor > 0)),
        "wins_referee": int(np.sum(referee > 0)),
        "margin_tromp_taylor": float(tromp_taylor.mean()),
        "margin_referee": float(referee.mean()),
        "gap": t_interval(tromp_taylor - referee),
        "captured_per_game": float(np.mean([g.captured for g in games])),
        "moves_after_opponent_passed_per_game": float(np.mean([g.moves_after_opponent_passed for g in games])),
    }
