"""v_theta from a random start beside v_theta started from p_sigma's convolutions, test MSE by training games.

    python benchmarks/go_value_trunk.py [--games 8000] [--data-seed 99] [--test-games 1500] [--sizes 1300 5400]

Plays ``--games`` games of the value-data scheme (go_value's one position per
game, seeded by ``--data-seed``, p_sigma / p_rho of the committed run: data/go/{sl,rl}), holds out the
last ``--test-games`` games' positions as one test set, and fits on the first
n of the rest for each n in ``--sizes``:

* random: the default profile's net (params.yaml go_value.net), random start;
* random, p_sigma's shape: the same net as p_sigma (no transfer);
* from p_sigma: p_sigma's shape, convolutions copied (``networks.copy_trunk``).

Each fit is go_value's unit (``value_units.fit_value_net``, params.yaml's
schedule, early stopping on its own validation games). Printed per fit: test
MSE with its 95% interval (clustered by game), the constant predictor's, the
CPU seconds; and the paired difference from p_sigma minus random on the same
test positions. A measurement of quality, not of speed: it runs on any load.
"""

from __future__ import annotations

import argparse
import time
from multiprocessing import Pool
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
SL, RL = ROOT / "data/go/sl/sl_policy.pt", ROOT / "data/go/rl/rl_policy.pt"
CHUNK = 64


def play(job: tuple[int, int]):
    import torch

    from pglab.go.training.value_units import chunk_seed, play_chunk

    data_seed, chunk = job
    torch.set_num_threads(1)
    seed = chunk_seed(data_seed, "one_per_game", chunk)
    return play_chunk("one_per_game", str(SL), str(RL), CHUNK, chunk * CHUNK, 9, 7.5, 50, seed)


def fit(job):
    import torch

    from pglab.go.training.value_units import fit_value_net

    torch.set_num_threads(1)
    name, train, test, net, schedule, seed, trunk = job
    start = time.process_time()
    result = fit_value_net(train, test, net, schedule, seed, 9, trunk)
    return name, len(train), seed, result, time.process_time() - start


def played_split(games: int, data_seed: int, test_games: int, workers: int):
    """``games`` games of the value-data scheme on ``workers`` processes: (the last ``test_games`` games'
    positions as the test set, the rest in game order)."""
    from pglab.go.training.value_data import concatenate

    start = time.perf_counter()
    with Pool(workers) as pool:
        positions = concatenate(pool.map(play, [(data_seed, chunk) for chunk in range(games // CHUNK)]))
    print(f"{len(positions)} positions from {games} games in {time.perf_counter() - start:.0f} s")
    played = np.unique(positions.game)
    is_test = np.isin(positions.game, played[-test_games:])
    return positions.subset(np.flatnonzero(is_test)), positions.subset(np.flatnonzero(~is_test))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--games", type=int, default=8000, help="value-data games to play")
    parser.add_argument("--data-seed", type=int, default=99, help="seed of the games (go_value's chunk seeds)")
    parser.add_argument("--test-games", type=int, default=1500, help="the last games' positions form the test set")
    parser.add_argument("--sizes", type=int, nargs="+", default=[1300, 5400], help="training positions per fit")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0], help="seeds of each fit")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()

    from pglab.go.models.checkpoint import load_model
    from pglab.go.training.value_fit import clustered_mean

    section = yaml.safe_load((ROOT / "params.yaml").read_text())["go_value"]
    sigma = load_model(SL, "policy").config
    shaped = {**section["net"], **{key: sigma[key] for key in ("filters", "layers", "first_kernel")}}
    test, rest = played_split(args.games, args.data_seed, args.test_games, args.workers)
    variants = {
        "random": (section["net"], None),
        "random, p_sigma's shape": (shaped, None),
        "from p_sigma": (shaped, str(SL)),
    }
    jobs = [
        (name, rest.subset(np.arange(min(n, len(rest)))), test, net, section["train"], seed, trunk)
        for n in args.sizes
        for seed in args.seeds
        for name, (net, trunk) in variants.items()
    ]
    with Pool(args.workers) as pool:
        done = pool.map(fit, jobs)
    print(f"\ntest set: {len(test)} positions (one per game); floor: go_value's value_mse_floor\n")
    print(f"{'v_theta':26s} {'train':>6s} {'seed':>4s} {'test MSE [95%]':>24s} {'constant':>9s} {'CPU s':>6s}")
    by_key = {}
    for name, n, seed, result, seconds in done:
        mse = result["mse_test"]
        by_key[name, n, seed] = result
        print(
            f"{name:26s} {n:6d} {seed:4d} {mse['value']:9.4f} [{mse['lo']:.4f}, {mse['hi']:.4f}]"
            f" {result['mse_constant']['value']:9.4f} {seconds:6.0f}"
        )
    print("\npaired on the same test positions: MSE from p_sigma - MSE random (default net) [95%]")
    for n in sorted({n for _, n, _ in by_key}):
        for seed in args.seeds:
            ours, base = by_key["from p_sigma", n, seed], by_key["random", n, seed]
            diff = clustered_mean((test.z - ours["test_v"]) ** 2 - (test.z - base["test_v"]) ** 2, test.game)
            print(
                f"  {n:6d} training positions, seed {seed}: {diff['value']:+.4f} [{diff['lo']:+.4f}, {diff['hi']:+.4f}]"
            )


if __name__ == "__main__":
    main()
