"""Episodes per second of the TorchRL estimator path vs a hand-written pure-torch loop (SPEC §11).

Every estimator family is timed against the pure-torch loop that samples the same
K*N episodes of T steps in one batch:

* score function (reinforce, reinforce_baseline) and actor-critic (ac_td,
  ac_compatible) vs pure-torch REINFORCE (sampling + sum_t G_t psi_t by hand);
  the actor-critic path also fits its critics, work the reference does not do;
* finite differences (fd_central) vs pure-torch rollouts of the same number of
  episodes (J only);
* the LQR with the Gaussian policy (reinforce, reinforce_baseline) vs a
  pure-torch Gaussian REINFORCE loop.

The TorchRL path is pglab's: Collector over the batched env (absorbing terminal
states: no partial resets mid-batch), a ProbabilisticActor, TD(1) returns and
ReinforceLoss's gradient.  Both paths sample actions from the same
``softmax_last`` probabilities (the TorchRL actor's sampler), so neither gains
from a faster softmax the other lacks.  Goal: ratio >= 0.5.  Ratios are printed
for wall time and CPU time (the latter is robust to other jobs on the machine).
Run: python benchmarks/gradient_throughput.py [--envs short_corridor ...] [--episodes 64 256]
"""

from __future__ import annotations

import argparse
import time

import torch

from pglab.estimators import estimate, get
from pglab.mdp import library
from pglab.policies.loglinear import softmax_last


def pure_torch_reinforce(mdp, theta: torch.Tensor, episodes: int, repetitions: int, seed: int) -> torch.Tensor:
    """K REINFORCE estimates with plain tensor ops (inverse-CDF sampling, as the TorchRL path uses)."""
    g = torch.Generator().manual_seed(seed)
    B, T = repetitions * episodes, mdp.horizon
    phi = mdp.phi.float()
    cdf = mdp.P.cumsum(-1).float()
    r = mdp.r.float()
    s = torch.searchsorted(mdp.rho0.cumsum(-1).float().expand(B, -1).contiguous(), torch.rand(B, 1, generator=g)).squeeze(-1)
    alive = torch.ones(B, dtype=torch.bool)
    psis, rewards, alives = [], [], []
    th = theta.float()
    for t in range(T):
        f = phi[s]  # [B, A, d]
        pi = softmax_last(f @ th)  # the same softmax as the TorchRL actor's sampler
        a = torch.searchsorted(pi.cumsum(-1), torch.rand(B, 1, generator=g)).squeeze(-1).clamp_max(mdp.n_actions - 1)
        psi = f[torch.arange(B), a] - (pi[..., None] * f).sum(-2)
        s2 = torch.searchsorted(cdf[s, a], torch.rand(B, 1, generator=g)).squeeze(-1).clamp_max(mdp.n_states - 1)
        psis.append(psi)
        rewards.append(r[s, a, s2] * mdp.gamma**t)
        alives.append(alive.clone())
        alive = alive & ~mdp.terminal[s2]
        s = s2
    m = torch.stack(alives, 1).float()
    R = torch.stack(rewards, 1) * m
    G = R.flip(1).cumsum(1).flip(1)  # gamma^t * discounted return-to-go
    grad = (G[..., None] * torch.stack(psis, 1) * m[..., None]).sum(1)
    return grad.reshape(repetitions, episodes, -1).mean(1)


def pure_torch_rollouts(mdp, thetas: torch.Tensor, episodes: int, seed: int) -> torch.Tensor:
    """Mean discounted return of ``episodes`` episodes per row of thetas [R, d] (what FD needs)."""
    g = torch.Generator().manual_seed(seed)
    R, T = thetas.shape[0], mdp.horizon
    B = R * episodes
    phi, cdf, r = mdp.phi.float(), mdp.P.cumsum(-1).float(), mdp.r.float()
    th = thetas.float().repeat_interleave(episodes, 0)  # [B, d]
    s = torch.searchsorted(mdp.rho0.cumsum(-1).float().expand(B, -1).contiguous(), torch.rand(B, 1, generator=g)).squeeze(-1)
    alive = torch.ones(B)
    ret = torch.zeros(B)
    for t in range(T):
        pi = softmax_last(torch.einsum("bad,bd->ba", phi[s], th))
        a = torch.searchsorted(pi.cumsum(-1), torch.rand(B, 1, generator=g)).squeeze(-1).clamp_max(mdp.n_actions - 1)
        s2 = torch.searchsorted(cdf[s, a], torch.rand(B, 1, generator=g)).squeeze(-1).clamp_max(mdp.n_states - 1)
        ret += alive * r[s, a, s2] * mdp.gamma**t
        alive = alive * (~mdp.terminal[s2]).float()
        s = s2
    return ret.reshape(R, episodes).mean(1)


