"""Stage ``go_value`` as units of work: self-play chunks, two fits, one reduce (docs/DESIGN.md, "Units of work").

* ``one_per_game/<chunk>``: ``batch`` games of AlphaGo's value-data scheme
  (``value_data.one_per_game``), one position s_{U+1} each;
* ``all_positions/<chunk>``: every position of ``all_positions_chunk`` games
  of the same scheme (``value_data.all_positions``);
* ``floor/<chunk>``: ``floor.continuations`` games of p_rho from each of a
  few held-out test positions s_{U+1} (``value_floor.continuations``), for
  the noise floor E[1 - v*(s)^2] of the test MSE;
* ``fit/one_per_game``, ``fit/all_positions``: v_theta fit on one set's
  training games (``value_fit.fit_value``), with its clustered MSEs, the
  best constant's and the paired difference;
* ``fit/one_per_game/games=<n>``: the same fit on the first n training games
  of a seeded order (nested subsets), for the MSE against training games.
* ``fit/ablation/no_ownership``: with ``net.ownership_head``, the one-per-game
  fit again without the head (same data, seed and schedule): the ablation's
  row of what the auxiliary target buys (``ablation_rows``).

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
from typing import Any

import numpy as np
import torch

from pglab.errors import UserError
from pglab.executor import cached
from pglab.go.models.checkpoint import load_model
from pglab.go.models.networks import ValueNet, copy_trunk
from pglab.go.training.value_data import ValueSet, all_positions, concatenate, first_positions, one_per_game
from pglab.go.training.value_fit import ValueConfig, clustered_mean, constant_predictor, fit_value, predict
from pglab.go.training.value_floor import continuations, floor_terms, mean_ci, noise_floor
from pglab.units import StageWork, Unit, file_digest

DATASETS = ("one_per_game", "all_positions")
PAPER = {
    "one_per_game": {"train_mse": 0.226, "test_mse": 0.234},
    "all_positions": {"train_mse": 0.19, "test_mse": 0.37},
    "positions": 30_000_000,
    "source": "Silver et al. 2016 (19x19; all positions = KGS games)",
}
"""AlphaGo's phase-3 anchors: MSE train/test 0.19/0.37 on all positions of KGS games vs 0.226/0.234 on one per game."""
PERSPECTIVE = "player to move"
BINS = 4
MIN_GAMES_FOR_VALIDATION = 4
_DATASET_STREAM = {"one_per_game": 1, "all_positions": 2, "floor": 3}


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


def play_chunk(
    dataset: str,
    sl_path: str,
    rl_path: str,
    games: int,
    first_game: int,
    board_size: int,
    komi: float,
    u_max: int,
    seed: int,
) -> ValueSet:
    """One unit: ``games`` games of the value-data scheme, one or all positions each (planes uint8)."""
    sigma, rho = _policy(sl_path), _policy(rl_path)
    play = one_per_game if dataset == "one_per_game" else all_positions
    return play(rho, sigma, games, board_size, komi, u_max, seed, first_game=first_game, bins=BINS)


def _chunk_unit(
    dataset: str,
    chunk: int,
    chunk_games: int,
    games: int,
    section: dict,
    seed: int,
    board_size: int,
    komi: float,
    sl_path: Path,
    rl_path: Path,
) -> Unit:
    first = chunk * chunk_games
    return Unit(
        f"{dataset}/{chunk:04d}",
        play_chunk,
        (
            dataset,
            str(sl_path),
            str(rl_path),
            games,
            first,
            board_size,
            komi,
            int(section["u_max"]),
            chunk_seed(seed, dataset, chunk),
        ),
        reads=(sl_path, rl_path),
        meta={"dataset": dataset, "games": games},
    )


def one_per_game_units(
    section: dict, seed: int, board_size: int, komi: float, sl_path: Path, rl_path: Path
) -> list[Unit]:
    """``games`` games in chunks of ``batch`` (the last one shorter)."""
    total, batch = int(section["games"]), int(section["batch"])
    return [
        _chunk_unit(
            "one_per_game",
            chunk,
            batch,
            min(batch, total - chunk * batch),
            section,
            seed,
            board_size,
            komi,
            sl_path,
            rl_path,
        )
        for chunk in range(math.ceil(total / batch))
    ]


