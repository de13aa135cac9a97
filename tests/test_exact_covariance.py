"""The exact covariance of a per-episode estimate: brute-force enumeration, the exact gradient, pglab's samples.

Enumeration sums over every trajectory of MDPs small enough to list (independent
of the recursion: it computes each trajectory's g_hat from its definition).  The
sampled checks draw K = 10^4 one-episode estimates from pglab's own estimators and
compare each entry of the sample covariance with the exact one, in units of the
entry's standard error (from the fourth moments of the same samples), with a
Bonferroni bound over the d(d+1)/2 entries: false-failure rate <= 1e-3 per test.
"""

import dataclasses
import functools
import math

import numpy as np
import pytest
import torch
from scipy import stats

import pglab
from pglab.analysis.gradient_quality import gradient_quality
from pglab.estimators.registry import estimate
from pglab.estimators.score_function import score_function_estimate
from pglab.mdp import exact
from pglab.mdp.exact_covariance import SPECS, EstimatorSpec, exact_covariance, fitted_baseline_limit
from pglab.mdp.library import garnet, short_corridor
from pglab.mdp.tabular import TabularMDP

F64 = torch.float64


def terminating_mdp(seed: int = 0, horizon: int = 4, gamma: float = 0.8) -> TabularMDP:
    """4 states (3 terminal), 2 actions, rewards r(s, a, s') that depend on s', 3 random features."""
    g = torch.Generator().manual_seed(seed)
    S, A, d = 4, 2, 3
    P = torch.rand(S, A, S, generator=g, dtype=F64) + 0.1
    P = P / P.sum(-1, keepdim=True)
    r = torch.randn(S, A, S, generator=g, dtype=F64)
    rho0 = torch.tensor([0.5, 0.3, 0.2, 0.0], dtype=F64)
    terminal = torch.tensor([False, False, False, True])
    phi = torch.randn(S, A, d, generator=g, dtype=F64)
    return TabularMDP(P, r, rho0, terminal, phi, gamma=gamma, horizon=horizon, name="terminating")


ENUMERABLE = {
    "terminating": lambda: terminating_mdp(horizon=3),
    "short_corridor_T5": lambda: short_corridor(horizon=5),
    "garnet_tiny": lambda: garnet(n_states=3, n_actions=2, branching=2, n_features=2, gamma=0.9, horizon=4, seed=5),
}


@functools.cache
def trajectories(mdp_name: str) -> list:
    """Every trajectory (probability, states, actions, rewards) of at most T steps, by depth-first search."""
    return list(_trajectories(ENUMERABLE[mdp_name]()))


def _trajectories(mdp: TabularMDP):
    pi = exact.policy_probs(mdp.phi, THETAS[mdp.name]).numpy()
    P, r = mdp.P.numpy(), mdp.r.numpy()

    def extend(prob, states, actions, rewards):
        t, s = len(actions), states[-1]
        if t == mdp.horizon or (t > 0 and bool(mdp.terminal[s])):
            yield prob, states[:t], actions, rewards
            return
        for a in range(mdp.n_actions):
            for s_next in range(mdp.n_states):
                p = pi[s, a] * P[s, a, s_next]
                if p > 0:
                    yield from extend(prob * p, states + [s_next], actions + [a], rewards + [r[s, a, s_next]])

    for s0 in range(mdp.n_states):
        if mdp.rho0[s0] > 0:
            yield from extend(float(mdp.rho0[s0]), [s0], [], [])


THETAS = {
    "terminating": torch.tensor([0.3, -0.5, 0.8], dtype=F64),
    "short_corridor": torch.tensor([0.2, -0.1], dtype=F64),
    "garnet_d2": torch.tensor([0.4, -0.7], dtype=F64),
}


