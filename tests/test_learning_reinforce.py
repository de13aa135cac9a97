"""Learning on the short corridor: S&B per-step REINFORCE and registry-estimator ascent improve J."""

import numpy as np
import torch

from pglab.learning.ascent import ascend, exact_optimum
from pglab.learning.exact_batch import J_batch
from pglab.learning.sb_reinforce import reinforce, short_corridor_value
from pglab.learning.stats import iqm, iqm_stratified_bootstrap, mean_ci
from pglab.mdp.library import short_corridor

THETA0 = np.array([-1.47, 1.47])  # Pr[right] = 0.05


def _p_right(theta):
    return 1 / (1 + np.exp(-(theta[..., 0] - theta[..., 1])))


def test_sb_reinforce_improves_J_with_a_fixed_seed():
    run = reinforce(short_corridor(), THETA0, 2**-12, episodes=150, runs=10, seed=0, min_prob=0.05)
    v0 = short_corridor_value(_p_right(THETA0))
    v = short_corridor_value(np.clip(_p_right(run.theta[:, -1]), 0.05, 0.95))
    assert mean_ci(v)["lo"] > v0
    assert run.truncated == 0


def test_sb_baseline_beats_plain_reinforce_at_the_books_step_sizes():
    alpha = np.repeat([2**-13, 2**-9], 10)
    alpha_w = np.repeat([0.0, 2**-6], 10)
    run = reinforce(short_corridor(), THETA0, alpha, episodes=150, runs=20, seed=1, alpha_w=alpha_w, min_prob=0.05)
    last = run.returns[:, -30:].mean(1)
    diff = last[10:] - last[:10]  # independent groups: Welch-style bound
    se = np.sqrt(last[10:].var(ddof=1) / 10 + last[:10].var(ddof=1) / 10)
    assert diff.mean() - 2.1 * se > 0


def test_sb_reinforce_is_reproducible():
    a = reinforce(short_corridor(), THETA0, 2**-12, episodes=20, runs=3, seed=5, min_prob=0.05)
    b = reinforce(short_corridor(), THETA0, 2**-12, episodes=20, runs=3, seed=5, min_prob=0.05)
    np.testing.assert_array_equal(a.returns, b.returns)
    np.testing.assert_array_equal(a.theta, b.theta)


def test_registry_reinforce_ascent_improves_J():
    mdp = short_corridor(horizon=100)
    run = ascend(
        mdp, "reinforce", torch.tensor(THETA0), alpha=0.05, episodes=8, updates=3, seeds=10, seed=0, max_step_norm=0.5
    )
    assert mean_ci(run.J[:, -1])["lo"] > run.J[0, 0]
    assert run.J.shape == (10, 4) and list(run.episodes) == [0, 8, 16, 24]


def test_exact_optimum_is_the_books_value():
    J, _ = exact_optimum(short_corridor(), torch.zeros(2, dtype=torch.float64))
    assert abs(J - (-11.65685)) < 1e-4
    assert J_batch(short_corridor(), torch.zeros(1, 2))[0] < J


def test_iqm_and_its_stratified_bootstrap():
    x = np.array([0.0, 1, 2, 3, 4, 5, 6, 100])
    assert iqm(x) == np.mean([2, 3, 4, 5])
    iv = iqm_stratified_bootstrap({"a": x, "b": x + 1}, resamples=200, seed=0)
    assert iv["lo"] <= iv["value"] <= iv["hi"]
