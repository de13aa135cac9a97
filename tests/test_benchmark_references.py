"""The pure-torch references of benchmarks/gradient_throughput.py compute the estimators they time against.

A reference that skipped work would make the TorchRL path look slow (or fast)
for the wrong reason, so each one must agree with pglab's estimator in mean
(the difference of the two K-sample means, per coordinate, within 4.5 standard
errors of that difference) and in spread (total variance; a reference that
dropped the baseline would fail here).  Fixed seeds; 4.5 sigma over the ~50
comparisons is a false alarm with probability < 1e-3.
"""

import pytest
import torch

from pglab.estimators import estimate
from pglab.estimators.reference import pure_torch_estimator, pure_torch_rollouts
from pglab.mdp import library

K, N = 400, 8


@pytest.mark.parametrize(
    "name, estimator",
    [("short_corridor", e) for e in ("reinforce", "reinforce_baseline", "ac_td", "ac_compatible")]
    + [("garnet", e) for e in ("reinforce_baseline", "ac_td", "ac_compatible")]
    + [("lqr", e) for e in ("reinforce", "reinforce_baseline")],
)
def test_reference_estimates_agree_with_the_torchrl_path(name, estimator):
    mdp = library.make(name, horizon=20)
    theta = (0.1 if name == "lqr" else 0.3) * torch.randn(
        mdp.n_features, generator=torch.Generator().manual_seed(0), dtype=torch.float64
    )
    ref = pure_torch_estimator(mdp, estimator, theta, N, K, seed=1)
    rl = estimate(mdp, theta, estimator, N, K, seed=0).g
    assert ref.shape == rl.shape == (K, mdp.n_features)
    se = (ref.var(0) / K + rl.var(0) / K).sqrt()
    z = (ref.mean(0) - rl.mean(0)) / se
    assert float(z.abs().max()) < 4.5, z
    # ... and in spread: the log ratio of total variances within 4.5 of its standard error
    # (delta method on the per-estimate squared deviations q_k = |g_k - mean|^2).
    q_ref, q_rl = ((ref - ref.mean(0)) ** 2).sum(1), ((rl - rl.mean(0)) ** 2).sum(1)

    def rel_se(q):
        return q.std() / q.mean() / K**0.5

    log_ratio = (q_ref.mean() / q_rl.mean()).log()
    assert abs(float(log_ratio)) < 4.5 * float((rel_se(q_ref) ** 2 + rel_se(q_rl) ** 2).sqrt()), float(log_ratio.exp())


def test_reference_rollouts_estimate_J():
    """The FD reference's returns have the exact J as their mean (within 4.5 standard errors)."""
    from pglab.mdp import J

    mdp = library.make("garnet", horizon=20)
    theta = 0.3 * torch.randn(mdp.n_features, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    values = pure_torch_rollouts(mdp, theta.expand(200, -1), 20, seed=0)  # 200 means of 20 episodes
    z = (values.double().mean() - J(mdp, theta)) / (values.double().std() / 200**0.5)
    assert abs(float(z)) < 4.5