def pure_torch_gaussian_reinforce(lqr, theta: torch.Tensor, episodes: int, repetitions: int, seed: int) -> torch.Tensor:
    """K REINFORCE estimates for u ~ N(-K x, sigma^2 I) on the LQR with plain tensor ops."""
    g = torch.Generator().manual_seed(seed)
    B, T = repetitions * episodes, lqr.horizon
    A, Bm, Q, Rm = (M.float() for M in (lqr.A, lqr.B, lqr.Q, lqr.R))
    K = lqr.gain(theta.float())
    x = torch.randn(B, lqr.n, generator=g) @ torch.linalg.cholesky(lqr.Sigma0).float().T
    scores, rewards = [], []
    for t in range(T):
        mu = -x @ K.T
        u = mu + lqr.sigma * torch.randn(B, lqr.m, generator=g)
        scores.append((-(u - mu)[:, :, None] * x[:, None, :] / lqr.sigma**2).reshape(B, -1))
        rewards.append(-((x @ Q) * x).sum(-1) - ((u @ Rm) * u).sum(-1))
        x = x @ A.T + u @ Bm.T
    disc = lqr.gamma ** torch.arange(T, dtype=torch.float32)
    G = (torch.stack(rewards, 1) * disc).flip(1).cumsum(1).flip(1)
    return (G[..., None] * torch.stack(scores, 1)).sum(1).reshape(repetitions, episodes, -1).mean(1)


def measure(fn, repeats: int) -> tuple[float, float]:
    """Best-of-``repeats`` (wall, CPU) seconds; CPU time is robust to other jobs on a shared machine."""
    fn()  # warm-up
    wall, cpu = float("inf"), float("inf")
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall, cpu = min(wall, time.perf_counter() - t0), min(cpu, time.process_time() - c0)
    return wall, cpu


def geomean(xs: list[float]) -> float:
    return float(torch.tensor(xs).log().mean().exp())


FAMILIES = {
    "reinforce": "score_function", "reinforce_baseline": "score_function",
    "ac_td": "actor_critic", "ac_compatible": "actor_critic", "fd_central": "finite_difference",
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--envs", nargs="+", default=["short_corridor", "aliased_gridworld", "garnet", "lqr"])
    parser.add_argument("--episodes", type=int, nargs="+", default=[64, 256], help="episodes per estimate N")
    parser.add_argument("--repetitions", type=int, default=200, help="estimates K in one batch")
    parser.add_argument("--repeats", type=int, default=3, help="timed repeats (best of)")
    parser.add_argument("--estimators", nargs="+", default=list(FAMILIES))
    args = parser.parse_args()
    torch.set_num_threads(1)
    horizons = {"short_corridor": 50, "aliased_gridworld": 20, "garnet": 30, "lqr": 20}
    print(f"K={args.repetitions} estimates of N episodes in one batch, 1 thread, best of {args.repeats}")
    print(f"{'env':18s} {'N':>4s} {'estimator':20s} {'torchrl ep/s':>13s} {'pure-torch ep/s':>16s} {'wall':>6s} {'cpu':>6s}")
    ratios: dict[str, list[float]] = {}
    cpu_ratios: dict[str, list[float]] = {}
    for name in args.envs:
        mdp = library.make(name, horizon=horizons.get(name, 30))
        scale = 0.1 if name == "lqr" else 0.3
        theta = scale * torch.randn(mdp.n_features, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
        names = [e for e in args.estimators if get(e).applies(mdp)]
        for N in args.episodes:
            n = N * args.repetitions
            if name == "lqr":
                t_pure = measure(lambda: pure_torch_gaussian_reinforce(mdp, theta, N, args.repetitions, 0), args.repeats)
            else:
                t_pure = measure(lambda: pure_torch_reinforce(mdp, theta, N, args.repetitions, 0), args.repeats)
            for est in names:
                family = "lqr_gaussian" if name == "lqr" else FAMILIES.get(est, get(est).family)
                t_ref = t_pure
                if family == "finite_difference":  # the same number of episodes, returns only
                    rows = 2 * mdp.n_features
                    thetas = theta.expand(rows * args.repetitions, -1)
                    t_ref = measure(lambda: pure_torch_rollouts(mdp, thetas, max(1, N // rows), 0), args.repeats)
                t_rl = measure(lambda: estimate(mdp, theta, est, N, args.repetitions, seed=0), args.repeats)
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
