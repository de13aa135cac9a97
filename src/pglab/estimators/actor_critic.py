"""Actor-critic estimators (lecture §9.4, Theorem 9.2): the actor's signal U_t comes from a critic.

All of them estimate grad J at a fixed theta from N complete episodes as

    g_hat = (1/N) sum_episodes sum_t gamma^t U_t grad log pi(a_t|s_t; theta),

with U_t given by a critic fitted on the *other* half of the episodes
(cross-fitting, as for the REINFORCE baseline), so that the critic never
depends on the episode it scores:

============== ========================================================= ==================
estimator      U_t                                                       critic fit
============== ========================================================= ==================
ac_q           Q(s_t, a_t; w),  Q = [phi(s, a), 1]^T w                    SARSA TD(0) fixed
                                                                          point (LSTD-Q)
ac_advantage   Q(s_t, a_t; w) - sum_b pi(b|s_t) Q(s_t, b; w)              same Q
ac_td          Gamma_t = r_t + gamma V(s_{t+1}; v) - V(s_t; v)            TD(0) fixed point
               V = x(s)^T v                                               (LSTD)
ac_compatible  psi(s_t, a_t)^T w  (compatible: grad_w Q = grad log pi)    least squares of
                                                                          G_t on psi_t
ac_generic     phi(s_t, a_t)^T w  (the raw encoding: not compatible)      least squares of
                                                                          G_t on phi_t
============== ========================================================= ==================

Theorem 9.2: with compatible features and the least-squares w,
E[psi Q_w] = E[psi Q^pi] = grad J, so ac_compatible's bias vanishes as the
critic's data grows (and w itself estimates the natural gradient F^{-1} grad J);
ac_generic's fit satisfies E[phi (Q - Q_w)] = 0, not E[psi (Q - Q_w)] = 0, so its
bias plateaus.  The TD critics are biased wherever their features cannot
represent the (time-dependent, horizon-T) values.

The least-squares regressions are weighted by gamma^t, the weight of step t in
grad J, so that the compatible normal equations read F_hat w = g_hat as in
:func:`pglab.mdp.exact.compatible_critic_weights`.  The actor's gradient is the
gradient of TorchRL's ``ReinforceLoss`` with U_t as the advantage (sum reduction
over the complete-episode mask, divided by N), exactly as for REINFORCE.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import torch
from tensordict import TensorDictBase

from pglab.estimators.least_squares import cross_fit, full_fit
from pglab.estimators.sampling import MASK_KEY, check_estimate_args, episode_chunks
from pglab.estimators.score_function import Estimates, actor_gradient, estimates_from, reinforce_loss
from pglab.mdp.tabular import TabularMDP
from pglab.policies.loglinear import constant_value_operator, softmax_last

CRITICS = ("q", "advantage", "td", "compatible", "generic")


def _next_step(x: torch.Tensor, alive_next: torch.Tensor) -> torch.Tensor:
    """x_{t+1} of the same episode ([..., T, p]), zero where the episode has ended."""
    nxt = torch.cat([x[:, :, 1:], torch.zeros_like(x[:, :, :1])], dim=2)
    return nxt * alive_next[..., None].to(x.dtype)


def _action_sum(weights: torch.Tensor, phi_all: torch.Tensor) -> torch.Tensor:
    """sum_b weights[..., b] phi_all[..., b, :] ([..., A] x [..., A, d] -> [..., d]).

    Unrolled over the few actions: ~1.6x faster than a broadcast product and sum
    over the action dim, and no [..., A, d] temporary.
    """
    out = weights[..., 0, None] * phi_all[..., 0, :]
    for b in range(1, phi_all.shape[-2]):
        out.addcmul_(weights[..., b, None], phi_all[..., b, :])
    return out


def _chosen(phi_all: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
    """phi(s_t, a_t) [..., d] from phi_all [..., A, d] and the actions [...]."""
    return phi_all.gather(-2, a[..., None, None].expand(*a.shape, 1, phi_all.shape[-1])).squeeze(-2)


def _signal(td: TensorDictBase, mdp: TabularMDP, critic: str) -> tuple[torch.Tensor, torch.Tensor | None]:
    """U_t [k, N, T] from the batch, with cross-fitted critics, and the compatible critic's w [k, d].

    The compatible w is fitted on all N episodes (not cross-fitted): it solves
    F_hat w = g_hat with F_hat = (1/N) sum gamma^t psi psi^T, the sample version of
    F w = grad J, so it estimates the natural gradient F^{-1} grad J (Theorem 9.2).

    Each critic reads only what it needs: the TD critic never touches the
    [k, N, T, A, d] observations; the others reduce them over the actions in
    float32 (psi = phi(s, a) - sum_b pi(b|s) phi(s, b), §9.2) before the
    float64 regressions.
    """
    f64 = torch.float64
    mask = td[MASK_KEY].squeeze(-1).to(f64)
    r = td["next", "reward"].squeeze(-1).to(f64)
    # The episode goes on after step t iff step t + 1 is still in it (the mask is
    # monotone in t: it drops the steps after the end and the absorbed ones).
    alive_next = torch.cat([mask[..., 1:], torch.zeros_like(mask[..., :1])], -1)
    if critic == "td":
        x = td["state_features"]
        x_next = td["next", "state_features"] * alive_next[..., None].to(x.dtype)
        V = cross_fit(x, x - mdp.gamma * x_next, r, mask)
        v = torch.einsum("kntp,knp->knt", x.to(f64), V)
        v_next = torch.einsum("kntp,knp->knt", x_next.to(f64), V)
        return r + mdp.gamma * v_next - v, None
    phi_all = td["observation"]  # [k, N, T, A, d] float32
    a = td["action"]
    if critic in ("compatible", "generic"):
        G = td["value_target"].squeeze(-1).to(f64)  # Monte-Carlo return-to-go (TD(lambda = 1))
        gamma_t = mdp.gamma ** td["step_count"].squeeze(-1).to(f64)
        if critic == "compatible":
            pi = softmax_last(td["logits"].to(phi_all.dtype))
            onehot = torch.nn.functional.one_hot(a, phi_all.shape[-2]).to(pi.dtype)
            regressors = _action_sum(onehot - pi, phi_all)  # psi
        else:
            regressors = _chosen(phi_all, a)
        weights = cross_fit(regressors, regressors, G, mask * gamma_t)
        w_all = full_fit(regressors, G, mask * gamma_t) if critic == "compatible" else None
        return torch.einsum("kntp,knp->knt", regressors.to(f64), weights), w_all
    # q, advantage: Q(s, a; w) = [phi(s, a), 1]^T w, SARSA TD(0) fixed point.
    phi = _chosen(phi_all, a)
    regressors = torch.cat([phi, torch.ones_like(phi[..., :1])], -1)
    regressors_next = _next_step(regressors, alive_next)
    weights = cross_fit(regressors, regressors - mdp.gamma * regressors_next, r, mask)
    Q = torch.einsum("kntp,knp->knt", regressors.to(f64), weights)
    if critic == "q":
        return Q, None
    pi = softmax_last(td["logits"].to(f64))
    # float64 like Q, so that Q - sum_b pi(b) Q(s, b) cancels exactly where pi is one-hot.
    Q_all = torch.einsum("kntad,knd->knta", phi_all.to(f64), weights[..., :-1]) + weights[..., -1][:, :, None, None]
    return Q - (pi * Q_all).sum(-1), None


def _actor_critic(
    mdp: TabularMDP, theta: torch.Tensor, episodes: int, repetitions: int, seed: int, critic: str
) -> Estimates:
    if critic not in CRITICS:
        raise ValueError(f"critic must be one of {', '.join(CRITICS)}, got {critic!r}")
    if not isinstance(mdp, TabularMDP):
        raise ValueError(f"{getattr(mdp, 'name', mdp)}: the actor-critic estimators need a tabular MDP")
    check_estimate_args(mdp, theta, episodes, repetitions)
    start = time.perf_counter()
    parts, natural_ws = [], []
    # Store only what the critic reads: x(s) for the TD critic, the logits (pi) for
    # the compatible and advantage critics.
    discard = (() if critic == "td" else ("state_features",)) + (
        () if critic in ("compatible", "advantage") else ("logits",)
    )
    next_keys = ("state_features",) if critic == "td" else ()  # x(s_{t+1}) of the TD error
    for actor, chunk in episode_chunks(mdp, theta, episodes, repetitions, seed, discard, next_keys):
        loss = reinforce_loss(actor, constant_value_operator(), mdp.gamma)  # V = 0: the estimator yields G_t
        with torch.no_grad():
            loss.value_estimator(chunk)  # G_t, used by the Monte-Carlo-fitted critics
            signal, natural_w = _signal(chunk, mdp, critic)
        if natural_w is not None:
            natural_ws.append(natural_w)
        gamma_t = mdp.gamma ** chunk["step_count"].to(torch.float64)
        chunk["advantage"] = (signal.unsqueeze(-1) * gamma_t).to(chunk["value_target"].dtype)
        parts.append(actor_gradient(mdp, actor, loss, chunk, episodes))
    return estimates_from(parts, episodes, start, natural_ws)


def _make(critic: str, doc: str) -> Callable[..., Estimates]:
    def estimator(
        mdp: TabularMDP, theta: torch.Tensor, episodes: int, repetitions: int = 1, seed: int = 0
    ) -> Estimates:
        return _actor_critic(mdp, theta, episodes, repetitions, seed, critic)

    estimator.__name__ = f"ac_{critic}"
    estimator.__doc__ = doc
    return estimator


ac_q = _make("q", "Actor-critic with a SARSA critic: U_t = Q(s_t, a_t; w) (§9.4).")
ac_advantage = _make("advantage", "Actor-critic with the advantage A = Q(s, a; w) - V(s; w), V = E_pi Q (§9.4).")
ac_td = _make("td", "Actor-critic with the TD error Gamma_t = r_t + gamma V(s_{t+1}) - V(s_t) (§9.4).")
ac_compatible = _make("compatible", "Compatible critic Q_w = psi^T w, least squares (Theorem 9.2).")
ac_generic = _make("generic", "Generic critic Q_w = phi^T w, the same least squares (not covered by Theorem 9.2).")