def all_positions_units(
    first_chunk: int, chunks: int, section: dict, seed: int, board_size: int, komi: float, sl_path: Path, rl_path: Path
) -> list[Unit]:
    size = all_positions_chunk(section)
    return [
        _chunk_unit("all_positions", chunk, size, size, section, seed, board_size, komi, sl_path, rl_path)
        for chunk in range(first_chunk, first_chunk + chunks)
    ]


def generation_units(
    section: dict, seed: int, board_size: int, komi: float, sl_path: Path, rl_path: Path
) -> list[Unit]:
    """The first wave: every one-per-game chunk and the all-positions chunks planned for ``games`` positions."""
    planned = all_positions_chunks_for(int(section["games"]), section, board_size)
    return one_per_game_units(section, seed, board_size, komi, sl_path, rl_path) + all_positions_units(
        0, planned, section, seed, board_size, komi, sl_path, rl_path
    )


def value_sets(
    section: dict,
    seed: int,
    board_size: int,
    komi: float,
    sl_path: Path,
    rl_path: Path,
    run: Callable[[list[Unit]], dict],
) -> dict[str, ValueSet]:
    """Both position sets, played by ``run(units) -> results by key`` (the stage's executor).

    The all-positions set is cut to the one-per-game set's size; chunks are
    added (next indices) until enough positions are there.
    """
    first = generation_units(section, seed, board_size, komi, sl_path, rl_path)
    results = run(first)
    one = concatenate([results[u.key] for u in first if u.meta["dataset"] == "one_per_game"])
    parts = [results[u.key] for u in first if u.meta["dataset"] == "all_positions"]
    while sum(len(part) for part in parts) < len(one):
        missing = len(one) - sum(len(part) for part in parts)
        more = all_positions_units(
            len(parts),
            all_positions_chunks_for(missing, section, board_size),
            section,
            seed,
            board_size,
            komi,
            sl_path,
            rl_path,
        )
        extra = run(more)
        parts += [extra[u.key] for u in more]
    return {"one_per_game": one, "all_positions": first_positions(concatenate(parts), len(one))}


def _squared_errors(v: np.ndarray, z: np.ndarray) -> np.ndarray:
    return (np.asarray(z, np.float64) - np.asarray(v, np.float64)) ** 2


def fit_value_net(
    train: ValueSet,
    test: ValueSet,
    net_config: dict,
    train_config: dict,
    seed: int,
    board_size: int,
    trunk_from: str | None = None,
) -> dict:
    """One unit: v_theta fit on ``train`` (per-epoch train/test MSE), then its clustered MSEs on both sets.

    With ``validation_fraction`` > 0 that share of the training games picks
    the epoch (early stopping) and the rest is fitted; the constant predictor
    c = mean z over all training games. Returns the weights (numpy, by name),
    the net's config, the per-epoch history, v on the test positions, the
    final MSEs with 95% intervals clustered by game, the constant's test MSE
    and the paired difference MSE_net - MSE_const (same test positions).
    A training set of fewer than ``MIN_GAMES_FOR_VALIDATION`` games (the
    all-positions set of a tiny run) is fitted whole, to the last epoch.
    ``trunk_from``: p_sigma's checkpoint, whose convolutions start the fit
    (``networks.copy_trunk``); None: a random initialisation.
    """
    torch.manual_seed(seed)
    colour = bool(net_config.get("colour_plane", False))
    net = ValueNet(board_size=board_size, in_planes=train.planes.shape[1], **net_config)
    if trunk_from is not None:
        copy_trunk(net, _policy(trunk_from))
    config = ValueConfig(**train_config, seed=seed)
    fitted, val = train, None
    if config.validation_fraction > 0 and len(np.unique(train.game)) >= MIN_GAMES_FOR_VALIDATION:
        fitted, val = train.split_by_game(config.validation_fraction, seed + 1)
    x_test = test.inputs(colour)
    history = list(
        fit_value(
            net,
            fitted.inputs(colour),
            fitted.z,
            x_test,
            test.z,
            config,
            None if val is None else val.inputs(colour),
            None if val is None else val.z,
            fitted.ownership if net.ownership_head else None,
        )
    )
    net.eval()
    v_test = predict(net, x_test)
    v_test_symmetric = predict(net, x_test, symmetries=True)
    const_value = constant_predictor(train.z)
    err_net, err_const = _squared_errors(v_test, test.z), _squared_errors(np.full(len(test), const_value), test.z)
    err_fitted = _squared_errors(predict(net, fitted.inputs(colour)), fitted.z)
    # the same comparison on the positions it was fitted to: a net that cannot beat the constant there learned nothing
    train_gain = clustered_mean(err_fitted - _squared_errors(np.full(len(fitted), const_value), fitted.z), fitted.game)
    return {
        "state_dict": {key: value.detach().numpy().copy() for key, value in net.state_dict().items()},
        "config": dict(net.config),
        "history": history,
        "test_v": v_test,
        "test_v_symmetric": v_test_symmetric,
        "train_games": int(len(np.unique(train.game))),
        "mse_train": clustered_mean(err_fitted, fitted.game),
        "mse_test": clustered_mean(err_net, test.game),
        "constant": const_value,
        "mse_constant": clustered_mean(err_const, test.game),
        "gain_over_constant": clustered_mean(err_net - err_const, test.game),
        "train_gain_over_constant": train_gain,
        "fit_failed": fit_failed(train_gain),
    }


