"""Report section "ground truth": the short corridor solved exactly and Theorem 9.1 against autograd (lecture §9.3).

Reads results/gradient_study.json (results.exact_checks) only.
"""

from __future__ import annotations

from pglab.report.base import Section, Table, Tracked, fmt


def ground_truth(t: Tracked) -> Section | None:
    if not t.has("gradient_study"):
        return None
    checks = t.metrics["gradient_study"]["results"].get("exact_checks")
    if not checks:
        return None
    corridor = checks["short_corridor"]
    rows = [
        ["best Pr[right]", fmt(corridor["best_p"], 6), "2 − √2 ≈ 0.5858", "Sutton & Barto Ex. 13.1"],
        ["v* (best value)", fmt(corridor["v_star"], 6), "−11.657", "Sutton & Barto Ex. 13.1"],
        ["ε-greedy right (ε = 0.1)", fmt(corridor["eps_greedy_right"], 6), "−44.21", "Sutton & Barto Ex. 13.1"],
        ["ε-greedy left (ε = 0.1)", fmt(corridor["eps_greedy_left"], 6), "−82.11", "Sutton & Barto Ex. 13.1"],
    ]
    agree = checks["pgt_vs_autograd_max_abs"]
    rows2 = [[env, f"{value:.1e}"] for env, value in agree.items()]
    return Section(
        id="ground-truth",
        title="Ground truth: exact J and ∇J",
        lecture="§9.3, Theorem 9.1",
        intro=(
            "Every estimate below is compared with the exact gradient, computed from the MDP's arrays by the "
            "policy-gradient theorem with its exact constant and, independently, by differentiating the exact J. "
            "The exact solver uses the same horizon as the sampler, so truncation cannot pass for bias."
        ),
        tables=[
            Table(
                "The short corridor solved exactly, beside the published values.",
                ["quantity", "pglab", "published", "source"],
                rows,
            ),
            Table(
                "Theorem 9.1 vs autograd: largest |difference| between the two exact gradients at the study's θ "
                "(float64).",
                ["env", "max |∇J_PGT − ∇J_autograd|"],
                rows2,
            ),
        ],
    )
