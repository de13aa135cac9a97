"""Plain-torch reference implementations of the estimators, without TorchRL.

Each function computes *the same estimator* as ``pglab.estimators.estimate`` from
K*N episodes sampled by hand in one batch (``softmax_last`` probabilities, table
lookups with ``index_select``), sharing only the least-squares solver
(``pglab.estimators.least_squares``). ``benchmarks/gradient_throughput.py`` times
them against the TorchRL path; ``tests/test_benchmark_references.py`` checks
that both agree in mean and spread.
"""

from __future__ import annotations

from typing import NamedTuple

import torch

from pglab.envs.tabular import state_feature_table
from pglab.estimators.least_squares import cross_fit, full_fit
from pglab.policies.loglinear import softmax_last


class Batch(NamedTuple):
    """What the hand-written loop keeps per step, [B, T, ...]."""

    psi: torch.Tensor  # grad log pi(a_t|s_t), [B, T, d]
    r: torch.Tensor  # r_t, [B, T]
    alive: torch.Tensor  # step t is in the episode, [B, T] float
    x: torch.Tensor | None  # x(s_t) state features (baseline / TD critic), [B, T, p]


def features(batch: Batch) -> torch.Tensor:
    """The batch's state features x(s_t) [B, T, p]: only a batch sampled with ``keep_x`` has them."""
    if batch.x is None:
        raise ValueError("the batch was sampled without state features (keep_x=False)")
    return batch.x


def sample_tabular(mdp, theta: torch.Tensor, B: int, groups: int, seed: int, keep_x: bool) -> Batch:
    """B episodes of the log-linear policy; theta [d] shared by ``groups`` equal blocks of episodes."""
    g = torch.Generator().manual_seed(seed)
    S, A, d, T = mdp.n_states, mdp.n_actions, mdp.n_features, mdp.horizon
    phi = mdp.phi.float().reshape(S, A * d)
    x_table = state_feature_table(mdp.phi).float()
    cdf = mdp.P.cumsum(-1).float().reshape(S * A, S)
    r_table = mdp.r.float().reshape(-1)
    th = theta.float().expand(groups, d).reshape(groups, d, 1)
    s = torch.searchsorted(
        mdp.rho0.cumsum(-1).float().expand(B, -1).contiguous(), torch.rand(B, 1, generator=g)
    ).squeeze(-1)
    alive = torch.ones(B)
    psis, rewards, alives, xs = [], [], [], []
    for _ in range(T):
        f = phi.index_select(0, s).view(B, A, d)
        pi = softmax_last(torch.bmm(f.view(groups, -1, d), th).view(B, A))
        a = torch.searchsorted(pi.cumsum(-1), torch.rand(B, 1, generator=g)).squeeze(-1).clamp_max(A - 1)
        w = torch.nn.functional.one_hot(a, A).float() - pi
        psis.append(torch.bmm(w.unsqueeze(1), f).squeeze(1))  # phi(s, a) - sum_b pi(b|s) phi(s, b)
        if keep_x:
            xs.append(x_table.index_select(0, s))
        sa = s * A + a
        s2 = torch.searchsorted(cdf.index_select(0, sa), torch.rand(B, 1, generator=g)).squeeze(-1).clamp_max(S - 1)
        rewards.append(r_table.take(sa * S + s2))
        alives.append(alive)
        alive = alive * (~mdp.terminal[s2]).float()
        s = s2
    m = torch.stack(alives, 1)
    return Batch(torch.stack(psis, 1), torch.stack(rewards, 1) * m, m, torch.stack(xs, 1) if keep_x else None)


def sample_lqr(lqr, theta: torch.Tensor, B: int, seed: int, keep_x: bool) -> Batch:
    """B episodes of u ~ N(-K x, sigma^2 I); psi = vec(-(u - mu) x^T / sigma^2), x(s) = [x_i x_j, 1]."""
    g = torch.Generator().manual_seed(seed)
    A, Bm, Q, Rm = (M.float() for M in (lqr.A, lqr.B, lqr.Q, lqr.R))
    K = lqr.gain(theta.float())
    iu = torch.triu_indices(lqr.n, lqr.n)
    x = torch.randn(B, lqr.n, generator=g) @ torch.linalg.cholesky(lqr.Sigma0).float().T
    psis, rewards, xs = [], [], []
    for _ in range(lqr.horizon):
        mu = -x @ K.T
        u = mu + lqr.sigma * torch.randn(B, lqr.m, generator=g)
        psis.append((-(u - mu)[:, :, None] * x[:, None, :] / lqr.sigma**2).reshape(B, -1))
        if keep_x:
            xs.append(torch.cat([x.index_select(1, iu[0]) * x.index_select(1, iu[1]), x.new_ones(B, 1)], 1))
        rewards.append(-((x @ Q) * x).sum(-1) - ((u @ Rm) * u).sum(-1))
        x = x @ A.T + u @ Bm.T
    r = torch.stack(rewards, 1)
    return Batch(torch.stack(psis, 1), r, torch.ones_like(r), torch.stack(xs, 1) if keep_x else None)