def fit_failed(train_gain: dict) -> bool:
    """A failed fit: the net's training MSE minus the constant's (paired on the fitted positions, 95% CI
    clustered by game) does not lie below 0, i.e. the fit ends within noise of predicting mean z.
    Its test numbers then measure an untrained net and are no evidence (the claims say "not measured")."""
    upper = train_gain["hi"]
    return not (upper == upper and upper < 0.0)


def split_sets(sets: dict[str, ValueSet], section: dict, seed: int) -> dict[str, tuple[ValueSet, ValueSet]]:
    """(train, test) of each set, split by game."""
    return {name: sets[name].split_by_game(section["test_fraction"], seed) for name in DATASETS}


def curve_sizes(train_games: int, fractions: list[float]) -> list[int]:
    """Training games of the smaller fits of the curve (>= 4 each: a validation split needs 2).

    The full set is the main fit.
    """
    return sorted({n for fraction in fractions if 4 <= (n := int(round(fraction * train_games))) < train_games})


def nested_subset(train: ValueSet, games: int, seed: int) -> ValueSet:
    """The positions of the first ``games`` games of one seeded order of the training games (nested in ``games``)."""
    order = np.random.default_rng([int(seed), 4]).permutation(np.unique(train.game))
    return train.subset(np.flatnonzero(np.isin(train.game, order[:games])))


def fit_units(
    splits: dict[str, tuple[ValueSet, ValueSet]], section: dict, seed: int, board_size: int, sl_path: Path
) -> list[Unit]:
    """One fit per dataset and per smaller curve size, same net config and schedule, stored one by one.

    With ``trunk_from_sigma`` every fit starts from p_sigma's convolutions (and reads its checkpoint).
    """
    net, train = dict(section["net"]), dict(section["train"])
    trunk = str(sl_path) if section.get("trunk_from_sigma") else None
    reads = (sl_path,) if trunk else ()
    units = [
        Unit(
            f"fit/{name}",
            fit_value_net,
            (train_set, test_set, net, train, seed, board_size, trunk),
            reads=reads,
            meta={"dataset": name},
        )
        for name, (train_set, test_set) in splits.items()
    ]
    train_set, test_set = splits["one_per_game"]
    if net.get("ownership_head"):
        # the ablation: the same fit (data, seed, schedule) without the auxiliary head
        units.append(
            Unit(
                "fit/ablation/no_ownership",
                fit_value_net,
                (train_set, test_set, {**net, "ownership_head": False}, train, seed, board_size, trunk),
                reads=reads,
                meta={"dataset": "ablation"},
            )
        )
    for n in curve_sizes(len(np.unique(train_set.game)), section["curve"]):
        units.append(
            Unit(
                f"fit/one_per_game/games={n}",
                fit_value_net,
                (nested_subset(train_set, n, seed), test_set, net, train, seed, board_size, trunk),
                reads=reads,
                meta={"dataset": "curve", "games": n},
            )
        )
    return units


def net_from(fit: dict) -> ValueNet:
    """The fitted v_theta of a fit unit's result, in eval mode."""
    net = ValueNet(**fit["config"])
    net.load_state_dict({key: torch.from_numpy(value) for key, value in fit["state_dict"].items()})
    return net.eval()


def floor_positions(test: ValueSet, section: dict) -> ValueSet:
    """The held-out positions the floor continues: the first ``floor.positions`` of the test set, in game order."""
    return test.subset(np.arange(min(len(test), int(section["floor"]["positions"]))))


