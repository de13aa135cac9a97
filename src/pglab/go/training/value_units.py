"""Stage ``go_value`` as units of work: self-play chunks, two fits, one reduce (docs/DESIGN.md, "Units of work").

* ``one_per_game/<chunk>``: ``batch`` games of AlphaGo's value-data scheme
  (``value_data.one_per_game``), one position s_{U+1} each;
* ``all_positions/<chunk>``: every position of ``all_positions_chunk`` games
  of the same scheme (``value_data.all_positions``);
* ``fit/one_per_game``, ``fit/all_positions``: v_theta fit on one set's
  training games (``value_fit.fit_value``), with its clustered MSEs.

Each chunk's games are seeded from (seed, dataset, chunk index) only and
numbered by their place in the whole set, so the sets do not depend on the
executor or on the number of workers.  p_sigma and p_rho are loaded once per
worker (``pglab.executor.cached``, keyed by path and content digest).

The all-positions set must hold as many positions as the one-per-game set,
which is known only once that set is played.  Its chunks are planned from a
floor on the positions a game gives (``board_size**2 // 2``: games on N x N
last longer than N^2 / 2 moves here), in the same wave as the one-per-game
chunks; if they still fall short, the next chunk indices are played (more
waves).  The set is then the first positions in game order
(``value_data.first_positions``): whatever was planned, the same positions.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from pglab.executor import cached
from pglab.units import StageWork, Unit, file_digest

from pglab.go.models.checkpoint import load_model
from pglab.go.models.networks import ValueNet
from pglab.go.training.value_fit import ValueConfig, clustered_mse, fit_value
from pglab.go.training.value_data import ValueSet, all_positions, concatenate, first_positions, one_per_game

DATASETS = ("one_per_game", "all_positions")
PAPER = {"one_per_game": {"train_mse": 0.226, "test_mse": 0.234},
         "all_positions": {"train_mse": 0.19, "test_mse": 0.37},
         "positions": 30_000_000, "source": "Silver et al. 2016 (19x19; all positions = KGS games)"}
"""AlphaGo's phase-3 anchors: MSE train/test 0.19/0.37 on all positions of KGS games vs 0.226/0.234 on one per game."""
PERSPECTIVE = "player to move"
BINS = 4
_DATASET_STREAM = {"one_per_game": 1, "all_positions": 2}


def chunk_seed(seed: int, dataset: str, chunk: int) -> int:
    """The seed of one chunk's games: a function of (seed, dataset, chunk index) only."""
    return int(np.random.SeedSequence([int(seed), _DATASET_STREAM[dataset], int(chunk)]).generate_state(1)[0])


def all_positions_chunk(section: dict) -> int:
    """Games per all-positions chunk: few, since one game gives tens of positions (a function of params only)."""
    return max(2, min(int(section["batch"]), 16))


