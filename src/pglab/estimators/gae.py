"""GAE(lambda) actor-critic (docs/DESIGN.md, *GAE(λ)*; lecture §9.4 with Schulman et al. 2016's advantage).

From N complete episodes at a fixed theta,

    g_hat   = (1/N) sum_episodes sum_t gamma^t A_t grad log pi(a_t|s_t; theta),
    A_t     = sum_{l >= 0} (gamma lambda)^l delta_{t+l},
    delta_t = r_t + gamma V(s_{t+1}) - V(s_t)       (V(s_T) = V(terminal) = 0),

with A_t computed by TorchRL's ``GAE`` value estimator.  The critic V(s; w) =
x(s)^T w is linear in the critics' features x(s) = [mean_a phi(s, a), 1] and
fitted by Monte-Carlo regression of G_t on x(s_t), *cross-fitted* exactly as
``reinforce_baseline``'s baseline (:func:`pglab.estimators.least_squares.cross_fit`:
episode n is scored with the w of the other fold), so V never depends on the
episode it scores.

lambda interpolates between the two signals of §9.4: lambda = 1 telescopes to
A_t = G_t - V(s_t), REINFORCE with the learned baseline (unbiased for any V that
ignores the episode's own actions); lambda = 0 is the TD error delta_t (the
lowest variance, biased wherever V is not the true value).  For lambda < 1,
E[A_t | s_t, a_t] = Q_t(s_t, a_t) - V(s_t) + sum_{l >= 1} gamma^l lambda^(l-1) (1 - lambda)
E[V(s_{t+l}) - V_{t+l}(s_{t+l}) | s_t, a_t]: the bias is the critic's error at the
successor states, weighted by (1 - lambda).  Even a tabular V is in error on a
finite horizon, where the true value V_t(s) depends on t.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import torch
from torchrl.objectives.value import GAE

from pglab.estimators.least_squares import cross_fit
from pglab.estimators.sampling import MASK_KEY, check_estimate_args, episode_chunks
from pglab.estimators.score_function import Estimates, actor_gradient, estimates_from, reinforce_loss
from pglab.mdp.tabular import TabularMDP
from pglab.policies.loglinear import constant_value_operator, linear_value_operator

LAMBDA = 0.95
"""The default lambda of ``ac_gae`` (the study's ``gradient_study.gae.lam`` overrides it)."""


def _check_lambdas(lambdas: Sequence[float]) -> None:
    bad = [lam for lam in lambdas if not 0.0 <= float(lam) <= 1.0]
    if bad or not lambdas:
        raise ValueError(f"lambda must be in [0, 1], got {list(lambdas)}")


def gae_sweep(
    mdp: TabularMDP, theta: torch.Tensor, episodes: int, lambdas: Sequence[float], repetitions: int = 1, seed: int = 0
) -> list[Estimates]:
    """K estimates for each lambda, all from the *same* episodes and critics (common random numbers).

    Estimate k of every lambda reads the same N episodes, so differences between
    lambdas are not sampling noise between independent samples.  Each element of
    the result is what ``ac_gae(..., lam=lambdas[i])`` returns with the same seed
    (its ``seconds`` is the wall time of the whole sweep).
    """
    if not isinstance(mdp, TabularMDP):
        raise ValueError(f"{getattr(mdp, 'name', mdp)}: ac_gae needs a tabular MDP")
    _check_lambdas(lambdas)
    check_estimate_args(mdp, theta, episodes, repetitions)
    start = time.perf_counter()
    parts: list[list[tuple[torch.Tensor, torch.Tensor]]] = [[] for _ in lambdas]
    # The loss recomputes pi from the observation: no logits stored; x(s_{t+1}) for delta_t.
    for actor, chunk in episode_chunks(mdp, theta, episodes, repetitions, seed, ("logits",), ("state_features",)):
        loss = reinforce_loss(actor, constant_value_operator(), mdp.gamma)  # V = 0: the estimator yields G_t
        with torch.no_grad():
            loss.value_estimator(chunk)
        x = chunk["state_features"]
        critic = linear_value_operator(cross_fit(x, x, chunk["value_target"].squeeze(-1), chunk[MASK_KEY].squeeze(-1)))
        with torch.no_grad():
            # V(s_t) and V(s_{t+1}) once for all lambdas: GAE reads them instead of calling the critic
            # (which copies the whole batch per call: ~75x the cost of the recursion itself)
            chunk["state_value"] = critic(chunk.select("state_features"))["state_value"]
            chunk["next", "state_value"] = critic(chunk["next"].select("state_features"))["state_value"]
        gamma_t = mdp.gamma ** chunk["step_count"].to(torch.float64)
        for i, lam in enumerate(lambdas):
            gae = GAE(gamma=mdp.gamma, lmbda=float(lam), value_network=None, differentiable=False)
            with torch.no_grad():
                gae(chunk)  # advantage = sum_l (gamma lambda)^l delta_{t+l}, reset at each episode's end
            chunk["advantage"] = (chunk["advantage"].to(torch.float64) * gamma_t).to(chunk["value_target"].dtype)
            parts[i].append(actor_gradient(mdp, actor, loss, chunk, episodes))
    return [estimates_from(p, episodes, start) for p in parts]


def ac_gae(
    mdp: TabularMDP, theta: torch.Tensor, episodes: int, repetitions: int = 1, seed: int = 0, lam: float = LAMBDA
) -> Estimates:
    """GAE(lambda) actor-critic: A_t = sum_l (gamma lambda)^l delta_{t+l}, cross-fitted linear V (§9.4)."""
    return gae_sweep(mdp, theta, episodes, [lam], repetitions, seed)[0]
