"""Matching pennies: exact gradients, the cycling last iterate vs the converging time average, exploitability."""

import numpy as np
import pytest

from pglab.learning import pennies


def test_payoffs_come_from_openspiel_matrix_mp():
    U1, U2 = pennies.payoffs()
    np.testing.assert_array_equal(U1, [[1, -1], [-1, 1]])
    np.testing.assert_array_equal(U2, -U1)


def test_exact_gradient_matches_finite_differences():
    U1, U2 = pennies.payoffs()
    rng = np.random.default_rng(0)
    th1, th2 = rng.normal(size=(1, 2)), rng.normal(size=(1, 2))

    def u1(t1):
        return float(pennies.softmax(t1)[0] @ U1 @ pennies.softmax(th2)[0])

    g1, _ = pennies.exact_gradients(th1, th2, U1, U2)
    h = 1e-6
    fd = [(u1(th1 + h * e) - u1(th1 - h * e)) / (2 * h) for e in np.eye(2)[:, None, :]]
    np.testing.assert_allclose(g1[0], fd, atol=1e-8)


def test_time_average_ends_closer_to_nash_than_the_last_iterate():
    ex = pennies.simultaneous_gradient((0.8, 0.4), eta=0.5, iterations=400)
    assert ex.dist_to_nash(True)[0] < ex.dist_to_nash(False)[0]
    sa = pennies.simultaneous_gradient((0.8, 0.4), eta=0.5, iterations=400, runs=10, games=8, seed=0)
    d_avg, d_last = sa.dist_to_nash(True), sa.dist_to_nash(False)
    diff = d_last - d_avg
    # paired over seeds: the mean difference is positive beyond its own 95% t interval
    assert diff.mean() - 2.3 * diff.std(ddof=1) / np.sqrt(diff.size) > 0


def test_exploitability():
    assert pennies.exploitability(0.5) == pytest.approx(0.0)
    assert pennies.exploitability(0.99) == pytest.approx(0.98)
    assert pennies.exploitability(1 - 0.1 / 2) == pytest.approx(0.9)  # epsilon-greedy, eps = 0.1
    assert pennies.nash_conv(0.5, 0.5) == pytest.approx(0.0)
    assert pennies.nash_conv(0.9, 0.5) > 0