def brute_force(mdp_name: str, spec: EstimatorSpec) -> tuple[np.ndarray, np.ndarray]:
    """E[g_hat] and Cov[g_hat] by summing g_hat(tau) over every trajectory, from the estimator's definition."""
    mdp = ENUMERABLE[mdp_name]()
    theta = THETAS[mdp.name]
    psi = exact.score(mdp.phi, theta).numpy()
    sol = exact.solve(mdp, theta)
    Q, V = sol.Q.numpy(), sol.V.numpy()
    if spec.baseline == "optimal":
        b = np.broadcast_to(exact.optimal_state_baseline(mdp, theta).numpy(), V.shape)
    elif spec.baseline == "value":
        b = V
    elif spec.baseline == "value_fit":
        b = np.broadcast_to(fitted_baseline_limit(mdp, theta).numpy(), V.shape)
    elif isinstance(spec.baseline, float):
        b = np.full(V.shape, spec.baseline)
    else:
        b = np.zeros(V.shape)
    w_compatible = exact.compatible_critic_weights(mdp, theta).numpy()
    d = mdp.n_features
    first, second, total = np.zeros(d), np.zeros((d, d)), 0.0
    for prob, states, actions, rewards in trajectories(mdp_name):
        L = len(actions)
        discounts = mdp.gamma ** np.arange(L)
        G = np.array([sum(mdp.gamma ** (k - t) * rewards[k] for k in range(t, L)) for t in range(L)])
        omega = discounts if spec.discount_weight else np.ones(L)
        scores = [psi[states[t], actions[t]] for t in range(L)]
        if spec.form == "whole_return":
            c = 0.0 if spec.baseline == "none" else float(spec.baseline)
            g_hat = (G[0] - c) * np.sum(scores, axis=0)
        elif spec.form == "reward_to_go":
            g_hat = sum(omega[t] * (G[t] - b[t, states[t]]) * scores[t] for t in range(L))
        else:
            s_a = [(states[t], actions[t]) for t in range(L)]
            U = {
                "q": [Q[t][s_a[t]] for t in range(L)],
                "advantage": [Q[t][s_a[t]] - V[t, s_a[t][0]] for t in range(L)],
                "compatible": [scores[t] @ w_compatible for t in range(L)],
            }[spec.critic]
            g_hat = sum(omega[t] * U[t] * scores[t] for t in range(L))
        first += prob * g_hat
        second += prob * np.outer(g_hat, g_hat)
        total += prob
    assert total == pytest.approx(1.0, abs=1e-12)
    return first, second - np.outer(first, first)


ALL_SPECS = {
    **SPECS,
    "constant_baseline": EstimatorSpec(baseline=-1.5),
    "whole_return_c": EstimatorSpec(form="whole_return", baseline=0.7),
}


@pytest.mark.parametrize("mdp_name", ENUMERABLE)
@pytest.mark.parametrize("spec_name", ALL_SPECS)
def test_matches_enumeration_of_every_trajectory(mdp_name, spec_name):
    mdp = ENUMERABLE[mdp_name]()
    spec = ALL_SPECS[spec_name]
    moments = exact_covariance(mdp, THETAS[mdp.name], spec)
    mean, cov = brute_force(mdp_name, spec)
    np.testing.assert_allclose(moments.mean.numpy(), mean, rtol=0, atol=1e-10)
    np.testing.assert_allclose(moments.cov.numpy(), cov, rtol=0, atol=1e-10)
    assert np.abs(cov).max() > 1e-4  # a covariance worth checking


UNBIASED = [name for name in ALL_SPECS if name not in ("reinforce_no_discount_weight",)]


@pytest.mark.parametrize("spec_name", UNBIASED)
def test_mean_is_the_exact_gradient(spec_name):
    mdp = garnet(n_states=6, n_actions=3, branching=3, n_features=4, gamma=0.9, horizon=12, seed=1)
    theta = torch.tensor([0.5, -0.3, 0.2, 0.9], dtype=F64)
    moments = exact_covariance(mdp, theta, ALL_SPECS[spec_name])
    torch.testing.assert_close(moments.mean, pglab.exact_gradient(mdp, theta), rtol=0, atol=1e-10)


def test_gamma_weight_dropping_is_biased_and_baselines_shrink_the_variance():
    mdp = garnet(n_states=6, n_actions=3, branching=3, n_features=4, gamma=0.9, horizon=12, seed=1)
    theta = torch.tensor([0.5, -0.3, 0.2, 0.9], dtype=F64)
    dropped = exact_covariance(mdp, theta, "reinforce_no_discount_weight").mean
    assert float((dropped - pglab.exact_gradient(mdp, theta)).norm()) > 1e-2
    plain = exact_covariance(mdp, theta, "reinforce").variance
    assert exact_covariance(mdp, theta, "reinforce_value_baseline").variance < plain
    assert (
        exact_covariance(mdp, theta, "ac_exact_advantage").variance
        < exact_covariance(mdp, theta, "ac_exact_q").variance
    )


def test_refuses_what_it_cannot_compute():
    with pytest.raises(ValueError, match="finite horizon"):
        exact_covariance(short_corridor(horizon=None), torch.zeros(2, dtype=F64), "reinforce")
    with pytest.raises(KeyError, match="no exact covariance for 'ac_td'"):
        exact_covariance(short_corridor(horizon=3), torch.zeros(2, dtype=F64), "ac_td")
    with pytest.raises(ValueError, match="whole_return form takes a constant baseline only"):
        EstimatorSpec(form="whole_return", baseline="optimal")
    with pytest.raises(ValueError, match=r"baseline table must be \[S=4\] or \[T=3, S=4\]"):
        exact_covariance(short_corridor(horizon=3), torch.zeros(2, dtype=F64), EstimatorSpec(baseline=torch.zeros(5)))


# ---- pglab's sampled estimates against the exact covariance --------------------------------------------

SAMPLED_K = 10_000
FALSE_FAILURE = 1e-3


def sample_mdp() -> TabularMDP:
    return garnet(n_states=5, n_actions=3, branching=2, n_features=3, gamma=0.9, horizon=8, seed=7)


SAMPLE_THETA = torch.tensor([0.4, -0.6, 0.3], dtype=F64)


