"""Expert games: GNU Go self-play in parallel over the cores (SPEC section 8, go_expert_data).

AlphaGo's SL policy learned from 30 million KGS positions (Silver et al. 2016);
offline there are no human games, so GNU Go plays itself. Diversity comes from
a few uniformly random opening moves and a different ``set_random_seed`` per
game (GNU Go with one seed replays the same game). Each game's seed is derived
from (seed, game index) alone, so the games do not depend on ``workers``.

``play_expert_games`` is pure apart from the engine processes;
``generate_games`` also writes SGF files and the train/test position tables.
"""
from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .board import BLACK, WHITE, action_to_gtp, color_of_player, make_game
from .dataset import positions_from_records, save_table, split_by_game
from .gtp_client import RESIGN, GtpClient, GtpTimeout, find_gnugo
from .record import GameRecord
from .sgf import read_sgf, write_sgf
from .workers import run_jobs

_WORKER: dict = {}


def game_seed(seed: int, index: int) -> int:
    """The GNU Go / numpy seed of game ``index`` (independent of the worker layout)."""
    return int(np.random.SeedSequence([int(seed), int(index)]).generate_state(1)[0] % (2**31 - 1))


def play_expert_game(client: GtpClient, seed: int, opening_moves: tuple[int, int] = (2, 4),
                     level: int | None = None) -> GameRecord:
    """One GNU Go self-play game on ``client``'s board size and komi.

    The first k ~ U{opening_moves} moves are uniformly random legal points off
    the first line; then GNU Go plays both sides until two passes, a
    resignation or OpenSpiel's length limit. The result is GNU Go's
    ``final_score`` (dead stones removed). A move OpenSpiel rejects (a
    superko difference) ends the game with result '' and info['end'] set.
    """
    n, komi = client.board_size, client.komi_value
    lo, hi = opening_moves
    if not 0 <= lo <= hi:
        raise ValueError(f"opening_moves must be (lo, hi) with 0 <= lo <= hi, got {opening_moves}")
    rng = np.random.default_rng(seed)
    game = make_game(n, komi)
    state = game.new_initial_state()
    client.clear_board()
    client.set_random_seed(seed)
    record = GameRecord(board_size=n, komi=komi, black=client.name, white=client.name,
                        info={"seed": seed, "level": level, "opening_moves": 0})
    for _ in range(int(rng.integers(lo, hi + 1))):
        rows_cols = [divmod(a, n) for a in state.legal_actions() if a < n * n]
        inner = [r * n + c for r, c in rows_cols if 0 < r < n - 1 and 0 < c < n - 1] or \
                [r * n + c for r, c in rows_cols]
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


def _init_worker(level: int, board_size: int, komi: float) -> None:
    _WORKER["client"] = GtpClient.gnugo(level=level, board_size=board_size, komi=komi, timeout=60.0)
    _WORKER["level"] = level


def _play_indexed(job: tuple[int, int, tuple[int, int]]) -> tuple[int, GameRecord]:
    index, seed, opening = job
    return index, play_expert_game(_WORKER["client"], seed, opening, _WORKER["level"])


