"""Episodes per second of the TorchRL estimator path vs a hand-written pure-torch loop.

Every estimator is timed against a pure-torch loop that computes *the same
estimator* from the same K*N episodes of T steps, sampled in one batch:

* reinforce:           sampling by hand, g = (1/N) sum gamma^t G_t psi_t;
* reinforce_baseline:  the same plus the cross-fitted baseline V(s; w) on x(s);
* ac_td:               the same sampling plus the cross-fitted LSTD critic, U = TD error;
* ac_compatible:       the same sampling plus the cross-fitted compatible critic psi^T w
                       and the all-episode w (the natural-gradient estimate);
* fd_central:          pure-torch rollouts of the same number of episodes (J only);
* the LQR with the Gaussian policy: reinforce and reinforce_baseline by hand.

The references share only pglab's least-squares solver
(:mod:`pglab.estimators.least_squares`, plain tensor math) with the TorchRL
path, so the ratio measures what the TorchRL machinery costs: EnvBase env,
ProbabilisticActor, Collector (absorbing terminal states: no partial resets
mid-batch), TD(1) returns and ReinforceLoss's gradient.  Both paths sample
actions from the same ``softmax_last`` probabilities and look tables up with
``index_select``, so neither gains from a trick the other lacks.  Goal: ratio
>= 0.5.  Ratios are printed for wall time and CPU time (the latter is robust
to other jobs on the machine).

Run: python benchmarks/gradient_throughput.py [--envs short_corridor ...] [--episodes 64 256]
"""

from __future__ import annotations

import argparse
import time
from functools import partial

import torch

from pglab.estimators import estimate, get
from pglab.estimators.reference import pure_torch_estimator, pure_torch_rollouts
from pglab.mdp import library


def measure_pair(reference, torchrl, repeats: int) -> tuple[tuple[float, float], tuple[float, float]]:
    """Best-of-``repeats`` (wall, CPU) seconds of both paths, timed alternately.

    Alternating the two keeps a burst of load on a shared machine from landing on
    one path only; CPU time is robust to other jobs as well.
    """
    best = {"ref": [float("inf")] * 2, "rl": [float("inf")] * 2}
    reference(), torchrl()  # warm-up
    for _ in range(repeats):
        for name, fn in (("ref", reference), ("rl", torchrl)):
            t0, c0 = time.perf_counter(), time.process_time()
            fn()
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            best[name] = [min(best[name][0], wall), min(best[name][1], cpu)]
    return tuple(best["ref"]), tuple(best["rl"])


def geomean(xs: list[float]) -> float:
    return float(torch.tensor(xs).log().mean().exp())


FAMILIES = {
    "reinforce": "score_function",
    "reinforce_baseline": "score_function",
    "ac_td": "actor_critic",
    "ac_compatible": "actor_critic",
    "fd_central": "finite_difference",
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--envs", nargs="+", default=["short_corridor", "aliased_gridworld", "garnet", "lqr"])
    parser.add_argument("--episodes", type=int, nargs="+", default=[64, 256], help="episodes per estimate N")
    parser.add_argument("--repetitions", type=int, default=200, help="estimates K in one batch")
    parser.add_argument("--repeats", type=int, default=5, help="timed repeats of each path, alternating (best of)")
    parser.add_argument("--estimators", nargs="+", default=list(FAMILIES))
    args = parser.parse_args()
    torch.set_num_threads(1)
    horizons = {"short_corridor": 50, "aliased_gridworld": 20, "garnet": 30, "lqr": 20}
    print(f"K={args.repetitions} estimates of N episodes in one batch, 1 thread, best of {args.repeats}")
    print(
        f"{'env':18s} {'N':>4s} {'estimator':20s} {'torchrl ep/s':>13s} {'pure-torch ep/s':>16s} "
        f"{'wall':>6s} {'cpu':>6s}"
    )
    ratios: dict[str, list[float]] = {}
    cpu_ratios: dict[str, list[float]] = {}
    for name in args.envs:
        mdp = library.make(name, horizon=horizons.get(name, 30))
        scale = 0.1 if name == "lqr" else 0.3
        theta = scale * torch.randn(mdp.n_features, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
        names = [e for e in args.estimators if get(e).applies(mdp)]
        for N in args.episodes:
            n = N * args.repetitions
            for est in names:
                family = "lqr_gaussian" if name == "lqr" else FAMILIES.get(est, get(est).family)
                if family == "finite_difference":  # the same number of episodes, returns only
                    rows = 2 * mdp.n_features
                    thetas = theta.expand(rows * args.repetitions, -1)
                    reference = partial(pure_torch_rollouts, mdp, thetas, max(1, N // rows), 0)
                else:
                    reference = partial(pure_torch_estimator, mdp, est, theta, N, args.repetitions, 0)
                torchrl_path = partial(estimate, mdp, theta, est, N, args.repetitions, seed=0)
                t_ref, t_rl = measure_pair(reference, torchrl_path, args.repeats)
                ratios.setdefault(family, []).append(t_ref[0] / t_rl[0])
                cpu_ratios.setdefault(family, []).append(t_ref[1] / t_rl[1])
                print(
                    f"{name:18s} {N:4d} {est:20s} {n / t_rl[0]:13.0f} {n / t_ref[0]:16.0f} "
                    f"{t_ref[0] / t_rl[0]:6.2f} {t_ref[1] / t_rl[1]:6.2f}",
                    flush=True,
                )
    print("ratio = pure-torch time / TorchRL time (wall | CPU)")
    for family, rs in ratios.items():
        cs = cpu_ratios[family]
        print(
            f"{family:18s} geometric mean ratio wall {geomean(rs):.2f} | cpu {geomean(cs):.2f} "
            f"(wall min {min(rs):.2f}, max {max(rs):.2f})"
        )
    every = [r for rs in ratios.values() for r in rs]
    every_cpu = [r for rs in cpu_ratios.values() for r in rs]
    print(
        f"all families       geometric mean ratio wall {geomean(every):.2f} | cpu {geomean(every_cpu):.2f} "
        f"(goal >= 0.5); wall min {min(every):.2f}, max {max(every):.2f}"
    )


if __name__ == "__main__":
    main()
