"""SGF round trip through sgfmill, and clear errors for corrupt files."""

import pytest

from pglab.go.rules.record import GameRecord
from pglab.go.rules.sgf import read_sgf, record_to_sgf, sgf_to_record, write_sgf


def test_sgf_round_trip(tmp_path):
    rec = GameRecord(
        board_size=9,
        komi=7.5,
        moves=[40, 30, 0, 81, 80, 81, 81],
        result="B+3.5",
        black="gnugo",
        white="pglab-sl",
        info={"seed": 7},
    )
    path = write_sgf(tmp_path / "g.sgf", rec)
    back = read_sgf(path)
    assert back.moves == rec.moves and back.result == "B+3.5" and back.komi == 7.5
    assert back.board_size == 9 and back.black == "gnugo" and back.white == "pglab-sl"
    assert back.info == {"seed": 7}
    text = path.read_bytes()
    assert b";B[ee]" in text and b";W[tt]" in text  # moves, not setup stones; pass = tt
    assert not list(tmp_path.glob(".tmp-*"))


def test_sgf_coordinates_are_sgf_convention():
    rec = GameRecord(board_size=9, komi=0.0, moves=[0])  # A1 = bottom-left = SGF 'ai'
    assert b"B[ai]" in record_to_sgf(rec)


def test_corrupt_sgf_names_the_file(tmp_path):
    bad = tmp_path / "bad.sgf"
    bad.write_bytes(b"(;GM[1]SZ[9];B[ee")
    with pytest.raises(ValueError, match="bad.sgf"):
        read_sgf(bad)
    with pytest.raises(ValueError, match="missing.sgf"):
        read_sgf(tmp_path / "missing.sgf")


def test_sgf_rejects_setup_stones_and_double_moves():
    with pytest.raises(ValueError, match="setup stones"):
        sgf_to_record(b"(;GM[1]SZ[9]AB[ee];W[dd])")
    with pytest.raises(ValueError, match="where b was to play"):
        sgf_to_record(b"(;GM[1]SZ[9];W[dd])")