def floor_units(test: ValueSet, section: dict, seed: int, board_size: int, komi: float, rl_path: Path) -> list[Unit]:
    """Chunks of positions x continuations, about ``batch`` games at once, seeded from (seed, chunk)."""
    continuations = int(section["floor"]["continuations"])
    per_unit = max(1, int(section["batch"]) // continuations)
    moves = floor_positions(test, section).moves
    if moves is None:
        raise ValueError("the floor continues the one-per-game test positions: their set must keep the moves")
    return [
        Unit(
            f"floor/{chunk:04d}",
            play_continuations,
            (str(rl_path), moves[i : i + per_unit], continuations, board_size, komi, chunk_seed(seed, "floor", chunk)),
            reads=(rl_path,),
            meta={"dataset": "floor"},
        )
        for chunk, i in enumerate(range(0, len(moves), per_unit))
    ]


def play_continuations(
    rl_path: str, moves: np.ndarray, per_position: int, board_size: int, komi: float, seed: int
) -> np.ndarray:
    """One unit: z int8 (P, M) of p_rho's continuations from P positions (``value_floor.continuations``)."""
    return continuations(_policy(rl_path), moves, per_position, board_size, komi, seed, bins=BINS)


def excess_terms(v: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Per floor position, an unbiased estimate of (v(s) - v*(s))^2 from M continuations z (P, M).

    MSE - floor = E[(z - v)^2] - E[1 - v*^2] = E[(v - v*)^2] (z = ±1 with E[z | s] = v*), and with
    v_hat the mean of the M continuations, E[(v - v_hat)^2] = (v - v*)^2 + (1 - v*^2) / M, whose last
    term f_hat / M = (1 - v_hat^2) / (M - 1) estimates without bias (``floor_terms``). The held-out
    outcome z of the test game is not used: the M continuations say more about v* than its one game,
    so the interval of the excess is narrower than that of MSE_test - floor for the same estimand.
    """
    z = np.asarray(z, dtype=np.float64)
    v_hat = z.mean(1)
    return (np.asarray(v, np.float64)[: len(z)] - v_hat) ** 2 - floor_terms(z) / z.shape[1]


def floor_summary(test: ValueSet, fit: dict, z: np.ndarray) -> dict:
    """The floor, and the excess E[(v - v*)^2] of v_theta over it on the floor's positions (``excess_terms``).

    ``excess_one_game`` is the same estimand from each position's one test game, MSE_net - floor paired
    on the floor's positions: the wider interval the stage reported before.
    """
    rows = len(z)
    one_game = _squared_errors(fit["test_v"][:rows], test.z[:rows]) - floor_terms(z)
    return {
        "floor": noise_floor(z),
        "excess": mean_ci(excess_terms(fit["test_v"], z)),
        "excess_one_game": mean_ci(one_game),
        "v_hat": z.astype(np.float64).mean(1).round(6).tolist(),
    }


ABLATION = {
    "v_theta": "v_theta as params give it",
    "no_ownership": "the same fit without the ownership head",
    "symmetric": "v_theta averaged over the 8 board symmetries",
    "half_games": "v_theta fitted on half the training games",
    "constant": "the best constant, mean z of the training games",
}
"""The ablation's rows (``ablation_rows``), each one change from v_theta."""


def ablation_rows(fits: dict[str, dict], test: ValueSet, z: np.ndarray) -> list[dict]:
    """One row per variant of v_theta present: test MSE, the paired difference to v_theta, the excess.

    Every row is measured on the one fixed test set (MSE and the difference to v_theta clustered by
    game, the same positions for every row) and on the floor's positions (the excess, ``excess_terms``),
    so a row minus another is a paired comparison.
    """
    main = fits["one_per_game"]
    predictions = {"v_theta": main["test_v"]}
    if "ablation/no_ownership" in fits:
        predictions["no_ownership"] = fits["ablation/no_ownership"]["test_v"]
    predictions["symmetric"] = main["test_v_symmetric"]
    half = round(0.5 * main["train_games"])
    for key, fit in fits.items():
        if key.startswith("one_per_game/games=") and fit["train_games"] == half:
            predictions["half_games"] = fit["test_v"]
    predictions["constant"] = np.full(len(test), main["constant"])
    err_main = _squared_errors(main["test_v"], test.z)
    rows = []
    for name, v in predictions.items():
        err = _squared_errors(v, test.z)
        rows.append(
            {
                "variant": name,
                "what": ABLATION[name],
                "mse_test": clustered_mean(err, test.game),
                "minus_v_theta": clustered_mean(err - err_main, test.game),
                "excess_over_floor": mean_ci(excess_terms(v, z)),
            }
        )
    return rows


def curve_rows(fits: dict[str, dict]) -> list[dict]:
    """plots/go_value/mse_vs_games.csv: test MSE (one per game) with its CI per number of training games."""
    points = [
        fit_result for key, fit_result in fits.items() if key == "one_per_game" or key.startswith("one_per_game/games=")
    ]
    return [
        {
            "games": fit_result["train_games"],
            "mse": fit_result["mse_test"]["value"],
            "lo": fit_result["mse_test"]["lo"],
            "hi": fit_result["mse_test"]["hi"],
        }
        for fit_result in sorted(points, key=lambda f: f["train_games"])
    ]


def dataset_summary(s: ValueSet, train: ValueSet, test: ValueSet, fit: dict) -> dict:
    """What the metrics file says of one dataset and its fit."""
    return {
        "mse_train": fit["mse_train"],
        "mse_test": fit["mse_test"],
        "mse_constant": fit["mse_constant"],
        "constant": fit["constant"],
        "gain_over_constant": fit["gain_over_constant"],
        "train_gain_over_constant": fit["train_gain_over_constant"],
        "fit_failed": fit["fit_failed"],
        "gap": fit["mse_test"]["value"] - fit["mse_train"]["value"],
        "positions": len(s),
        "positions_train": len(train),
        "positions_test": len(test),
        "games": int(len(np.unique(s.game))),
        "games_played": s.games_played,
        "games_dropped": s.dropped,
        "mean_z": float(s.z.mean()),
        "history": [{key: value for key, value in r.items() if key != "seconds"} for r in fit["history"]],
    }


def failed_fit_warnings(summary: dict) -> list[str]:
    """One line per dataset whose fit failed (:func:`fit_failed`), for the driver to print."""
    return [
        f"the {name} value net's fit failed: its training MSE minus the constant's is "
        f"{summary[name]['train_gain_over_constant']['value']:+.3f}, 95% CI upper end "
        f"{summary[name]['train_gain_over_constant']['hi']:+.3f} (not below 0); its claims read 'not measured'"
        for name in DATASETS
        if summary[name]["fit_failed"]
    ]


def mse_rows(fits: dict[str, dict]) -> list[dict]:
    """plots/go_value/mse.csv: train/test MSE per dataset and epoch."""
    return [
        {
            "dataset": name,
            "epoch": r["epoch"],
            "train_mse": r["train_mse"],
            "test_mse": r["test_mse"],
            "seconds": r["seconds"],
        }
        for name in DATASETS
        for r in fits[name]["history"]
    ]


def _interval(d: dict, n_key: str = "games") -> dict:
    return {"value": d["value"], "lo": d["lo"], "hi": d["hi"], "n": d[n_key]}


def headline(summary: dict, floor: dict, board_size: int, komi: float, checkpoint: str) -> dict:
    """The stage's headline: final MSEs, their clustered CIs, the floor, the constant, the gaps, the sizes."""
    one, allp = summary["one_per_game"], summary["all_positions"]
    return {
        "value_mse_floor": _interval(floor["floor"], "n"),
        "value_mse_test_one_per_game": _interval(one["mse_test"]),
        "value_mse_constant": _interval(one["mse_constant"]),
        "value_mse_excess_over_floor": _interval(floor["excess"], "n"),
        "value_mse_gain_over_constant": _interval(one["gain_over_constant"]),
        "floor_continuations": floor["floor"]["continuations"],
        "value_mse_train_one_per_game": one["mse_train"]["value"],
        "value_mse_train_all_positions": allp["mse_train"]["value"],
        "value_mse_test_all_positions": allp["mse_test"]["value"],
        "value_mse_ci": {
            name: {
                "train": [summary[name]["mse_train"]["lo"], summary[name]["mse_train"]["hi"]],
                "test": [summary[name]["mse_test"]["lo"], summary[name]["mse_test"]["hi"]],
            }
            for name in DATASETS
        },
        "fit_failed": {name: summary[name]["fit_failed"] for name in DATASETS},
        "gap_one_per_game": one["gap"],
        "gap_all_positions": allp["gap"],
        "positions": one["positions"],
        "games_one_per_game": one["games"],
        "games_all_positions": allp["games"],
        "board_size": board_size,
        "komi": komi,
        "perspective": PERSPECTIVE,
        "checkpoint": checkpoint,
        "paper": PAPER,
        "ci": "95% intervals: MSE +- 1.96 standard errors clustered by game; the floor and the excess over it:"
        " +- 1.96 sd / sqrt(positions) over independent held-out positions; the excess E[(v - v*)^2] from the"
        " continuations, (v - v_hat)^2 - f_hat / M (value_units.excess_terms)",
    }


TRUNK_SHAPE = ("filters", "layers", "first_kernel")
"""What ``trunk_from_sigma`` copies must have p_sigma's shape."""


def load_policies(section: dict, sl_path: Path, rl_path: Path) -> tuple[Any, Any]:
    """p_sigma and p_rho, checked before any game: the same architecture, and p_sigma's trunk shape when
    ``trunk_from_sigma`` copies it (the error names the dotted key)."""
    sigma: Any = load_model(sl_path, "policy")
    rho: Any = load_model(rl_path, "policy")
    if rho.config != sigma.config:
        raise ValueError(f"{rl_path} and {sl_path} have different architectures: re-run go_rl")
    if section["trunk_from_sigma"]:
        for key in TRUNK_SHAPE:
            if section["net"][key] != sigma.config[key]:
                raise UserError(
                    f"go_value.net.{key} is {section['net'][key]}, but trunk_from_sigma needs p_sigma's "
                    f"{sigma.config[key]}",
                    sl_path,
                    f"set go_value.net.{key}: {sigma.config[key]} or trunk_from_sigma: false",
                )
    return sigma, rho


def checkpoint_meta(stage: str, seed: int, name: str, komi: float, fit: dict) -> dict:
    """The meta of a fitted value net's checkpoint: what its output means and which planes it reads."""
    return {
        "stage": stage,
        "seed": seed,
        "dataset": name,
        "perspective": PERSPECTIVE,
        "output": "tanh in [-1, 1]: expected outcome z for the player to move in the position",
        "features": "pglab.go.models.features.encode_batch(bins=4, colour=net.colour_plane): p_sigma's planes"
        " (+ the colour to play)",
        "komi": komi,
        "mse_train": fit["mse_train"]["value"],
        "mse_test": fit["mse_test"]["value"],
    }


def history_steps(fit: dict) -> list[tuple[int, dict[str, float]]]:
    """A fit's per-epoch MLflow metrics as (epoch, metrics)."""
    return [
        (rec["epoch"], {"go/value_mse_train": rec["train_mse"], "go/value_mse_test": rec["test_mse"]})
        for rec in fit["history"]
    ]


def headline_metrics(head: dict) -> dict[str, float]:
    """The parent run's metrics: every number of the headline (an interval by its value) as ``go/<key>``."""
    return {
        f"go/{key}": value["value"] if isinstance(value, dict) else value
        for key, value in head.items()
        if isinstance(value, float) or (isinstance(value, dict) and "value" in value)
    }


def work(params: dict) -> StageWork:
    """Units per kind that ``params`` plan (the all-positions chunks as first planned; a shortfall adds some)."""
    section = params["go_value"]
    board_size = int(params["go_expert_data"]["board_size"])
    policy, value = params["go_sl"]["sl"], section["net"]
    games = int(section["games"])
    # multiply-adds per position: filters^2 x layers x points (self-play runs the policy nets, a fit the value net)
    play = policy["filters"] ** 2 * policy["layers"] * board_size**2
    fit = value["filters"] ** 2 * value["layers"] * board_size**2 * section["train"]["epochs"] * games
    # planned from the expected sizes: the test set's games and the training games (drops are few)
    test_games = max(1, round(section["test_fraction"] * games))
    continuations = int(section["floor"]["continuations"])
    floor_chunks = math.ceil(
        min(test_games, int(section["floor"]["positions"])) / max(1, int(section["batch"]) // continuations)
    )
    curve = len(curve_sizes(games - test_games, section["curve"]))
    return StageWork(
        {
            "one_per_game": math.ceil(games / int(section["batch"])),
            "all_positions": all_positions_chunks_for(games, section, board_size),
            "floor": floor_chunks,
            "fit": len(DATASETS) + curve + int(bool(value.get("ownership_head"))),  # + the ablation's refit
        },
        size_by_kind={
            "one_per_game": play * section["batch"],
            "all_positions": play,
            "floor": play * max(1, int(section["batch"]) // continuations) * continuations // 2,
            "fit": fit,
        },
    )
