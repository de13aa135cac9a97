"""Scale-out: what an executor costs per unit, and what two workers buy on real units, side by side.

In one run, on this machine:

1. the cost per empty unit of each backend (goal: processes and Ray ≤ 5 ms);
2. the default profile's gradient_study cells on serial, processes (N workers) and Ray (N workers):
   speed-up over serial (goal ≥ 1.7× on 2 cores) and Ray over processes (goal ≥ 0.9×);
3. likewise a slice of go_eval's tournament games (needs the Go checkpoints of a `dvc repro`).

Each timing includes handing the units out and collecting their results, not starting the pool
or the Ray instance, nor the workers' first imports of torch and pglab (both printed separately:
a stage pays them once per worker).

    python benchmarks/scale_out.py [--workers 2] [--games 12] [--cells 0]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _executors(workers: int):
    from pglab.executor.processes import ProcessExecutor
    from pglab.executor.ray_backend import RayExecutor
    from pglab.executor.serial import SerialExecutor

    started = {}
    out = {}
    for name, make in (
        ("serial", SerialExecutor),
        ("processes", lambda: ProcessExecutor(workers)),
        ("ray", lambda: RayExecutor(workers)),
    ):
        t0 = time.perf_counter()
        out[name] = make()
        started[name] = time.perf_counter() - t0
    return out, started


WARM_MODULES = (
    "pglab.studies.gradient",
    "pglab.go.play.tournament",
    "pglab.go.search.mcts",
    "pglab.go.models.rollout_compiled",
)
"""What the timed units import: loaded in every worker first (a stage pays it once per worker: it is printed)."""


def _warm(executor, workers: int) -> float:
    """Start every worker and import what the units need before anything is timed; returns the seconds."""
    from pglab.executor import Call
    from pglab.executor.probes import warm

    t0 = time.perf_counter()
    list(executor.run([Call(f"warm/{i}", warm, (i, WARM_MODULES, 0.5)) for i in range(2 * workers)]))
    return time.perf_counter() - t0


def _time(executor, units) -> tuple[float, dict]:
    t0 = time.perf_counter()
    results = {key: result for key, result, _ in executor.run([u.call() for u in units])}
    return time.perf_counter() - t0, results


def empty_unit_costs(executors: dict, count: int) -> dict[str, float]:
    from pglab.executor import Call
    from pglab.executor.probes import empty

    calls = [Call(f"empty/{i}", empty, (i,)) for i in range(count)]
    out = {}
    for name, executor in executors.items():
        t0 = time.perf_counter()
        list(executor.run(calls))
        out[name] = (time.perf_counter() - t0) / count
    return out


def gradient_cells(limit: int):
    from pglab.config import load_params
    from pglab.studies import gradient

    params = load_params(ROOT / "params.yaml", profile="default")
    units = gradient.units(params["gradient_study"], params["seed"])
    return units[:limit] if limit else units


def tournament_games(games: int):
    from pglab.config import load_params
    from pglab.go.play import tournament

    params = load_params(ROOT / "params.yaml", profile="default")
    p, expert = params["go_eval"], params["go_expert_data"]
    setup = tournament.setup_from_params(p, expert["board_size"], expert["komi"], ROOT)
    missing = [path for path in setup.checkpoints.values() if not Path(path).is_file()]
    if missing:
        return None, f"no Go checkpoints ({missing[0]}): run `dvc repro go_value` first"
    jobs = tournament.schedule(list(setup.entrants), p["games_per_pair"], params["seed"])
    # the most expensive games first: a slice of MCTS games is what the tournament spends its time on
    jobs = sorted(jobs, key=lambda job: -tournament.cost(setup, job))[:games]
    return tournament.plan_games(setup, jobs), None


def compare(label: str, units, executors: dict, workers: int) -> None:
    times, reference = {}, None
    for name in ("serial", "processes", "ray"):
        seconds, results = _time(executors[name], units)
        times[name] = seconds
        if reference is None:
            reference = results
        same = "identical" if _same(results, reference) else "DIFFERENT"
        print(f"  {name:10s} {seconds:8.2f} s   results {same}")
    print(
        f"  {label}: processes/serial speed-up {times['serial'] / times['processes']:.2f}x (goal >= 1.7x on "
        f"{workers} workers), ray over processes {times['processes'] / times['ray']:.2f}x (goal >= 0.9x)"
    )


def _same(a: dict, b: dict) -> bool:
    import pickle

    return set(a) == set(b) and all(pickle.dumps(_comparable(a[k])) == pickle.dumps(_comparable(b[k])) for k in a)


def _comparable(result):
    """A result without its wall-clock fields (which differ between any two runs)."""
    if hasattr(result, "__dataclass_fields__"):
        fields = {k: v for k, v in vars(result).items() if k not in ("seconds", "info")}
        info = getattr(result, "info", None)
        if isinstance(info, dict):
            fields["info"] = {k: v for k, v in info.items() if "seconds" not in k}
        return _comparable(fields)
    if isinstance(result, dict):
        return {k: _comparable(v) for k, v in sorted(result.items()) if "seconds" not in str(k)}
    if isinstance(result, (list, tuple)):
        return [_comparable(v) for v in result]
    if hasattr(result, "tobytes"):
        return result.tobytes()
    return result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--workers", type=int, default=len(os.sched_getaffinity(0)))
    parser.add_argument("--empty", type=int, default=2000, help="empty units per backend (default 2000)")
    parser.add_argument("--cells", type=int, default=0, help="gradient_study cells (default 0 = all)")
    parser.add_argument("--games", type=int, default=12, help="go_eval games, the costliest first (default 12)")
    args = parser.parse_args()
    import torch

    torch.set_num_threads(1)
    executors, started = _executors(args.workers)
    warmed = {name: _warm(executor, args.workers) for name, executor in executors.items()}
    print(
        f"scale_out: {args.workers} workers on {len(os.sched_getaffinity(0))} cores; executor start "
        + ", ".join(f"{k} {v:.2f} s" for k, v in started.items())
        + "; workers' first imports "
        + ", ".join(f"{k} {v:.2f} s" for k, v in warmed.items())
    )
    costs = empty_unit_costs(executors, args.empty)
    print(
        "cost per empty unit: "
        + ", ".join(f"{k} {v * 1000:.3f} ms" for k, v in costs.items())
        + " (goal <= 5 ms for processes and ray)"
    )
    cells = gradient_cells(args.cells)
    print(f"gradient_study: {len(cells)} cells of the default profile")
    compare("gradient_study cells", cells, executors, args.workers)
    games, why = tournament_games(args.games)
    if games is None:
        print(f"go_eval: skipped, {why}")
    else:
        print(f"go_eval: {len(games)} tournament games of the default profile (the costliest first)")
        compare("go_eval games", games, executors, args.workers)
    for executor in executors.values():
        executor.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
