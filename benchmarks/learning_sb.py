"""Why S&B's per-step REINFORCE runs as vectorised numpy, not through a TorchRL Collector.

One S&B update consumes one episode.  Side by side, for R runs on the short
corridor from Pr[right] = 0.05: (a) one TorchRL Collector batch of R complete
episodes (TabularEnv + log-linear actor, frames = R x cap, what
pglab.estimators.sampling does) and (b) one episode *and* its per-step
updates for all R runs in pglab.learning.sb_reinforce.  Prints seconds per
episode-update and the ratio.

    python benchmarks/learning_sb.py
"""

from __future__ import annotations

import time

import numpy as np
import torch


def main(runs: int = 40, cap: int = 200, reps: int = 5) -> None:
    from pglab.estimators.sampling import collect_episodes, seeded
    from pglab.learning.sb_reinforce import reinforce
    from pglab.mdp.library import short_corridor
    from pglab.policies.loglinear import loglinear_actor

    torch.set_num_threads(1)
    theta0 = np.array([-1.47, 1.47])
    mdp = short_corridor(horizon=cap)
    actor = loglinear_actor(torch.tensor(theta0, dtype=torch.float32).expand(runs, -1))
    with seeded(0):
        collect_episodes(mdp, actor, (runs, 1), 0)  # warm-up
        t = time.perf_counter()
        for i in range(reps):
            collect_episodes(mdp, actor, (runs, 1), i)
        collector = (time.perf_counter() - t) / reps
    reinforce(short_corridor(), theta0, 2**-13, 2, runs, 0, min_prob=0.05)
    t = time.perf_counter()
    reinforce(short_corridor(), theta0, 2**-13, reps, runs, 1, min_prob=0.05)
    numpy_update = (time.perf_counter() - t) / reps
    print(
        f"runs={runs}, cap={cap}: Collector sampling only {collector * 1e3:.1f} ms/episode; "
        f"numpy sampling + per-step updates {numpy_update * 1e3:.1f} ms/episode; "
        f"ratio {collector / numpy_update:.1f}x"
    )


if __name__ == "__main__":
    main()
