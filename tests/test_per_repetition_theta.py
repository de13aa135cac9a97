"""theta of shape [K, d]: one theta per repetition, for every tabular estimator of the registry.

Identical rows must reproduce the shared-theta estimates exactly (same seed, same
draws); distinct rows must give each row its own gradient, checked against the
exact grad J of that row within the estimates' own standard error.
"""

import math

import numpy as np
import pytest
import torch
from scipy import stats

from pglab.estimators import ESTIMATORS, estimate
from pglab.mdp import garnet, grad_pgt, short_corridor


def _garnet():
    return garnet(n_states=10, n_actions=3, branching=3, n_features=4, gamma=0.9, horizon=20, seed=5)


@pytest.mark.parametrize("name", sorted(ESTIMATORS))
def test_identical_rows_reproduce_the_shared_theta_exactly(name):
    mdp = _garnet()
    theta = torch.tensor([0.3, -0.5, 0.2, 0.1], dtype=torch.float64)
    K = 6
    shared = estimate(mdp, theta, name, episodes=8, repetitions=K, seed=11)
    rows = estimate(mdp, theta.expand(K, -1).clone(), name, episodes=8, repetitions=K, seed=11)
    assert torch.equal(shared.g, rows.g)
    assert torch.equal(shared.env_steps, rows.env_steps)


@pytest.mark.parametrize("name", ["reinforce", "reinforce_baseline", "reinforce_optimal_baseline"])
def test_distinct_rows_get_their_own_unbiased_gradient(name):
    """Two thetas, K/2 repetitions each, interleaved: each half's mean is its own grad J (z-test per coordinate)."""
    mdp = short_corridor(horizon=100)
    a = torch.tensor([0.0, 0.5], dtype=torch.float64)
    b = torch.tensor([1.0, -1.0], dtype=torch.float64)
    K = 600
    theta = torch.stack([a, b] * (K // 2))
    G = estimate(mdp, theta, name, episodes=8, repetitions=K, seed=7).g.numpy()
    z = stats.norm.ppf(1 - 1e-3 / 4)  # Bonferroni over 2 rows x 2 coordinates
    for half, th in ((G[0::2], a), (G[1::2], b)):
        g = grad_pgt(mdp, th).numpy()
        se = half.std(0, ddof=1) / math.sqrt(len(half))
        assert np.all(np.abs(half.mean(0) - g) <= z * se), (name, half.mean(0), g, se)
    # and the two gradients really differ, so the test could fail
    ga, gb = grad_pgt(mdp, a).numpy(), grad_pgt(mdp, b).numpy()
    se_a = G[0::2].std(0, ddof=1) / math.sqrt(K // 2)
    assert np.any(np.abs(ga - gb) > 10 * se_a)


def test_distinct_rows_for_finite_differences_and_critics():
    """FD and the compatible critic follow each row's theta: per-row mean near the row's exact target."""
    mdp = _garnet()
    a = torch.tensor([0.3, -0.5, 0.2, 0.1], dtype=torch.float64)
    b = -a
    K = 200
    theta = torch.stack([a, b] * (K // 2))
    for name in ("fd_central", "ac_compatible"):
        G = estimate(mdp, theta, name, episodes=64, repetitions=K, seed=3).g.numpy()
        for half, th, other in ((G[0::2], a, b), (G[1::2], b, a)):
            g, g_other = grad_pgt(mdp, th).numpy(), grad_pgt(mdp, other).numpy()
            # closer to its own gradient than to the other row's (FD and critics are only nearly unbiased)
            assert np.linalg.norm(half.mean(0) - g) < 0.5 * np.linalg.norm(half.mean(0) - g_other), name


def test_theta_of_the_wrong_shape_is_rejected():
    mdp = short_corridor(horizon=10)
    with pytest.raises(ValueError, match=r"repetitions=3"):
        estimate(mdp, torch.zeros(4, 2), "reinforce", episodes=1, repetitions=3)
    with pytest.raises(ValueError, match=r"repetitions=3"):
        estimate(mdp, torch.zeros(2, 2), "fd_forward", episodes=1, repetitions=3)


def test_optimal_baseline_is_solved_per_row():
    from pglab.estimators.score_function import _optimal_baselines
    from pglab.mdp.exact import optimal_state_baseline

    mdp = short_corridor(horizon=50)
    rows = torch.tensor([[0.0, 0.5], [1.0, -1.0], [0.0, 0.5]], dtype=torch.float64)
    b = _optimal_baselines(mdp, rows, 3)
    for k in range(3):
        assert torch.allclose(b[k], optimal_state_baseline(mdp, rows[k]))
    assert not torch.allclose(b[0], b[1])
