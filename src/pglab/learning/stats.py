"""Intervals over seeds: mean with a 95% t interval, IQM with stratified bootstrap (Agarwal et al. 2021)."""

from __future__ import annotations

import numpy as np
from scipy import stats

from pglab.analysis.intervals import t_interval


def mean_ci(x) -> dict:
    """Mean over runs with a two-sided 95% Student-t interval: {value, lo, hi, n}."""
    return t_interval(x)


def iqm(x: np.ndarray, axis: int = -1) -> np.ndarray:
    """Interquartile mean: the mean of the middle 50% of runs (robust to a few outliers)."""
    return stats.trim_mean(np.asarray(x, dtype=float), 0.25, axis=axis)


def iqm_stratified_bootstrap(scores: dict[str, np.ndarray], resamples: int, seed: int) -> dict:
    """IQM of all runs of all tasks with a 95% percentile CI by stratified bootstrap.

    Each resample draws runs with replacement *within* each task (the strata),
    pools them and takes the IQM, as ``rliable`` does for aggregate scores.

    Args:
        scores: task -> [runs] normalised scores.
        resamples: bootstrap resamples.
        seed: seed of the resampling generator.
    """
    rng = np.random.default_rng(seed)
    pooled = np.concatenate([np.asarray(v, float) for v in scores.values()])
    boot = np.empty(resamples)
    for b in range(resamples):
        parts = [v[rng.integers(0, len(v), len(v))] for v in (np.asarray(v, float) for v in scores.values())]
        boot[b] = iqm(np.concatenate(parts))
    lo, hi = np.percentile(boot, [2.5, 97.5])
    return {"value": float(iqm(pooled)), "lo": float(lo), "hi": float(hi), "n": int(pooled.size)}


def band(x: np.ndarray) -> dict[str, np.ndarray]:
    """Per-column mean and 95% t band of x [runs, points] (curves over seeds)."""
    x = np.asarray(x, float)
    n = x.shape[0]
    mean = x.mean(0)
    if n < 2:
        return {"mean": mean, "lo": mean * np.nan, "hi": mean * np.nan}
    half = stats.t.ppf(0.975, n - 1) * x.std(0, ddof=1) / np.sqrt(n)
    return {"mean": mean, "lo": mean - half, "hi": mean + half}
