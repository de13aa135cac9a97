"""Gaussian policies on a MuJoCo task (lecture §9.2): InvertedPendulum-v5 through TorchRL's GymEnv.

The policy is the linear Gaussian of :mod:`pglab.policies.gaussian`,
u ~ N(-K x, sigma^2) on the 4-dim observation x, with grad log pi =
-(u - mu) x^T / sigma^2 (§9.3) obtained by autograd of the actor's log-prob.
Each iteration samples complete episodes (the env ends them on a fall or at
1000 steps) and takes an Adam step on the surrogate

    L(K) = -(1/N) sum_episodes sum_t A_t log pi(u_t | x_t; K),

with A_t one of (lecture §9.4):

- ``reinforce``          G_t = sum_{k>=t} gamma^{k-t} r_k;
- ``reinforce_baseline`` G_t - V(x_t; w), w fitted by least squares to the
  returns of the *previous* batch (so the baseline does not depend on the
  actions it scores);
- ``actor_critic``       the TD error r_t + gamma V(x_{t+1}; w) - V(x_t; w)
  (0 bootstrap after a fall), same critic.

V(x; w) is linear in [x, x*x, 1].  The return is the undiscounted episode
length (reward 1 per step); the task's maximum is 1000.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

METHODS = ("reinforce", "reinforce_baseline", "actor_critic")
MAX_RETURN = 1000.0


def make_env(seed: int):
    """InvertedPendulum-v5 as a TorchRL env with float32 observations (DoubleToFloat)."""
    from torchrl.envs import DoubleToFloat, GymEnv, TransformedEnv

    env = TransformedEnv(GymEnv("InvertedPendulum-v5"), DoubleToFloat())
    env.set_seed(seed)
    return env


def _critic_features(x: torch.Tensor) -> torch.Tensor:
    return torch.cat([x, x * x, torch.ones(*x.shape[:-1], 1)], -1).to(torch.float64)


@dataclass(frozen=True)
class PendulumRun:
    """One (method, seed) run: per-iteration mean return, cumulative env steps, final K and score."""

    returns: list[float]
    env_steps: list[int]
    K: list[float]
    final_return: float


def train(
    method: str,
    seed: int,
    iterations: int,
    episodes: int,
    sigma: float,
    lr: float,
    gamma: float,
    final_episodes: int,
    max_env_steps: int | None = None,
) -> PendulumRun:
    """Train a linear Gaussian policy from K = 0; score it on ``final_episodes`` fresh episodes.

    The final score runs the policy's mean action (sigma = 0), the controller
    the learning produced; the learning curve is of the stochastic policy.
    """
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from pglab.policies.gaussian import actor_K, gaussian_actor

    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; known: {', '.join(METHODS)}")
    torch.manual_seed(seed)
    env = make_env(seed)
    n = env.observation_spec["observation"].shape[-1]
    actor = gaussian_actor(torch.zeros(1, n), sigma, action_spec=env.action_spec)
    K = actor_K(actor)
    opt = torch.optim.Adam([K], lr=lr)
    w = None
    returns, steps = [], []
    used = 0
    for _ in range(iterations):
        if max_env_steps is not None and used >= max_env_steps:
            break
        with set_exploration_type(ExplorationType.RANDOM):  # the actor's default interaction is its mean
            tds = [env.rollout(int(MAX_RETURN), actor, break_when_any_done=True) for _ in range(episodes)]
        loss = torch.zeros(())
        xs, Gs = [], []
        for td in tds:
            r = td["next", "reward"].squeeze(-1).to(torch.float64)
            G = torch.zeros_like(r)
            acc = 0.0
            for t in range(r.shape[0] - 1, -1, -1):
                acc = float(r[t]) + gamma * acc
                G[t] = acc
            x = td["observation"]
            xs.append(_critic_features(x))
            Gs.append(G)
            if method == "reinforce" or w is None:
                A = G
            else:
                V = xs[-1] @ w
                if method == "reinforce_baseline":
                    A = G - V
                else:
                    V_next = _critic_features(td["next", "observation"]) @ w
                    fell = td["next", "terminated"].squeeze(-1)
                    A = r + gamma * torch.where(fell, 0.0, V_next) - V
            # The rollout ran without grad: recompute log pi(u|x; K) = log N(u; -K x, sigma^2) with it.
            loc = -(x @ K.T)
            logp = torch.distributions.Normal(loc, sigma).log_prob(td["action"]).sum(-1)
            loss = loss - (A.detach().to(logp.dtype) * logp).sum() / episodes
        opt.zero_grad()
        loss.backward()
        opt.step()
        if method != "reinforce":
            X, y = torch.cat(xs), torch.cat(Gs)
            w = torch.linalg.solve(X.T @ X + 1e-3 * torch.eye(X.shape[1], dtype=X.dtype), X.T @ y)
        used += sum(td.shape[0] for td in tds)
        returns.append(float(np.mean([td["next", "reward"].sum().item() for td in tds])))
        steps.append(used)
    with torch.no_grad():
        final = [env.rollout(int(MAX_RETURN), actor, break_when_any_done=True)["next", "reward"].sum().item()
                 for _ in range(final_episodes)]
    env.close()
    return PendulumRun(returns=returns, env_steps=steps, K=K.detach().flatten().tolist(), final_return=float(np.mean(final)))
