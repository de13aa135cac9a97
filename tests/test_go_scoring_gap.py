"""Each game scored two ways (pglab.go.play.scoring_gap): Tromp-Taylor on the final board, and the referee."""

from __future__ import annotations

import pytest

from pglab.go.play.scoring_gap import game_scores, scoring_gap
from pglab.go.rules.board import area_score, board_from_state, make_game
from pglab.go.rules.record import GameRecord
from pglab.go.rules.sgf import remove_other_sgfs, write_sgf

N = 9
PASS = N * N


def point(row: int, col: int) -> int:
    return row * N + col


# Black's centre stone is surrounded and captured by White; White then passes and Black plays on once.
MOVES = [
    point(4, 4),  # B
    point(4, 3),  # W
    PASS,  # B
    point(4, 5),  # W
    PASS,  # B
    point(3, 4),  # W
    PASS,  # B
    point(5, 4),  # W captures the stone at (4, 4)
    point(0, 0),  # B
    PASS,  # W
    point(8, 8),  # B: a move after the opponent passed
    PASS,  # W
    PASS,  # B: two passes end the game
]


def record(result: str, black: str = "rl", white: str = "gnugo_l1") -> GameRecord:
    return GameRecord(board_size=N, komi=7.5, moves=list(MOVES), result=result, black=black, white=white)


def final_area(komi: float = 7.5) -> float:
    state = make_game(N, komi).new_initial_state()
    for move in MOVES:
        state.apply_action(move)
    return area_score(board_from_state(state, N), komi)


def test_one_game_from_each_side():
    black = game_scores(record("W+30.5"), "rl")
    assert black.tromp_taylor == final_area()  # Black's view of Black minus White
    assert black.referee == -30.5
    assert black.captured == 1
    assert black.moves_after_opponent_passed == 1
    white = game_scores(record("W+30.5"), "gnugo_l1")
    assert white.tromp_taylor == -final_area() and white.referee == 30.5
    assert white.captured == 0
    assert white.moves_after_opponent_passed == 3  # Black's first pass came at move 3: White's three moves after it


def test_the_gap_is_the_paired_mean_with_a_t_interval():
    games = [record("W+30.5"), record("W+10.5"), record("B+2.5"), record("W+1.5", black="other")]
    row = scoring_gap(games, "rl", "gnugo_l1")
    assert row["games"] == 3  # the game of another agent is not one of them
    gaps = [final_area() - referee for referee in (-30.5, -10.5, 2.5)]
    assert row["gap"]["value"] == pytest.approx(sum(gaps) / 3)
    assert row["gap"]["lo"] < row["gap"]["value"] < row["gap"]["hi"]
    assert row["wins_referee"] == 1 and row["margin_referee"] == pytest.approx((-30.5 - 10.5 + 2.5) / 3)


def test_a_result_without_a_margin_and_too_few_games_are_refused():
    with pytest.raises(ValueError, match="has no margin"):
        game_scores(record("W+R"), "rl")
    with pytest.raises(ValueError, match="did not play"):
        game_scores(record("W+3.5"), "sl")
    with pytest.raises(ValueError, match="an interval needs at least 2"):
        scoring_gap([record("W+3.5")], "rl", "gnugo_l1")


def test_records_of_games_not_in_the_run_are_removed(tmp_path):
    kept = [write_sgf(tmp_path / f"game_{i:04d}_a_vs_b.sgf", record("W+3.5")) for i in range(2)]
    stale = write_sgf(tmp_path / "game_0093_pachi_vs_a.sgf", record("W+3.5"))
    (tmp_path / "notes.txt").write_text("not a record")
    assert remove_other_sgfs(tmp_path, kept) == 1
    assert not stale.exists() and all(path.exists() for path in kept) and (tmp_path / "notes.txt").exists()