def covariance_z_scores(G: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """(S_ij - Sigma_ij) / se(S_ij) for the upper triangle, se from the samples' fourth moments."""
    centred = G - G.mean(0)
    K = G.shape[0]
    rows, cols = np.triu_indices(G.shape[1])
    products = centred[:, rows] * centred[:, cols]
    sample = products.sum(0) / (K - 1)
    se = products.std(0, ddof=1) / math.sqrt(K)
    return (sample - cov[rows, cols]) / se


def within_standard_error(G: np.ndarray, cov: np.ndarray) -> bool:
    """Every entry within the Bonferroni z of the false-failure rate (two-sided)."""
    z = covariance_z_scores(G, cov)
    return bool(np.all(np.abs(z) <= stats.norm.isf(FALSE_FAILURE / (2 * z.size))))


def sampled(name: str, seed: int) -> np.ndarray:
    if name in ("reinforce", "reinforce_optimal_baseline", "reinforce_no_discount_weight"):
        g = estimate(sample_mdp(), SAMPLE_THETA, name, episodes=1, repetitions=SAMPLED_K, seed=seed).g
    elif name == "constant_baseline":
        g = score_function_estimate(sample_mdp(), SAMPLE_THETA, 1, SAMPLED_K, seed, lambda G, mask: G + 1.5).g
    else:  # whole return G_0 sum_t psi_t: the signal G_0 / gamma^t, which the estimator weights by gamma^t
        gamma = sample_mdp().gamma

        def whole_return(G, mask):
            return G[..., :1] * gamma ** -torch.arange(G.shape[-1], dtype=G.dtype)

        g = score_function_estimate(sample_mdp(), SAMPLE_THETA, 1, SAMPLED_K, seed, whole_return).g
    return g.numpy()


SAMPLED_SPECS = {
    "reinforce": "reinforce",
    "reinforce_optimal_baseline": "reinforce_optimal_baseline",
    "reinforce_no_discount_weight": "reinforce_no_discount_weight",
    "constant_baseline": EstimatorSpec(baseline=-1.5),
    "whole_return": "reinforce_whole_return",
}


@pytest.mark.parametrize("name", SAMPLED_SPECS)
def test_pglab_estimators_sample_the_exact_covariance(name):
    exact_moments = exact_covariance(sample_mdp(), SAMPLE_THETA, SAMPLED_SPECS[name])
    G = sampled(name, seed=11)
    assert within_standard_error(G, exact_moments.cov.numpy())


def test_the_same_check_catches_a_broken_covariance():
    """The optimal baseline's samples against the formula without the baseline, and against 5 SE added."""
    G = sampled("reinforce_optimal_baseline", seed=11)
    without_baseline = exact_covariance(sample_mdp(), SAMPLE_THETA, "reinforce").cov.numpy()
    assert not within_standard_error(G, without_baseline)
    cov = exact_covariance(sample_mdp(), SAMPLE_THETA, "reinforce_optimal_baseline").cov.numpy()
    shifted = cov.copy()
    centred = G - G.mean(0)
    shift = 5 * (centred[:, 0] ** 2).std(ddof=1) / math.sqrt(G.shape[0])
    shifted[0, 0] += shift
    assert not within_standard_error(G, shifted)


@pytest.mark.slow  # a coverage study of bootstrap intervals
def test_bootstrap_variance_intervals_cover_the_exact_variance():
    """The study's percentile-bootstrap CI of tr Cov, over many seeds, against the exact variance.

    M = 200 groups of K = 200 one-episode estimates (the study's K; one call of the
    estimator), each with gradient_quality's 95% CI.  Measured: 181/200 = 0.905, Clopper-Pearson
    95% [0.856, 0.942]: the percentile bootstrap under-covers a variance (its sampling
    distribution is right-skewed).  Asserted: the coverage's 99% interval meets [0.85, 0.95]
    (false-failure rate <= 1% for any true coverage in that band).
    """
    groups, per_group = 200, 200
    mdp = sample_mdp()
    G = estimate(mdp, SAMPLE_THETA, "reinforce_optimal_baseline", episodes=1, repetitions=groups * per_group, seed=3)
    exact_var = exact_covariance(mdp, SAMPLE_THETA, "reinforce_optimal_baseline").variance
    grad = pglab.exact_gradient(mdp, SAMPLE_THETA).numpy()
    rng = np.random.default_rng(0)
    covered = 0
    for block in G.g.numpy().reshape(groups, per_group, -1):
        interval = gradient_quality(block, grad, n_boot=400, rng=rng)["variance"]
        covered += interval.lo <= exact_var <= interval.hi
    ci = stats.binomtest(covered, groups).proportion_ci(0.99, method="exact")
    assert ci.high >= 0.85 and ci.low <= 0.95, (covered, groups)


def test_exact_covariance_is_public():
    assert pglab.exact_covariance is exact_covariance
    assert dataclasses.is_dataclass(EstimatorSpec)
