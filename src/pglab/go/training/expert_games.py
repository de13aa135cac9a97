"""Expert games: GNU Go self-play as units of work
(docs/DESIGN.md, "The AlphaGo phases"; docs/DESIGN.md, "Units of work").

AlphaGo's SL policy learned from 30 million KGS positions (Silver et al. 2016);
offline there are no human games, so GNU Go plays itself. Diversity comes from
a few uniformly random opening moves and a different ``set_random_seed`` per
game (GNU Go with one seed replays the same game).

* plan: :func:`plan_games`, one unit per game, key ``game/<index:05d>``;
* unit: :func:`play_game_unit`, a pure function of (seed, index) and the
  engine settings: the seed is derived from (seed, index) alone and the
  worker's cached engine is reset before every game, so a game never depends
  on the worker it lands on or on the games that worker played before;
* reduce: :func:`save_tables` writes the train/test position tables (split
  by game) and :func:`expert_metrics` the stage's headline and results.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from pglab.executor import cached
from pglab.go.play.gtp_client import RESIGN, GtpClient, GtpTimeout, find_gnugo
from pglab.go.rules.board import (
    BLACK,
    WHITE,
    action_to_gtp,
    board_from_state,
    board_to_ascii,
    color_of_player,
    make_game,
    state_from_moves,
)
from pglab.go.rules.record import GameRecord
from pglab.go.training.positions import positions_from_records, save_table, split_by_game
from pglab.units import StageWork, Unit

GTP_TIMEOUT = 60.0
"""Seconds GNU Go may think about one move before the client restarts it."""


def game_seed(seed: int, index: int) -> int:
    """The GNU Go / numpy seed of game ``index`` (independent of the worker layout)."""
    return int(np.random.SeedSequence([int(seed), int(index)]).generate_state(1)[0] % (2**31 - 1))


def play_expert_game(
    client: GtpClient, seed: int, opening_moves: tuple[int, int] = (2, 4), level: int | None = None
) -> GameRecord:
    """One GNU Go self-play game on ``client``'s board size and komi.

    The first k ~ U{opening_moves} moves are uniformly random legal points off
    the first line; then GNU Go plays both sides until two passes, a
    resignation or OpenSpiel's length limit. The result is GNU Go's
    ``final_score`` (dead stones removed). A move OpenSpiel rejects (a
    superko difference) ends the game with result '' and info['end'] set.
    """
    n, komi = client.board_size, client.komi_value
    if n is None or komi is None:
        raise ValueError(f"{client.name}: call new_game(board_size, komi) before a game")
    lo, hi = opening_moves
    if not 0 <= lo <= hi:
        raise ValueError(f"opening_moves must be (lo, hi) with 0 <= lo <= hi, got {opening_moves}")
    rng = np.random.default_rng(seed)
    game = make_game(n, komi)
    state = game.new_initial_state()
    client.clear_board()
    client.set_random_seed(seed)
    record = GameRecord(
        board_size=n,
        komi=komi,
        black=client.name,
        white=client.name,
        info={"seed": seed, "level": level, "opening_moves": 0},
    )
    for _ in range(int(rng.integers(lo, hi + 1))):
        rows_cols = [divmod(a, n) for a in state.legal_actions() if a < n * n]
        inner = [r * n + col for r, col in rows_cols if 0 < r < n - 1 and 0 < col < n - 1] or [
            r * n + col for r, col in rows_cols
        ]
        if not inner:
            break
        action = int(rng.choice(inner))
        client.play(color_of_player(state.current_player()), action)
        state.apply_action(action)
        record.moves.append(action)
        record.info["opening_moves"] += 1
    while not state.is_terminal():
        color = color_of_player(state.current_player())
        try:
            action = client.genmove(color)
        except GtpTimeout:
            action = client.genmove(color)
        if action == RESIGN:
            record.result = "W+R" if color == BLACK else "B+R"
            record.info["end"] = "resign"
            return record
        if action not in state.legal_actions():
            record.info["end"] = f"illegal for OpenSpiel: {action_to_gtp(action, n)}"
            return record
        state.apply_action(action)
        record.moves.append(action)
    record.result = client.final_score()
    record.info["end"] = "passes" if record.moves[-2:] == [n * n] * 2 else "length limit"
    return record


def expert_engine(level: int, board_size: int, komi: float) -> GtpClient:
    """This worker's GNU Go for these settings, started once and reused by its games."""
    return cached(
        ("gnugo", int(level), int(board_size), float(komi)),
        lambda: GtpClient.gnugo(level=level, board_size=board_size, komi=komi, timeout=GTP_TIMEOUT),
    )


