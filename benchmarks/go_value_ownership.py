"""v_theta with and without KataGo's ownership head, by training games, on one fixed test set.

    python benchmarks/go_value_ownership.py [--games 5500] [--data-seed 99] [--test-games 1500] [--sizes 1300 4000]

Plays ``--games`` games of go_value's value-data scheme (one position per game,
seeded by ``--data-seed``, p_sigma / p_rho of the run in data/go/{sl,rl}),
holds out the last ``--test-games`` games' positions as one test set and fits
go_value's unit (``value_units.fit_value_net``, params.yaml's net and schedule)
on the first n of the rest for each n in ``--sizes``, with the ownership head
(``go_value.net.ownership_head: true``) and without. Printed per fit: test MSE
[95%, clustered by game], the same net averaged over the 8 symmetries, the
constant's, CPU seconds; then the paired differences on the same test
positions (head minus none; more games minus fewer). It measures quality, not
speed, so it runs on any load; what it printed chose go_value's defaults
(docs/DESIGN.md, phase 3).
"""

from __future__ import annotations

import argparse
from multiprocessing import Pool

import numpy as np
import yaml
from go_value_trunk import ROOT, fit, played_split  # the same games and fit unit as the trunk benchmark


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--games", type=int, default=5500, help="value-data games to play")
    parser.add_argument("--data-seed", type=int, default=99, help="seed of the games (go_value's chunk seeds)")
    parser.add_argument("--test-games", type=int, default=1500, help="the last games' positions form the test set")
    parser.add_argument("--sizes", type=int, nargs="+", default=[1300, 4000], help="training positions per fit")
    parser.add_argument("--seed", type=int, default=0, help="seed of each fit")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()

    from pglab.go.training.value_fit import clustered_mean

    section = yaml.safe_load((ROOT / "params.yaml").read_text())["go_value"]
    test, rest = played_split(args.games, args.data_seed, args.test_games, args.workers)
    variants = {"ownership head": True, "no head": False}
    jobs = [
        (
            name,
            rest.subset(np.arange(min(n, len(rest)))),
            test,
            {**section["net"], "ownership_head": head},
            section["train"],
            args.seed,
            None,  # a random start (go_value's trunk_from_sigma: false)
        )
        for n in args.sizes
        for name, head in variants.items()
    ]
    with Pool(args.workers) as pool:
        done = pool.map(fit, jobs)
    print(f"\ntest set: {len(test)} positions (one per game)\n")
    print(f"{'v_theta':16s} {'train':>6s} {'test MSE [95%]':>24s} {'8 symmetries':>13s} {'constant':>9s} {'CPU s':>6s}")
    errors = {}
    for name, n, _, result, seconds in done:  # n: training positions, one per game
        mse = result["mse_test"]
        symmetric = float(np.mean((test.z - result["test_v_symmetric"]) ** 2))
        errors[name, n] = (test.z - result["test_v"]) ** 2
        print(
            f"{name:16s} {n:6d} {mse['value']:9.4f} [{mse['lo']:.4f}, {mse['hi']:.4f}] {symmetric:13.4f}"
            f" {result['mse_constant']['value']:9.4f} {seconds:6.0f}"
        )

    def paired(label: str, a, b) -> None:
        diff = clustered_mean(errors[a] - errors[b], test.game)
        print(f"  {label}: {diff['value']:+.4f} [{diff['lo']:+.4f}, {diff['hi']:+.4f}]")

    print("\npaired on the same test positions [95%]")
    sizes = sorted({n for _, n in errors})
    for n in sizes:
        paired(f"{n} games, ownership head - no head", ("ownership head", n), ("no head", n))
    for small, large in zip(sizes, sizes[1:]):
        for name in variants:
            paired(f"{name}, {large} - {small} games", (name, large), (name, small))


if __name__ == "__main__":
    main()
