"""Coverage of the variance-ratio interval on heavy-tailed estimates (the reason it is not a percentile bootstrap)."""

import numpy as np
import pytest

from pglab.analysis.gradient_quality import ratio_interval, variance_ratio


@pytest.mark.parametrize("dist", ["lognormal", "t4"])
def test_variance_ratio_interval_covers_on_heavy_tails(dist):
    """300 trials, K = 200, true ratio 4: coverage >= 95% - 3 SE of a binomial proportion (= 0.912)."""
    rng = np.random.default_rng(1)
    trials, hits = 300, 0
    for _ in range(trials):
        if dist == "lognormal":
            A, B = 2 * np.exp(rng.normal(size=(200, 2))), np.exp(rng.normal(size=(200, 2)))
        else:
            A, B = 2 * rng.standard_t(4, size=(200, 2)), rng.standard_t(4, size=(200, 2))
        iv = variance_ratio(A, B)
        hits += iv.lo <= 4.0 <= iv.hi
    assert hits / trials >= 0.95 - 3 * np.sqrt(0.95 * 0.05 / trials)


def test_ratio_of_means_and_methods():
    rng = np.random.default_rng(0)
    a, b = rng.exponential(2.0, 400), rng.exponential(1.0, 400)
    for method in ("jackknife_log", "percentile"):
        iv = ratio_interval(a, b, lambda x: x.mean(-1), n_boot=500, rng=rng, method=method)
        assert iv.lo < a.mean() / b.mean() < iv.hi
    with pytest.raises(ValueError, match="jackknife_log or percentile"):
        ratio_interval(a, b, lambda x: x.mean(-1), method="bca")