def play_game_unit(
    seed: int, index: int, level: int, board_size: int, komi: float, opening_moves: tuple[int, int]
) -> GameRecord:
    """Expert game ``index`` of the stage seeded ``seed``: the unit of go_expert_data.

    The reused engine is reset first (board size, empty board, komi; then
    :func:`play_expert_game` sets the game's own random seed): GNU Go reseeds
    its generator before every move, so its moves depend on the position and
    the seed only, never on the games this engine played before.
    """
    client = expert_engine(level, board_size, komi)
    client.new_game(board_size, komi)
    lo, hi = opening_moves  # a (lo, hi) pair, a list when read back from a unit store
    return play_expert_game(client, game_seed(seed, index), (lo, hi), level)


def unit_key(index: int) -> str:
    return f"game/{index:05d}"


def plan_games(
    n_games: int, level: int, board_size: int, komi: float, seed: int, opening_moves: Sequence[int] = (2, 4)
) -> list[Unit]:
    """One unit per game, in game-index order (the order of the tables' game ids)."""
    if n_games < 1:
        raise ValueError(f"n_games must be >= 1, got {n_games}")
    lo, hi = opening_moves
    if not 0 <= lo <= hi:
        raise ValueError(f"opening_moves must be (lo, hi) with 0 <= lo <= hi, got {opening_moves}")
    find_gnugo()  # fail before planning with the install hint
    opening = (int(lo), int(hi))
    return [
        Unit(
            unit_key(i),
            play_game_unit,
            (int(seed), i, int(level), int(board_size), float(komi), opening),
            meta={"index": i},
        )
        for i in range(n_games)
    ]


def work(params: dict) -> StageWork:
    """The units go_expert_data plans for ``params`` (the full merged params): one per game."""
    return StageWork({"game": int(params["go_expert_data"]["n_games"])})


def sgf_path(out_dir: str | Path, index: int) -> Path:
    """Where game ``index``'s SGF goes (the tables' game ids are these indices)."""
    return Path(out_dir) / "sgf" / f"game_{index:05d}.sgf"


def save_tables(
    records: Sequence[GameRecord],
    out_dir: str | Path,
    seed: int,
    test_fraction: float = 0.2,
    opening_in_tables: bool = True,
) -> dict:
    """Write ``out_dir``/train.npz and test.npz from the games in index order; their counts and paths.

    Games without a usable result (OpenSpiel rejected a move) are kept as SGF
    but left out of the tables; ``opening_in_tables=False`` leaves the random
    opening moves out (``positions_from_records``). The split is by game, so
    the positions of one game never straddle it.
    """
    out = Path(out_dir)
    usable = [i for i, r in enumerate(records) if r.result]
    table = positions_from_records([records[i] for i in usable], usable, skip_opening=not opening_in_tables)
    train, test = split_by_game(table, test_fraction, seed)
    save_table(out / "train.npz", train)
    save_table(out / "test.npz", test)
    return {
        "n_usable_games": len(usable),
        "n_positions_train": len(train),
        "n_positions_test": len(test),
        "paths": {"sgf": out / "sgf", "train": out / "train.npz", "test": out / "test.npz"},
    }


def sample_game(record: GameRecord, index: int = 0) -> dict:
    """A game's moves, result and final position (ASCII rows) for the report's board diagram."""
    state = state_from_moves(make_game(record.board_size, record.komi), record.moves)
    return {
        "game": index,
        "result": record.result,
        "moves": list(record.moves),
        "opening_moves": record.info.get("opening_moves"),
        "final_board": board_to_ascii(board_from_state(state, record.board_size)).splitlines(),
    }


def expert_metrics(records: Sequence[GameRecord], tables: dict, level: int, board_size: int) -> tuple[dict, dict]:
    """The stage's headline and results: counts, who wins (over the usable games), mean length, game 0."""
    winners = np.array([record.winner for record in records if record.result])
    usable = len(winners)
    headline = {
        "games": len(records),
        "usable_games": tables["n_usable_games"],
        "positions_train": tables["n_positions_train"],
        "positions_test": tables["n_positions_test"],
        "black_win_rate": float(np.mean(winners == BLACK)) if usable else float("nan"),
        "mean_moves": float(np.mean([len(record.moves) for record in records])),
        "board_size": board_size,
        "gnugo_level": level,
    }
    results = {
        "white_win_rate": float(np.mean(winners == WHITE)) if usable else float("nan"),
        "sample_game": sample_game(records[0]),
    }
    return headline, results
