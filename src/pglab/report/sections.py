"""Report sections, in the lecture's order, built from tracked metrics and series only.

A section builder takes the loaded :class:`Tracked` results and returns a
:class:`Section` (or None when its stage has not produced anything yet).
Captions state the claim and the measured number with its CI.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import pandas as pd

from pglab.report import figures


@dataclass
class Figure:
    svg: str
    caption: str


@dataclass
class Table:
    caption: str
    columns: list[str]
    rows: list[list[Any]]


@dataclass
class Section:
    id: str
    title: str
    lecture: str
    intro: str
    figures: list[Figure] = field(default_factory=list)
    tables: list[Table] = field(default_factory=list)


@dataclass
class Tracked:
    """What the report reads: metrics/<stage>.json and plots/<stage>/<series>.csv."""

    metrics: dict[str, dict[str, Any]]
    series: dict[str, dict[str, pd.DataFrame]]

    def has(self, stage: str) -> bool:
        return stage in self.metrics


def ci(iv: dict[str, float], digits: int = 2) -> str:
    """'3.58 [2.70, 4.79]'."""
    return f"{iv['value']:.{digits}f} [{iv['lo']:.{digits}f}, {iv['hi']:.{digits}f}]"


def fmt(x: Any, digits: int = 3) -> str:
    if isinstance(x, float):
        return f"{x:.{digits}g}"
    return str(x)


def ground_truth(t: Tracked) -> Section | None:
    if not t.has("gradient_study"):
        return None
    checks = t.metrics["gradient_study"]["results"].get("exact_checks")
    if not checks:
        return None
    sc = checks["short_corridor"]
    rows = [
        ["best Pr[right]", fmt(sc["best_p"], 6), "2 − √2 ≈ 0.5858", "Sutton & Barto Ex. 13.1"],
        ["v* (best value)", fmt(sc["v_star"], 6), "−11.657", "Sutton & Barto Ex. 13.1"],
        ["ε-greedy right (ε = 0.1)", fmt(sc["eps_greedy_right"], 6), "−44.21", "Sutton & Barto Ex. 13.1"],
        ["ε-greedy left (ε = 0.1)", fmt(sc["eps_greedy_left"], 6), "−82.11", "Sutton & Barto Ex. 13.1"],
    ]
    agree = checks["pgt_vs_autograd_max_abs"]
    rows2 = [[env, f"{v:.1e}"] for env, v in agree.items()]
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
            Table("The short corridor solved exactly, beside the published values.", ["quantity", "pglab", "published", "source"], rows),
            Table(
                "Theorem 9.1 vs autograd: largest |difference| between the two exact gradients at the study's θ (float64).",
                ["env", "max |∇J_PGT − ∇J_autograd|"],
                rows2,
            ),
        ],
    )


def baseline_vs_none(t: Tracked) -> Section | None:
    if not t.has("gradient_study"):
        return None
    m = t.metrics["gradient_study"]
    q = t.series["gradient_study"]["quality"]
    ratios = t.series["gradient_study"]["ratios"]
    q = q[q["estimator"].isin(["reinforce", "reinforce_baseline"])]
    q = q[q.groupby("env")["budget"].transform("nunique") > 1]  # curves only (the d-sweep garnets have one budget)
    ratios = ratios[ratios["env"].isin(q["env"].unique())]
    if q.empty or ratios.empty:
        return None
    head = {env: iv for env, iv in m["headline"]["baseline_variance_ratio"].items() if env in set(q["env"])}
    N = m["headline"]["budget"]
    K = m["headline"]["repetitions"]
    claims = "; ".join(f"on {env} by {ci(iv)}× (N = {iv.get('budget', N)})" for env, iv in head.items())
    verdict = []
    for env, iv in head.items():
        if iv["lo"] > 1:
            verdict.append(f"{env}: the baseline reduces variance (CI above 1)")
        elif iv["hi"] < 1:
            verdict.append(f"{env}: the baseline increases variance (CI below 1)")
        else:
            verdict.append(f"{env}: no significant difference (CI contains 1)")
    fig_var = figures.lines_with_bands(q, "variance", "estimator", "env", ylabel="tr Cov(ĝ)")
    fig_ratio = figures.ratio_bars(ratios, ylabel="var(reinforce) / var(baseline)")
    fig_cos = figures.lines_with_bands(q, "cosine", "estimator", "env", logy=False, ylabel="mean cos(ĝ, ∇J)", hline=1.0)
    rows = []
    for (env, budget), g in q.groupby(["env", "budget"], sort=False):
        by = {r["estimator"]: r for _, r in g.iterrows()}
        r0, r1 = by.get("reinforce"), by.get("reinforce_baseline")
        rr = ratios[(ratios["env"] == env) & (ratios["budget"] == budget)]
        ratio = ci(rr.iloc[0].to_dict()) if len(rr) else "–"
        rows.append(
            [env, int(budget)]
            + [fmt(r["variance"]) if r is not None else "–" for r in (r0, r1)]
            + [ratio]
            + [fmt(r["rel_mse"]) if r is not None else "–" for r in (r0, r1)]
            + [fmt(r["p_value"], 2) if r is not None else "–" for r in (r0, r1)]
        )
    return Section(
        id="baseline-vs-none",
        title="Baseline vs none: REINFORCE with and without b(s) = V(s; w)",
        lecture="§9.4",
        intro=(
            "Subtracting a baseline that does not depend on the action leaves the estimator unbiased "
            "(Σₐ b(s)∇π(a|s) = 0) and can reduce its variance. The baseline V(s; w) is linear in the observed "
            "features (aliased states share it) and fitted by Monte-Carlo regression on the other half of the "
            f"episodes (cross-fitting keeps it independent of the episode it corrects). K = {K} independent "
            "estimates per budget; 95% bootstrap CIs."
        ),
        figures=[
            Figure(fig_var, f"Variance tr Cov(ĝ) vs episodes per estimate (log-log, 95% CI bands). At the largest budget the "
                   f"baseline cut the variance {claims}."),
            Figure(fig_ratio, "Variance ratio reinforce / reinforce_baseline per budget with 95% CIs (jackknife on "
                   "the log ratio: the percentile bootstrap under-covers on heavy-tailed returns); "
                   "above the dashed line the baseline helps. " + "; ".join(verdict) + "."),
            Figure(fig_cos, "Mean cosine between ĝ and the exact ∇J (1 = perfect direction): the gradient's "
                   "direction is only reliable once the budget is large enough."),
        ],
        tables=[
            Table(
                "Variance, relative MSE (MSE/‖∇J‖²) and the Hotelling T² p-value of H₀: E[ĝ] = ∇J (on the subspace "
                "the estimates span), per env and budget. The p-values are per cell, not corrected for the "
                f"{2 * len(q.groupby(['env', 'budget']))} tests in this table: expect about one in twenty below 0.05 by chance.",
                ["env", "N", "var none", "var baseline", "ratio [95% CI]", "rel MSE none", "rel MSE baseline",
                 "p none", "p baseline"],
                rows,
            )
        ],
    )


SECTIONS: list[Callable[[Tracked], Section | None]] = [ground_truth, baseline_vs_none]

from pglab.report.learning_section import gaussian_section, learning_curves_section, stochastic_section  # noqa: E402

SECTIONS[:] = [stochastic_section, gaussian_section, ground_truth, baseline_vs_none]

from pglab.report.gait_section import gait_section  # noqa: E402  (lecture order: §9.5.1 after §9.4)

from pglab.report.gradient_section import SECTIONS as GRADIENT_SECTIONS  # noqa: E402  (§9.2–9.4)

SECTIONS.extend(GRADIENT_SECTIONS)
SECTIONS.append(learning_curves_section)  # learning with the estimators, after their bias and variance
SECTIONS.append(gait_section)

from pglab.report.go_section import go_phase1_section  # noqa: E402  (lecture order: §9.5.2 after §9.5.1)

SECTIONS.append(go_phase1_section)

from pglab.report.go_rl_section import go_rl_section  # noqa: E402  (§9.5.2 phases 2-3 after phase 1)

SECTIONS.append(go_rl_section)

from pglab.report.go_eval_section import go_eval_section  # noqa: E402  (after phases 1 and 2)

SECTIONS.append(go_eval_section)