def positions_floor(board_size: int) -> int:
    """A floor on the positions one game of the scheme gives, to plan the all-positions chunks."""
    return max(1, board_size * board_size // 2)


def all_positions_chunks_for(positions: int, section: dict, board_size: int) -> int:
    """All-positions chunks expected to give at least ``positions`` positions."""
    return max(1, math.ceil(positions / (all_positions_chunk(section) * positions_floor(board_size))))


def _policy(path: str):
    """p_sigma or p_rho, loaded once per worker and checkpoint content."""
    return cached(("policy", path, file_digest(path)), lambda: load_model(path, "policy"))


def play_chunk(dataset: str, sl_path: str, rl_path: str, games: int, first_game: int, board_size: int,
               komi: float, u_max: int, seed: int) -> ValueSet:
    """One unit: ``games`` games of the value-data scheme, one or all positions each (planes uint8)."""
    sigma, rho = _policy(sl_path), _policy(rl_path)
    play = one_per_game if dataset == "one_per_game" else all_positions
    return play(rho, sigma, games, board_size, komi, u_max, seed, first_game=first_game, bins=BINS)


def _chunk_unit(dataset: str, chunk: int, chunk_games: int, games: int, section: dict, seed: int, board_size: int,
                komi: float, sl_path: Path, rl_path: Path) -> Unit:
    first = chunk * chunk_games
    return Unit(f"{dataset}/{chunk:04d}", play_chunk,
                (dataset, str(sl_path), str(rl_path), games, first, board_size, komi, int(section["u_max"]),
                 chunk_seed(seed, dataset, chunk)),
                reads=(sl_path, rl_path), meta={"dataset": dataset, "games": games})


def one_per_game_units(section: dict, seed: int, board_size: int, komi: float, sl_path: Path,
                       rl_path: Path) -> list[Unit]:
    """``games`` games in chunks of ``batch`` (the last one shorter)."""
    total, batch = int(section["games"]), int(section["batch"])
    return [_chunk_unit("one_per_game", c, batch, min(batch, total - c * batch), section, seed, board_size, komi,
                        sl_path, rl_path) for c in range(math.ceil(total / batch))]


def all_positions_units(first_chunk: int, chunks: int, section: dict, seed: int, board_size: int, komi: float,
                        sl_path: Path, rl_path: Path) -> list[Unit]:
    size = all_positions_chunk(section)
    return [_chunk_unit("all_positions", c, size, size, section, seed, board_size, komi, sl_path, rl_path)
            for c in range(first_chunk, first_chunk + chunks)]


def generation_units(section: dict, seed: int, board_size: int, komi: float, sl_path: Path,
                     rl_path: Path) -> list[Unit]:
    """The first wave: every one-per-game chunk and the all-positions chunks planned for ``games`` positions."""
    planned = all_positions_chunks_for(int(section["games"]), section, board_size)
    return (one_per_game_units(section, seed, board_size, komi, sl_path, rl_path)
            + all_positions_units(0, planned, section, seed, board_size, komi, sl_path, rl_path))


def value_sets(section: dict, seed: int, board_size: int, komi: float, sl_path: Path, rl_path: Path,
               run: Callable[[list[Unit]], dict]) -> dict[str, ValueSet]:
    """Both position sets, played by ``run(units) -> results by key`` (the stage's executor).

    The all-positions set is cut to the one-per-game set's size; chunks are
    added (next indices) until enough positions are there.
    """
    first = generation_units(section, seed, board_size, komi, sl_path, rl_path)
    results = run(first)
    one = concatenate([results[u.key] for u in first if u.meta["dataset"] == "one_per_game"])
    parts = [results[u.key] for u in first if u.meta["dataset"] == "all_positions"]
    while sum(len(p) for p in parts) < len(one):
        missing = len(one) - sum(len(p) for p in parts)
        more = all_positions_units(len(parts), all_positions_chunks_for(missing, section, board_size), section,
                                   seed, board_size, komi, sl_path, rl_path)
        extra = run(more)
        parts += [extra[u.key] for u in more]
    return {"one_per_game": one, "all_positions": first_positions(concatenate(parts), len(one))}


def fit_value_net(train: ValueSet, test: ValueSet, net_config: dict, train_config: dict, seed: int,
                  board_size: int) -> dict:
    """One unit: v_theta fit on ``train`` (per-epoch train/test MSE), then its clustered MSEs on both sets.

    Returns the weights (numpy, by name), the net's config, the per-epoch
    history and the final MSEs with 95% intervals clustered by game.
    """
    torch.manual_seed(seed)
    net = ValueNet(board_size=board_size, in_planes=train.planes.shape[1], **net_config)
    config = ValueConfig(**train_config, seed=seed)
    history = list(fit_value(net, train.planes, train.z, test.planes, test.z, config))
    net.eval()
    return {"state_dict": {k: v.detach().numpy().copy() for k, v in net.state_dict().items()},
            "config": dict(net.config), "history": history,
            "mse_train": clustered_mse(net, train.planes, train.z, train.game),
            "mse_test": clustered_mse(net, test.planes, test.z, test.game)}


def split_sets(sets: dict[str, ValueSet], section: dict, seed: int) -> dict[str, tuple[ValueSet, ValueSet]]:
    """(train, test) of each set, split by game."""
    return {name: sets[name].split_by_game(section["test_fraction"], seed) for name in DATASETS}


def fit_units(splits: dict[str, tuple[ValueSet, ValueSet]], section: dict, seed: int, board_size: int) -> list[Unit]:
    """One fit per dataset, same net config and schedule: they run in parallel and are stored one by one."""
    return [Unit(f"fit/{name}", fit_value_net, (train, test, dict(section["net"]), dict(section["train"]), seed,
                                                board_size), meta={"dataset": name})
            for name, (train, test) in splits.items()]


def net_from(fit: dict) -> ValueNet:
    """The fitted v_theta of a fit unit's result, in eval mode."""
    net = ValueNet(**fit["config"])
    net.load_state_dict({k: torch.from_numpy(v) for k, v in fit["state_dict"].items()})
    return net.eval()


def dataset_summary(s: ValueSet, train: ValueSet, test: ValueSet, fit: dict) -> dict:
    """What the metrics file says of one dataset and its fit."""
    return {"mse_train": fit["mse_train"], "mse_test": fit["mse_test"],
            "gap": fit["mse_test"]["value"] - fit["mse_train"]["value"],
            "positions": len(s), "positions_train": len(train), "positions_test": len(test),
            "games": int(len(np.unique(s.game))), "games_played": s.games_played, "games_dropped": s.dropped,
            "mean_z": float(s.z.mean()),
            "history": [{k: v for k, v in r.items() if k != "seconds"} for r in fit["history"]]}


def mse_rows(fits: dict[str, dict]) -> list[dict]:
    """plots/go_value/mse.csv: train/test MSE per dataset and epoch."""
    return [{"dataset": name, "epoch": r["epoch"], "train_mse": r["train_mse"], "test_mse": r["test_mse"],
             "seconds": r["seconds"]} for name in DATASETS for r in fits[name]["history"]]


def headline(summary: dict, board_size: int, komi: float, checkpoint: str) -> dict:
    """The stage's headline: final MSEs, their clustered CIs, the gaps, the sizes, the paper's anchors."""
    one, allp = summary["one_per_game"], summary["all_positions"]
    return {
        "value_mse_train_one_per_game": one["mse_train"]["value"],
        "value_mse_test_one_per_game": one["mse_test"]["value"],
        "value_mse_train_all_positions": allp["mse_train"]["value"],
        "value_mse_test_all_positions": allp["mse_test"]["value"],
        "value_mse_ci": {name: {"train": [summary[name]["mse_train"]["lo"], summary[name]["mse_train"]["hi"]],
                                "test": [summary[name]["mse_test"]["lo"], summary[name]["mse_test"]["hi"]]}
                         for name in DATASETS},
        "gap_one_per_game": one["gap"], "gap_all_positions": allp["gap"],
        "positions": one["positions"], "games_one_per_game": one["games"], "games_all_positions": allp["games"],
        "board_size": board_size, "komi": komi, "perspective": PERSPECTIVE,
        "checkpoint": checkpoint,
        "paper": PAPER,
        "ci": "95% intervals: MSE +- 1.96 standard errors clustered by game",
    }


def work(params: dict) -> StageWork:
    """Units per kind that ``params`` plan (the all-positions chunks as first planned; a shortfall adds some)."""
    section = params["go_value"]
    board_size = int(params["go_expert_data"]["board_size"])
    policy, value = params["go_sl"]["sl"], section["net"]
    # multiply-adds per position: filters^2 x layers x points (self-play runs the policy nets, a fit the value net)
    play = policy["filters"] ** 2 * policy["layers"] * board_size ** 2
    fit = value["filters"] ** 2 * value["layers"] * board_size ** 2 * section["train"]["epochs"] * section["games"]
    return StageWork({"one_per_game": math.ceil(int(section["games"]) / int(section["batch"])),
                      "all_positions": all_positions_chunks_for(int(section["games"]), section, board_size),
                      "fit": len(DATASETS)},
                     size_by_kind={"one_per_game": play * section["batch"], "all_positions": play, "fit": fit})
