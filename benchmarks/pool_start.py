"""What a stage's worker pool costs to start: spawned workers against workers forked from a server.

    python benchmarks/pool_start.py [--rounds 3] [--workers 2]

Each round starts, in a fresh interpreter that has imported torch (as a
stage driver has), a pool of ``--workers`` processes and runs one cheap call
per worker of a real unit module's function (go_value's ``chunk_seed``,
gradient_study's ``cell_key``): the cost is the workers' start and imports,
not the work. Two ways, alternating in every round so that both see the same
machine:

* ``spawn``: a ``ProcessPoolExecutor`` on spawned workers, the pool
  ``pglab.executor.processes`` had before; each worker imports torch and the
  unit's module itself.
* ``forkserver``: ``ProcessExecutor`` as the stages run it; its server
  imports them once and forks each worker.

Printed per way and module: the wall seconds from the pool's creation to the
last result, and the CPU seconds of the whole process tree (driver, server,
workers; read with psutil while they are alive), then the ratios.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time

UNITS = {
    "go_value": ("pglab.go.training.value_units", "chunk_seed", (0, "one_per_game", 1)),
    "gradient_study": ("pglab.studies.gradient", "cell_key", ("chain", "reinforce", 10)),
}


def tree_cpu() -> float:
    import psutil

    me = psutil.Process()
    total = 0.0
    for proc in [me, *me.children(recursive=True)]:
        try:
            times = proc.cpu_times()
        except psutil.Error:  # gone meanwhile
            continue
        total += times.user + times.system
    return total


def child(way: str, unit: str, workers: int) -> None:
    """One pool start in this (fresh) process; prints {"wall", "cpu"} as JSON."""
    import importlib
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    import torch  # noqa: F401  (a stage driver has torch loaded before its pool starts)

    from pglab.executor.base import Call, invoke
    from pglab.executor.processes import ProcessExecutor

    module, name, args = UNITS[unit]
    fn = getattr(importlib.import_module(module), name)
    calls = [Call(f"probe/{i}", fn, args) for i in range(workers)]
    cpu_before = tree_cpu()
    started = time.perf_counter()
    if way == "spawn":
        with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn")) as pool:
            [future.result() for future in [pool.submit(invoke, call) for call in calls]]
            wall, cpu = time.perf_counter() - started, tree_cpu() - cpu_before
    else:
        executor = ProcessExecutor(workers)
        list(executor.run(calls))
        wall, cpu = time.perf_counter() - started, tree_cpu() - cpu_before
        executor.close()
    print(json.dumps({"wall": wall, "cpu": cpu}))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3, help="alternating rounds per unit module (default 3)")
    parser.add_argument("--workers", type=int, default=2, help="pool size (default 2, the stages' default here)")
    parser.add_argument("--child", nargs=2, metavar=("WAY", "UNIT"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(*args.child, args.workers)
        return
    print(f"pool start, {args.workers} workers, {args.rounds} alternating rounds (median of the rounds)")
    for unit in UNITS:
        seen: dict[str, list[dict]] = {"spawn": [], "forkserver": []}
        for _ in range(args.rounds):
            for way in seen:
                argv = [sys.executable, __file__, "--child", way, unit, "--workers", str(args.workers)]
                out = subprocess.run(argv, capture_output=True, text=True, check=True).stdout
                seen[way].append(json.loads(out.strip().splitlines()[-1]))
        median = {
            way: {key: statistics.median(row[key] for row in rows) for key in ("wall", "cpu")}
            for way, rows in seen.items()
        }
        for way, cost in median.items():
            print(f"  {unit:15s} {way:10s} wall {cost['wall']:5.2f} s   cpu {cost['cpu']:5.2f} s")
        spawn, fork = median["spawn"], median["forkserver"]
        print(
            f"  {unit:15s} spawn / forkserver: wall {spawn['wall'] / fork['wall']:.2f}x, "
            f"cpu {spawn['cpu'] / fork['cpu']:.2f}x ({spawn['cpu'] - fork['cpu']:+.1f} CPU-s per pool start)"
        )


if __name__ == "__main__":
    main()
