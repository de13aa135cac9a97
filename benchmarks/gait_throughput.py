"""Simulated seconds per wall second: pglab's gait evaluation path vs raw mujoco.rollout.

Both sides simulate the same model, the same batch of start states and the
same control sequences on the same number of threads; the evaluation path
additionally builds the gait (IK), draws the noise, sets per-traversal
friction/gains and scores the traversals.  The goal is a ratio
>= 0.7.  A third line times a full Kohl-Stone run of --evaluations
traversals.

    python benchmarks/gait_throughput.py [--batch 15] [--repeats 20] [--threads N]
"""

from __future__ import annotations

import argparse
import os
import time

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from pglab.gait.evaluate import EvalConfig, Evaluator
from pglab.gait.gait import EPSILON, START_THETA
from pglab.gait.search import run_method


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=15, help="traversals per call (one iteration)")
    parser.add_argument("--repeats", type=int, default=20, help="calls timed per side")
    parser.add_argument("--threads", type=int, default=len(os.sched_getaffinity(0)))
    parser.add_argument("--evaluations", type=int, default=1000, help="budget of the timed Kohl-Stone run (0 = skip)")
    args = parser.parse_args()

    config = EvalConfig()
    evaluator = Evaluator(config, n_threads=args.threads)
    rng = np.random.default_rng(0)
    thetas = START_THETA + EPSILON * rng.integers(-1, 2, size=(args.batch, START_THETA.size))
    sim_seconds = args.batch * config.duration

    states = evaluator.initial_states(thetas, np.random.default_rng(1))
    ctrl = evaluator.controls(thetas, np.random.default_rng(1))
    pool = mj_rollout.Rollout(nthread=args.threads if args.threads > 1 else 0)
    datas = [mujoco.MjData(evaluator.model) for _ in range(args.threads)]

    raw, ours = [], []
    evaluator.run(thetas, 0)
    pool.rollout(evaluator.model, datas, states, ctrl)
    for k in range(args.repeats):  # interleaved, so drifts in machine speed hit both sides
        t0 = time.perf_counter()
        pool.rollout(evaluator.model, datas, states, ctrl)
        raw.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        evaluator.run(thetas, k)
        ours.append(time.perf_counter() - t0)
    pool.close()
    raw_rate = sim_seconds / np.median(raw)
    our_rate = sim_seconds / np.median(ours)
    print(f"threads={args.threads} batch={args.batch} sim/traversal={config.duration}s dt={config.timestep}s")
    print(f"raw mujoco.rollout : {raw_rate:8.1f} sim-s per wall-s")
    print(f"evaluation path    : {our_rate:8.1f} sim-s per wall-s")
    print(f"ratio              : {our_rate / raw_rate:8.3f}  (goal >= 0.7)")
    if args.evaluations:
        t0 = time.perf_counter()
        result = run_method("kohl_stone", 0, args.evaluations, n_threads=args.threads)
        wall = time.perf_counter() - t0
        print(
            f"kohl_stone run     : {result['evaluations']} traversals in {wall:.1f} s "
            f"({result['evaluations'] * config.duration / wall:.1f} sim-s per wall-s; goal <= 180 s)"
        )


if __name__ == "__main__":
    main()
