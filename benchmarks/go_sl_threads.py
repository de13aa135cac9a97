"""p_sigma's training (``pglab.go.training.sl.fit_sl``) at 1 and 2 torch threads, interleaved in one run.

    OMP_WAIT_POLICY=PASSIVE python benchmarks/go_sl_threads.py [--table data/go/expert/train.npz]
        [--positions 8000] [--rounds 3]

``OMP_WAIT_POLICY=PASSIVE`` is what experiments/go_sl.py sets before torch
loads (idle OpenMP threads sleep); without it they spin, which on a loaded
machine made the 2-thread epoch ~6x slower than the 1-thread one.

On ``--positions`` positions of the expert train table (or random planes of
the same shape when it is missing), one epoch of the go_sl network is timed
at 1 thread, then at 2, ``--rounds`` times alternately; each thread count's
best round counts (load from other processes hits both alike). Printed: the
seconds per epoch of both and their ratio 1 / 2 threads. Then two trainings
at 2 threads from the same seed (``--check-positions`` positions, 1 epoch):
whether their weights are bit-identical (the stage's results must not
depend on the run), and whether they equal the 1-thread weights (they need
not: a reduction split over two threads adds in another order).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

from pglab.go.models.networks import PolicyNet
from pglab.go.training.sl import SLConfig, fit_sl


def load_planes(path: Path, positions: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    if path.is_file():
        from pglab.go.training.positions import load_table

        table = load_table(path)
        index = np.random.default_rng(seed).permutation(len(table))[:positions]
        table = table.subset(np.sort(index))
        return table.features(), table.moves
    print(f"{path} missing: random planes of the go_sl shape")
    rng = np.random.default_rng(seed)
    return rng.integers(0, 2, (positions, 16, 9, 9), dtype=np.uint8), rng.integers(0, 82, positions)


def train(x: np.ndarray, y: np.ndarray, threads: int, epochs: int = 1) -> tuple[float, PolicyNet]:
    """Seconds of ``epochs`` epochs of the go_sl network (params.yaml's default profile) at ``threads``."""
    torch.set_num_threads(threads)
    config = SLConfig(filters=64, layers=6, first_kernel=3, epochs=epochs, batch_size=256, lr=3e-3, seed=0)
    torch.manual_seed(0)
    net = PolicyNet(board_size=x.shape[-1], in_planes=x.shape[1], filters=64, layers=6, first_kernel=3)
    n_test = max(1, len(y) // 10)
    start = time.perf_counter()
    for _ in fit_sl(net, x[n_test:], y[n_test:], x[:n_test], y[:n_test], config):
        pass
    return time.perf_counter() - start, net


def same_weights(a: torch.nn.Module, b: torch.nn.Module) -> bool:
    sa, sb = a.state_dict(), b.state_dict()
    return all(torch.equal(sa[k], sb[k]) for k in sa)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--table", type=Path, default=Path("data/go/expert/train.npz"))
    parser.add_argument("--positions", type=int, default=8000)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--check-positions", type=int, default=3000)
    args = parser.parse_args()
    x, y = load_planes(args.table, args.positions)
    print(f"{len(y)} positions, planes {x.shape[1:]}; seconds per epoch (round by round)")
    best = {1: float("inf"), 2: float("inf")}
    for r in range(args.rounds):
        for threads in (1, 2):
            seconds, _ = train(x, y, threads)
            best[threads] = min(best[threads], seconds)
            print(f"  round {r}: {threads} thread(s) {seconds:7.2f} s", flush=True)
    print(f"best: 1 thread {best[1]:.2f} s, 2 threads {best[2]:.2f} s, ratio 1/2 threads {best[1] / best[2]:.2f}")

    xc, yc = x[: args.check_positions], y[: args.check_positions]
    _, first = train(xc, yc, 2)
    _, second = train(xc, yc, 2)
    _, single = train(xc, yc, 1)
    print(f"2 threads, two runs: weights bit-identical {same_weights(first, second)}")
    print(f"2 threads vs 1 thread: weights bit-identical {same_weights(first, single)}")


if __name__ == "__main__":
    main()
