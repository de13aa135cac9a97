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

from pglab.estimators.sampling import MASK_KEY, check_estimate_args, episode_chunks
from pglab.estimators.score_function import Estimates, reinforce_loss
from pglab.mdp.tabular import TabularMDP
from pglab.policies.loglinear import actor_theta, linear_value_operator

CRITICS = ("q", "advantage", "td", "compatible", "generic")


def _fold_solve(A: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Per-(k, fold) solutions of A w = b (pseudo-inverse: features may be collinear)."""
    return (torch.linalg.pinv(A) @ b.unsqueeze(-1)).squeeze(-1)


def _cross_fit(X: torch.Tensor, Y: torch.Tensor, target: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    """Weights [k, N, p] for each episode, fitted on the other fold.

    Solves sum_{fold, t} weight X (Y)^T w = sum weight X target per fold: with
    Y = X a weighted least-squares fit, with Y = X - gamma X' the TD(0) fixed point.
    X, Y [k, N, T, p]; target, weight [k, N, T].
    """
    N = X.shape[1]
    fold = torch.arange(N) % 2
    ws = []
    for f in (0, 1):
        sel = weight * (fold == f).to(X.dtype)[None, :, None]
        A = torch.einsum("kntp,kntq->kpq", X * sel[..., None], Y)
        b = torch.einsum("kntp,knt->kp", X * sel[..., None], target)
        ws.append(_fold_solve(A, b))
    w = torch.stack(ws, dim=1)  # [k, 2, p]
    return w[:, 1 - fold]


def _next_step(x: torch.Tensor, alive_next: torch.Tensor) -> torch.Tensor:
    """x_{t+1} of the same episode ([..., T, p]), zero where the episode has ended."""
    nxt = torch.cat([x[:, :, 1:], torch.zeros_like(x[:, :, :1])], dim=2)
    return nxt * alive_next[..., None]


def _full_fit(X: torch.Tensor, target: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    """Weighted least squares on all N episodes of each repetition: w [k, p]."""
    A = torch.einsum("kntp,kntq->kpq", X * weight[..., None], X)
    b = torch.einsum("kntp,knt->kp", X * weight[..., None], target)
    return _fold_solve(A, b)


def _signal(td: TensorDictBase, mdp: TabularMDP, critic: str) -> tuple[torch.Tensor, torch.Tensor | None]:
    """U_t [k, N, T] from the batch, with cross-fitted critics, and the compatible critic's w [k, d].

    The compatible w is fitted on all N episodes (not cross-fitted): it solves
    F_hat w = g_hat with F_hat = (1/N) sum gamma^t psi psi^T, the sample version of
    F w = grad J, so it estimates the natural gradient F^{-1} grad J (Theorem 9.2).
    """
    f64 = torch.float64
    m = td[MASK_KEY].squeeze(-1).to(f64)
    phi_all = td["observation"].to(f64)  # [k, N, T, A, d]
    a = td["action"]
    pi = torch.softmax(td["logits"].to(f64), -1)
    phi = phi_all.gather(-2, a[..., None, None].expand(*a.shape, 1, phi_all.shape[-1])).squeeze(-2)
    psi = phi - (pi[..., None] * phi_all).sum(-2)
    r = td["next", "reward"].squeeze(-1).to(f64)
    gamma_t = mdp.gamma ** td["step_count"].squeeze(-1).to(f64)
    # The episode goes on after step t iff step t + 1 is still in it (the mask is
    # monotone in t: it drops the steps after the end and the absorbed ones).
    alive_next = torch.cat([m[..., 1:], torch.zeros_like(m[..., :1])], -1)
    if critic in ("compatible", "generic"):
        G = td["value_target"].squeeze(-1).to(f64)  # Monte-Carlo return-to-go (TD(lambda = 1))
        X = psi if critic == "compatible" else phi
        W = _cross_fit(X, X, G, m * gamma_t)
        w_all = _full_fit(X, G, m * gamma_t) if critic == "compatible" else None
        return torch.einsum("kntp,knp->knt", X, W), w_all
    if critic in ("q", "advantage"):
        ones = torch.ones_like(phi[..., :1])
        X = torch.cat([phi, ones], -1)
        Xn = _next_step(X, alive_next)
        W = _cross_fit(X, X - mdp.gamma * Xn, r, m)
        Q = torch.einsum("kntp,knp->knt", X, W)
        if critic == "q":
            return Q, None
        Q_all = torch.einsum("kntad,knd->knta", phi_all, W[..., :-1]) + W[..., -1][:, :, None, None]
        return Q - (pi * Q_all).sum(-1), None
    if critic == "td":
        x = td["state_features"].to(f64)
        xn = td["next", "state_features"].to(f64) * alive_next[..., None]
        V = _cross_fit(x, x - mdp.gamma * xn, r, m)
        v = torch.einsum("kntp,knp->knt", x, V)
        v_next = torch.einsum("kntp,knp->knt", xn, V)
        return r + mdp.gamma * v_next - v, None
    raise ValueError(f"critic must be one of {', '.join(CRITICS)}, got {critic!r}")


def _actor_critic(
    mdp: TabularMDP, theta: torch.Tensor, episodes: int, repetitions: int, seed: int, critic: str
) -> Estimates:
    if critic not in CRITICS:
        raise ValueError(f"critic must be one of {', '.join(CRITICS)}, got {critic!r}")
    if not isinstance(mdp, TabularMDP):
        raise ValueError(f"{getattr(mdp, 'name', mdp)}: the actor-critic estimators need a tabular MDP")
    check_estimate_args(mdp, theta, episodes, repetitions)
    start = time.perf_counter()
    gs, steps, ws = [], [], []
    for actor, td in episode_chunks(mdp, theta, episodes, repetitions, seed):
        k = td.shape[0]
        loss = reinforce_loss(actor, linear_value_operator(torch.zeros(k, episodes, mdp.n_features + 1)), mdp.gamma)
        with torch.no_grad():
            loss.value_estimator(td)  # G_t, used by the Monte-Carlo-fitted critics
            U, w = _signal(td, mdp, critic)
        if w is not None:
            ws.append(w)
        gamma_t = mdp.gamma ** td["step_count"].to(torch.float64)
        td["advantage"] = (U.unsqueeze(-1) * gamma_t).to(td["value_target"].dtype)
        theta_k = actor_theta(actor)
        theta_k.grad = None
        loss(td)["loss_actor"].backward()
        gs.append(-theta_k.grad.detach().to(torch.float64) / episodes)
        steps.append(td[MASK_KEY].sum((1, 2, 3)))
    return Estimates(
        g=torch.cat(gs),
        episodes=episodes,
        env_steps=torch.cat(steps),
        seconds=time.perf_counter() - start,
        critic_weights=torch.cat(ws) if ws else None,
    )


def _make(critic: str, doc: str) -> Callable[..., Estimates]:
    def estimator(mdp: TabularMDP, theta: torch.Tensor, episodes: int, repetitions: int = 1, seed: int = 0) -> Estimates:
        return _actor_critic(mdp, theta, episodes, repetitions, seed, critic)

    estimator.__name__ = f"ac_{critic}"
    estimator.__doc__ = doc
    return estimator


ac_q = _make("q", "Actor-critic with a SARSA critic: U_t = Q(s_t, a_t; w) (§9.4).")
ac_advantage = _make("advantage", "Actor-critic with the advantage A = Q(s, a; w) - V(s; w), V = E_pi Q (§9.4).")
ac_td = _make("td", "Actor-critic with the TD error Gamma_t = r_t + gamma V(s_{t+1}) - V(s_t) (§9.4).")
ac_compatible = _make("compatible", "Compatible critic Q_w = psi^T w, least squares (Theorem 9.2).")
ac_generic = _make("generic", "Generic critic Q_w = phi^T w, the same least squares (not covered by Theorem 9.2).")
