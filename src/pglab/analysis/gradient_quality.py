"""How good are K estimates g_1..g_K of a known gradient g = grad J (docs/DESIGN.md, "The gradient study")?

    bias     = sqrt(max(0, ||mean_k g_k - g||^2 - tr S / K))   (debiased: the plug-in
               ||mean - g|| is >= sqrt(tr S / K) on average even when E[g_k] = g)
    variance = tr Cov(g_k)                       (unbiased sample covariance)
    MSE      = mean_k || g_k - g ||^2            (= bias^2 + variance with the debiased bias)
    rel_MSE  = MSE / ||g||^2
    cosine   = mean_k cos(g_k, g)

Each with a 95% percentile bootstrap CI over the K estimates (ratios of two
estimators' statistics: a jackknife interval on the log ratio, see
:func:`ratio_interval`), and a test of
H0: E[g_k] = g (Hotelling's T^2 on the subspace the estimates span).  The
squared bias's bootstrap distribution is centred on the plug-in ||mean - g||^2,
i.e. tr S / K above the debiased estimate, so it is shifted back onto the
estimate before its quantiles are taken (then clipped at 0 and square-rooted):
with E[g_k] = g the CI covers 0 about 95% of the time.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats

STATISTICS = ("bias", "variance", "mse", "rel_mse", "cosine")


def _stats(G: np.ndarray, g: np.ndarray) -> dict[str, np.ndarray]:
    """The statistics of estimates G [..., K, d] against g [d], vectorised over leading dims."""
    K = G.shape[-2]
    mean = G.mean(-2)
    err = G - g
    mse = (err**2).sum(-1).mean(-1)
    variance = ((G - mean[..., None, :]) ** 2).sum(-1).sum(-1) / max(K - 1, 1)
    norms = np.linalg.norm(G, axis=-1) * np.linalg.norm(g)
    cos = np.where(norms > 0, (G @ g) / np.where(norms > 0, norms, 1.0), 0.0)
    grad_sq = float(g @ g)
    return {
        "bias2": ((mean - g) ** 2).sum(-1) - variance / K,
        "variance": variance,
        "mse": mse,
        "rel_mse": mse / grad_sq if grad_sq > 0 else np.full_like(mse, np.nan),
        "cosine": cos.mean(-1),
    }


@dataclass(frozen=True)
class Interval:
    """A point estimate with a 95% CI."""

    value: float
    lo: float
    hi: float

    def as_dict(self) -> dict[str, float]:
        return {"value": self.value, "lo": self.lo, "hi": self.hi}


def bootstrap_indices(K: int, n_boot: int, rng: np.random.Generator) -> np.ndarray:
    return rng.integers(0, K, size=(n_boot, K))


def gradient_quality(
    G: np.ndarray, g: np.ndarray, n_boot: int = 1000, rng: np.random.Generator | None = None, level: float = 0.95
) -> dict[str, Interval]:
    """Bias, variance, MSE, relative MSE and cosine of G [K, d] vs g [d], with bootstrap CIs."""
    G = np.asarray(G, dtype=np.float64)
    g = np.asarray(g, dtype=np.float64)
    if G.ndim != 2 or G.shape[1] != g.shape[0]:
        raise ValueError(f"estimates must be [K, d={g.shape[0]}], got {G.shape}")
    rng = rng if rng is not None else np.random.default_rng(0)
    point = _stats(G, g)
    boot = _stats(G[bootstrap_indices(G.shape[0], n_boot, rng)], g)
    a = (1 - level) / 2
    out = {
        name: Interval(float(point[name]), float(np.quantile(boot[name], a)), float(np.quantile(boot[name], 1 - a)))
        for name in STATISTICS
        if name != "bias"
    }
    bias2, shift = float(point["bias2"]), float(boot["bias2"].mean() - point["bias2"])
    lo, hi = (float(np.quantile(boot["bias2"], q)) - shift for q in (a, 1 - a))
    return {"bias": Interval(_root(bias2), _root(lo), _root(hi)), **out}


def _root(x: float) -> float:
    """sqrt of a debiased squared bias, which can fall below 0: the norm is 0 there."""
    return float(np.sqrt(max(x, 0.0)))


def _tr_cov(G: np.ndarray) -> np.ndarray:
    """tr Cov of [..., K, d] estimates (unbiased), vectorised over leading dims."""
    return ((G - G.mean(-2, keepdims=True)) ** 2).sum((-1, -2)) / (G.shape[-2] - 1)


def _leave_one_out(X: np.ndarray) -> np.ndarray:
    """[K, K - 1, ...]: row i is X without its i-th element."""
    K = X.shape[0]
    idx = np.arange(K)
    return X[np.stack([np.delete(idx, i) for i in range(K)])]


def ratio_interval(
    A: np.ndarray,
    B: np.ndarray,
    stat,
    n_boot: int = 1000,
    rng: np.random.Generator | None = None,
    level: float = 0.95,
    method: str = "jackknife_log",
) -> Interval:
    """stat(A) / stat(B) of two independent samples (along axis 0), with a 95% CI.

    ``stat`` reduces the sample axis of [..., K, *rest] -> [...] (e.g. :func:`_tr_cov`
    for [K, d] estimates, ``lambda x: x.mean(-1)`` for [K] values).

    method="jackknife_log" (default): log ratio +- z sqrt(v_A + v_B), with v the
    jackknife variance of log stat of each sample.  The percentile bootstrap of a
    variance ratio under-covers on heavy-tailed returns; in a simulation at K = 200
    (lognormal / t4 data, 300 trials, see tests/test_ratio_interval.py) this interval
    covered 95%, the percentile bootstrap 93-94% and a BCa bootstrap 88%.
    method="percentile": the percentile bootstrap (``n_boot`` resamples from ``rng``).
    """
    A, B = np.asarray(A, np.float64), np.asarray(B, np.float64)
    point = float(stat(A) / stat(B))
    if method == "percentile":
        rng = rng if rng is not None else np.random.default_rng(0)
        boot = stat(A[bootstrap_indices(len(A), n_boot, rng)]) / stat(B[bootstrap_indices(len(B), n_boot, rng)])
        a = (1 - level) / 2
        return Interval(point, float(np.quantile(boot, a)), float(np.quantile(boot, 1 - a)))
    if method != "jackknife_log":
        raise ValueError(f"method must be jackknife_log or percentile, got {method!r}")

    def jackknife_var(X: np.ndarray) -> float:
        loo = np.log(stat(_leave_one_out(X)))
        n = len(X)
        return float((n - 1) / n * ((loo - loo.mean()) ** 2).sum())

    if not point > 0:
        return Interval(point, float("nan"), float("nan"))
    half = stats.norm.ppf((1 + level) / 2) * np.sqrt(jackknife_var(A) + jackknife_var(B))
    return Interval(point, float(point * np.exp(-half)), float(point * np.exp(half)))


def variance_ratio(
    G_a: np.ndarray, G_b: np.ndarray, n_boot: int = 1000, rng: np.random.Generator | None = None, level: float = 0.95
) -> Interval:
    """tr Cov(G_a) / tr Cov(G_b) of two independent sets of estimates [K, d], jackknife CI on the log ratio."""
    return ratio_interval(G_a, G_b, _tr_cov, n_boot, rng, level)


def mean_cosine(
    weights: np.ndarray,
    target: np.ndarray,
    n_boot: int = 1000,
    rng: np.random.Generator | None = None,
    level: float = 0.95,
) -> Interval:
    """Mean over K of cos(w_k, target), the K rows w_k in ``weights``, with a percentile bootstrap CI (e.g. critic
    w vs F^-1 grad J)."""
    rng = rng if rng is not None else np.random.default_rng(0)
    weights, target = np.asarray(weights, np.float64), np.asarray(target, np.float64)
    norms = np.linalg.norm(weights, axis=-1) * np.linalg.norm(target)
    cos = np.where(norms > 0, (weights @ target) / np.where(norms > 0, norms, 1.0), 0.0)
    boot = cos[bootstrap_indices(len(cos), n_boot, rng)].mean(-1)
    a = (1 - level) / 2
    return Interval(float(cos.mean()), float(np.quantile(boot, a)), float(np.quantile(boot, 1 - a)))


@dataclass(frozen=True)
class UnbiasednessTest:
    """Hotelling's T^2 test of H0: E[g_hat] = g.

    Attributes:
        statistic: T^2.
        p_value: P[F(r, K - r) >= (K - r) / (r (K - 1)) T^2] under H0.
        rank: r, the dimension of the subspace the centred estimates span (and
            the test uses); a mean offset outside it is reported by ``outside``.
        outside: norm of the part of mean - g orthogonal to that subspace.
    """

    statistic: float
    p_value: float
    rank: int
    outside: float


def hotelling_test(G: np.ndarray, g: np.ndarray, rtol: float = 1e-5) -> UnbiasednessTest:
    """Hotelling's one-sample T^2 test of the mean of G [K, d] against g.

    Score-function estimates often live in a subspace (e.g. the short corridor's
    grad log pi is always along (1, -1)), so S is singular; the test runs on the
    eigenvectors of S with eigenvalue above rtol * largest.  rtol = 1e-5: the
    estimates are sampled in float32, and along directions whose variance is
    below that (std < 0.3% of the largest) float32 rounding of the summed
    scores is as large as the sampling noise -- on a near-deterministic d = 64
    garnet such directions alone rejected REINFORCE (T^2 ~ 1e4) while every
    coordinate's z-score was |z| < 2.1.  The offset along them is in ``outside``.
    """
    G = np.asarray(G, np.float64)
    g = np.asarray(g, np.float64)
    K = G.shape[0]
    diff = G.mean(0) - g
    S = np.cov(G, rowvar=False).reshape(G.shape[1], G.shape[1])
    evals, evecs = np.linalg.eigh(S)
    keep = evals > rtol * max(evals.max(), 0.0) if evals.max() > 0 else np.zeros_like(evals, bool)
    r = int(keep.sum())
    basis = evecs[:, keep]
    proj = basis.T @ diff
    outside = float(np.linalg.norm(diff - basis @ proj))
    if r == 0 or r >= K:
        return UnbiasednessTest(float("nan"), float("nan"), r, outside)
    t_squared = float(K * (proj**2 / evals[keep]).sum())
    f_stat = (K - r) / (r * (K - 1)) * t_squared
    return UnbiasednessTest(t_squared, float(stats.f.sf(f_stat, r, K - r)), r, outside)
