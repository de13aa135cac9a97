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
    S, A, n_features, T = mdp.n_states, mdp.n_actions, mdp.n_features, mdp.horizon
    phi = mdp.phi.float().reshape(S, A * n_features)
    x_table = state_feature_table(mdp.phi).float()
    cdf = mdp.P.cumsum(-1).float().reshape(S * A, S)
    r_table = mdp.r.float().reshape(-1)
    theta_blocks = theta.float().expand(groups, n_features).reshape(groups, n_features, 1)
    s = torch.searchsorted(
        mdp.rho0.cumsum(-1).float().expand(B, -1).contiguous(), torch.rand(B, 1, generator=g)
    ).squeeze(-1)
    alive = torch.ones(B)
    psis, rewards, alives, state_feats = [], [], [], []
    for _ in range(T):
        feats = phi.index_select(0, s).view(B, A, n_features)
        pi = softmax_last(torch.bmm(feats.view(groups, -1, n_features), theta_blocks).view(B, A))
        a = torch.searchsorted(pi.cumsum(-1), torch.rand(B, 1, generator=g)).squeeze(-1).clamp_max(A - 1)
        centered_onehot = torch.nn.functional.one_hot(a, A).float() - pi
        psis.append(torch.bmm(centered_onehot.unsqueeze(1), feats).squeeze(1))  # phi(s, a) - sum_b pi(b|s) phi(s, b)
        if keep_x:
            state_feats.append(x_table.index_select(0, s))
        state_action = s * A + a
        next_s = (
            torch.searchsorted(cdf.index_select(0, state_action), torch.rand(B, 1, generator=g))
            .squeeze(-1)
            .clamp_max(S - 1)
        )
        rewards.append(r_table.take(state_action * S + next_s))
        alives.append(alive)
        alive = alive * (~mdp.terminal[next_s]).float()
        s = next_s
    alive_mask = torch.stack(alives, 1)
    return Batch(
        torch.stack(psis, 1),
        torch.stack(rewards, 1) * alive_mask,
        alive_mask,
        torch.stack(state_feats, 1) if keep_x else None,
    )


def sample_lqr(lqr, theta: torch.Tensor, B: int, seed: int, keep_x: bool) -> Batch:
    """B episodes of u ~ N(-K x, sigma^2 I); psi = vec(-(u - mu) x^T / sigma^2), x(s) = [x_i x_j, 1]."""
    g = torch.Generator().manual_seed(seed)
    A, B_mat, Q, R_mat = (mat.float() for mat in (lqr.A, lqr.B, lqr.Q, lqr.R))
    K = lqr.gain(theta.float())
    upper_idx = torch.triu_indices(lqr.n, lqr.n)
    x = torch.randn(B, lqr.n, generator=g) @ torch.linalg.cholesky(lqr.Sigma0).float().T
    psis, rewards, state_feats = [], [], []
    for _ in range(lqr.horizon):
        mean_u = -x @ K.T
        u = mean_u + lqr.sigma * torch.randn(B, lqr.m, generator=g)
        psis.append((-(u - mean_u)[:, :, None] * x[:, None, :] / lqr.sigma**2).reshape(B, -1))
        if keep_x:
            state_feats.append(
                torch.cat([x.index_select(1, upper_idx[0]) * x.index_select(1, upper_idx[1]), x.new_ones(B, 1)], 1)
            )
        rewards.append(-((x @ Q) * x).sum(-1) - ((u @ R_mat) * u).sum(-1))
        x = x @ A.T + u @ B_mat.T
    r = torch.stack(rewards, 1)
    return Batch(torch.stack(psis, 1), r, torch.ones_like(r), torch.stack(state_feats, 1) if keep_x else None)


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

    psi, r, alive_mask = view(batch.psi), view(batch.r).double(), view(batch.alive).double()
    gamma_t = gamma ** torch.arange(T, dtype=torch.float64)
    G = returns_to_go(r, gamma)
    if estimator == "reinforce":
        weight_signal = G
    elif estimator == "reinforce_baseline":
        x = view(features(batch))
        weights = cross_fit(x, x, G, alive_mask)
        weight_signal = G - torch.einsum("kntp,knp->knt", x.double(), weights)
    elif estimator == "ac_td":
        x = view(features(batch))
        alive_next = torch.cat([alive_mask[..., 1:], torch.zeros_like(alive_mask[..., :1])], -1)
        x_next = torch.cat([x[:, :, 1:], torch.zeros_like(x[:, :, :1])], 2) * alive_next[..., None].float()
        weights = cross_fit(x, x - gamma * x_next, r, alive_mask)
        weight_signal = (
            r
            + gamma * torch.einsum("kntp,knp->knt", x_next.double(), weights)
            - torch.einsum("kntp,knp->knt", x.double(), weights)
        )
    elif estimator == "ac_compatible":
        weights = cross_fit(psi, psi, G, alive_mask * gamma_t)
        full_fit(psi, G, alive_mask * gamma_t)  # the natural-gradient estimate the TorchRL path also returns
        weight_signal = torch.einsum("kntp,knp->knt", psi.double(), weights)
    else:
        raise ValueError(f"no pure-torch reference for {estimator!r}")
    weight = (weight_signal * gamma_t * alive_mask).float()
    return torch.bmm(weight.reshape(K, 1, N * T), psi.reshape(K, N * T, -1)).squeeze(1).double() / N


def pure_torch_rollouts(mdp, thetas: torch.Tensor, episodes: int, seed: int) -> torch.Tensor:
    """Mean discounted return of ``episodes`` episodes per row of thetas [R, d] (what FD needs)."""
    g = torch.Generator().manual_seed(seed)
    R, T = thetas.shape[0], mdp.horizon
    S, A, n_features = mdp.n_states, mdp.n_actions, mdp.n_features
    B = R * episodes
    phi = mdp.phi.float().reshape(S, A * n_features)
    cdf = mdp.P.cumsum(-1).float().reshape(S * A, S)
    r_table = mdp.r.float().reshape(-1)
    theta_blocks = thetas.float().reshape(R, n_features, 1)
    s = torch.searchsorted(
        mdp.rho0.cumsum(-1).float().expand(B, -1).contiguous(), torch.rand(B, 1, generator=g)
    ).squeeze(-1)
    alive = torch.ones(B)
    ret = torch.zeros(B)
    for t in range(T):
        feats = phi.index_select(0, s).view(R, episodes * A, n_features)
        pi = softmax_last(torch.bmm(feats, theta_blocks).view(B, A))
        a = torch.searchsorted(pi.cumsum(-1), torch.rand(B, 1, generator=g)).squeeze(-1).clamp_max(A - 1)
        state_action = s * A + a
        next_s = (
            torch.searchsorted(cdf.index_select(0, state_action), torch.rand(B, 1, generator=g))
            .squeeze(-1)
            .clamp_max(S - 1)
        )
        ret += alive * r_table.take(state_action * S + next_s) * mdp.gamma**t
        alive = alive * (~mdp.terminal[next_s]).float()
        s = next_s
    return ret.reshape(R, episodes).mean(1)