def play_expert_games(n_games: int, level: int = 1, board_size: int = 9, komi: float = 7.5,
                      seed: int = 0, workers: int = 1, opening_moves: tuple[int, int] = (2, 4),
                      progress: Callable[[int, int], None] | None = None,
                      done: dict[int, GameRecord] | None = None,
                      on_game: Callable[[int, GameRecord], None] | None = None,
                      stall_seconds: float = 900.0) -> list[GameRecord]:
    """``n_games`` GNU Go self-play games, in game-index order, over ``workers`` processes.

    Args:
        progress: called as progress(games finished, n_games) after each game.
        done: games already played (index -> record), e.g. from a killed run: not replayed.
        on_game: called as on_game(index, record) as each new game finishes.
        stall_seconds: with several workers, give up (RuntimeError) when no game
            finishes for this long.
    """
    if n_games < 1:
        raise ValueError(f"n_games must be >= 1, got {n_games}")
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    find_gnugo()  # fail early with the install hint
    records: list[GameRecord | None] = [None] * n_games
    for i, rec in (done or {}).items():
        if 0 <= i < n_games:
            records[i] = rec
    jobs = [(i, game_seed(seed, i), tuple(opening_moves)) for i in range(n_games) if records[i] is None]
    finished = n_games - len(jobs)

    def collect(i: int, rec: GameRecord) -> None:
        nonlocal finished
        records[i] = rec
        finished += 1
        if on_game:
            on_game(i, rec)
        if progress:
            progress(finished, n_games)

    run_jobs(jobs, _play_indexed, collect, workers=workers, initializer=_init_worker,
             initargs=(level, board_size, komi), close=lambda: _WORKER.pop("client").close(),
             stall_seconds=stall_seconds, what="expert game")
    return records


def generate_games(n_games: int, level: int, board_size: int, komi: float, seed: int, workers: int,
                   out_dir: str | Path, opening_moves: tuple[int, int] = (2, 4),
                   test_fraction: float = 0.2, progress: Callable[[int, int], None] | None = None,
                   opening_in_tables: bool = True) -> dict:
    """Play expert games and write ``out_dir``/sgf/game_XXXXX.sgf, train.npz and test.npz.

    Each SGF is written (atomically) as its game ends; a rerun after a kill
    reads the SGFs of the same board size and komi back and plays only the
    missing games (each game depends on (seed, index) only, so the result is
    the same as an uninterrupted run). ``opening_in_tables=False`` leaves the
    random opening moves out of the tables (``positions_from_records``). Games without a usable result
    (OpenSpiel rejected a move) are kept as SGF but left out of the tables.
    Returns a summary: counts, seconds, games/s (of the games played now),
    Black's win rate, mean length, and the paths written.
    """
    out = Path(out_dir)
    sgf_dir = out / "sgf"
    done: dict[int, GameRecord] = {}
    for path in sorted(sgf_dir.glob("game_*.sgf")) if sgf_dir.is_dir() else []:
        try:
            rec = read_sgf(path)
            index = int(path.stem.split("_")[1])
        except ValueError:
            continue  # a corrupt leftover is simply played again
        if (rec.board_size, rec.komi, rec.info.get("seed"), rec.info.get("level")) == \
                (board_size, komi, game_seed(seed, index), level):
            done[index] = rec
    start = time.perf_counter()
    records = play_expert_games(n_games, level, board_size, komi, seed, workers, opening_moves, progress,
                                done=done, on_game=lambda i, rec: write_sgf(sgf_dir / f"game_{i:05d}.sgf", rec))
    seconds = time.perf_counter() - start
    played = n_games - len([i for i in done if i < n_games])
    usable = [i for i, r in enumerate(records) if r.result]
    table = positions_from_records([records[i] for i in usable], usable, skip_opening=not opening_in_tables)
    train, test = split_by_game(table, test_fraction, seed)
    save_table(out / "train.npz", train)
    save_table(out / "test.npz", test)
    winners = np.array([records[i].winner for i in usable])
    return {
        "n_games": n_games,
        "n_usable_games": len(usable),
        "n_positions_train": len(train),
        "n_positions_test": len(test),
        "n_games_resumed": n_games - played,
        "seconds": seconds,
        "games_per_second": played / seconds if played else float("nan"),
        "black_win_rate": float(np.mean(winners == BLACK)) if len(usable) else float("nan"),
        "white_win_rate": float(np.mean(winners == WHITE)) if len(usable) else float("nan"),
        "mean_moves": float(np.mean([len(r.moves) for r in records])),
        "paths": {"sgf": str(out / "sgf"), "train": str(out / "train.npz"), "test": str(out / "test.npz")},
    }
