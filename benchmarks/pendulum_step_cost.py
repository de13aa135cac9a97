"""Per-env-step cost of InvertedPendulum-v5 through TorchRL: one GymEnv vs batched vector envs.

Side by side, one thread, ``time.process_time`` of this process (the machine is shared): raw
gymnasium ``env.step``; one ``GymEnv`` + DoubleToFloat; ``SyncGymEnv(num_envs=N)`` (gymnasium
SyncVectorEnv behind GymEnv, what pglab.learning.pendulum uses) for a few N; and the stock
``GymEnv(num_envs=8)`` (AsyncVectorEnv: worker processes, whose CPU this process does not see, so
its wall time is printed too).  Prints microseconds per env step and the ratio to one GymEnv.

    python benchmarks/pendulum_step_cost.py
"""

from __future__ import annotations

import time

import torch


def _cost(env, steps: int) -> tuple[float, float]:
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from pglab.policies.gaussian import gaussian_actor

    actor = gaussian_actor(torch.zeros(1, 4), 0.3, action_spec=env.action_spec)
    env.set_seed(0)
    with set_exploration_type(ExplorationType.RANDOM), torch.no_grad():
        env.rollout(5, actor, break_when_any_done=False)
        c, w = time.process_time(), time.perf_counter()
        td = env.rollout(steps, actor, break_when_any_done=False)
        c, w = time.process_time() - c, time.perf_counter() - w
    env.close()
    return 1e6 * c / td.numel(), 1e6 * w / td.numel()


def main() -> None:
    import gymnasium
    from torchrl.envs import DoubleToFloat, GymEnv, TransformedEnv

    from pglab.learning.pendulum import make_env

    torch.set_num_threads(1)
    raw = gymnasium.make("InvertedPendulum-v5")
    raw.reset(seed=0)
    t = time.process_time()
    for _ in range(3000):
        *_, term, trunc, _ = raw.step(raw.action_space.sample())
        if term or trunc:
            raw.reset()
    rows = [("raw gymnasium env.step", 1e6 * (time.process_time() - t) / 3000, float("nan"))]
    rows.append(("GymEnv (1 env)", *_cost(make_env(0), 1000)))
    for n in (8, 16, 32, 128):
        rows.append((f"SyncGymEnv num_envs={n}", *_cost(make_env(0, n), max(20, 8000 // n))))
    rows.append(
        (
            "GymEnv num_envs=8 (async, parent CPU)",
            *_cost(TransformedEnv(GymEnv("InvertedPendulum-v5", num_envs=8), DoubleToFloat()), 1000),
        )
    )
    one = rows[1][1]
    print(f"{'sampler':40s} {'us CPU/step':>12s} {'us wall/step':>13s} {'vs 1 GymEnv':>12s}")
    for name, c, w in rows:
        print(f"{name:40s} {c:12.1f} {w:13.1f} {one / c:11.1f}x")


if __name__ == "__main__":
    main()