def returns_to_go(r: torch.Tensor, gamma: float) -> torch.Tensor:
    """G_t = sum_{k >= t} gamma^{k - t} r_k over the last dim (a backward scan)."""
    G, acc = torch.empty_like(r), torch.zeros_like(r[..., 0])
    for t in range(r.shape[-1] - 1, -1, -1):
        acc = r[..., t] + gamma * acc
        G[..., t] = acc
    return G


def pure_torch_estimator(
    task, estimator: str, theta: torch.Tensor, episodes: int, repetitions: int, seed: int
) -> torch.Tensor:
    """The [K, d] estimates of ``estimator`` with plain tensor ops (see the module docstring)."""
    K, N, B = repetitions, episodes, repetitions * episodes
    lqr = not hasattr(task, "phi")
    keep_x = estimator in ("reinforce_baseline", "ac_td")
    batch = sample_lqr(task, theta, B, seed, keep_x) if lqr else sample_tabular(task, theta, B, K, seed, keep_x)
    T, gamma = batch.r.shape[1], task.gamma

    def view(t: torch.Tensor) -> torch.Tensor:
        return t.reshape(K, N, T, *t.shape[2:])

    psi, r, m = view(batch.psi), view(batch.r).double(), view(batch.alive).double()
    gamma_t = gamma ** torch.arange(T, dtype=torch.float64)
    G = returns_to_go(r, gamma)
    if estimator == "reinforce":
        U = G
    elif estimator == "reinforce_baseline":
        x = view(features(batch))
        W = cross_fit(x, x, G, m)
        U = G - torch.einsum("kntp,knp->knt", x.double(), W)
    elif estimator == "ac_td":
        x = view(features(batch))
        alive_next = torch.cat([m[..., 1:], torch.zeros_like(m[..., :1])], -1)
        xn = torch.cat([x[:, :, 1:], torch.zeros_like(x[:, :, :1])], 2) * alive_next[..., None].float()
        W = cross_fit(x, x - gamma * xn, r, m)
        U = r + gamma * torch.einsum("kntp,knp->knt", xn.double(), W) - torch.einsum("kntp,knp->knt", x.double(), W)
    elif estimator == "ac_compatible":
        W = cross_fit(psi, psi, G, m * gamma_t)
        full_fit(psi, G, m * gamma_t)  # the natural-gradient estimate the TorchRL path also returns
        U = torch.einsum("kntp,knp->knt", psi.double(), W)
    else:
        raise ValueError(f"no pure-torch reference for {estimator!r}")
    weight = (U * gamma_t * m).float()
    return torch.bmm(weight.reshape(K, 1, N * T), psi.reshape(K, N * T, -1)).squeeze(1).double() / N


def pure_torch_rollouts(mdp, thetas: torch.Tensor, episodes: int, seed: int) -> torch.Tensor:
    """Mean discounted return of ``episodes`` episodes per row of thetas [R, d] (what FD needs)."""
    g = torch.Generator().manual_seed(seed)
    R, T = thetas.shape[0], mdp.horizon
    S, A, d = mdp.n_states, mdp.n_actions, mdp.n_features
    B = R * episodes
    phi = mdp.phi.float().reshape(S, A * d)
    cdf = mdp.P.cumsum(-1).float().reshape(S * A, S)
    r_table = mdp.r.float().reshape(-1)
    th = thetas.float().reshape(R, d, 1)
    s = torch.searchsorted(
        mdp.rho0.cumsum(-1).float().expand(B, -1).contiguous(), torch.rand(B, 1, generator=g)
    ).squeeze(-1)
    alive = torch.ones(B)
    ret = torch.zeros(B)
    for t in range(T):
        f = phi.index_select(0, s).view(R, episodes * A, d)
        pi = softmax_last(torch.bmm(f, th).view(B, A))
        a = torch.searchsorted(pi.cumsum(-1), torch.rand(B, 1, generator=g)).squeeze(-1).clamp_max(A - 1)
        sa = s * A + a
        s2 = torch.searchsorted(cdf.index_select(0, sa), torch.rand(B, 1, generator=g)).squeeze(-1).clamp_max(S - 1)
        ret += alive * r_table.take(sa * S + s2) * mdp.gamma**t
        alive = alive * (~mdp.terminal[s2]).float()
        s = s2
    return ret.reshape(R, episodes).mean(1)
