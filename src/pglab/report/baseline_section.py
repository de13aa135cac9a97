"""Report section "baseline vs none": REINFORCE with and without b(s) = V(s; w) (lecture §9.4).

Reads results/gradient_study.json and plots/gradient_study/{quality,ratios}.csv only.
"""

from __future__ import annotations

from typing import cast

from pglab.report import figures
from pglab.report.base import Figure, Section, Table, Tracked, ci, fmt


def baseline_vs_none(t: Tracked) -> Section | None:
    if not t.has("gradient_study"):
        return None
    metrics = t.metrics["gradient_study"]
    q = t.series["gradient_study"]["quality"]
    ratios = t.series["gradient_study"]["ratios"]
    q = q[q["estimator"].isin(["reinforce", "reinforce_baseline"])]
    q = q[q.groupby("env")["budget"].transform("nunique") > 1]  # curves only (the d-sweep garnets have one budget)
    ratios = ratios[ratios["env"].isin(q["env"].unique())]
    if q.empty or ratios.empty:
        return None
    head = {
        env: interval
        for env, interval in metrics["headline"]["baseline_variance_ratio"].items()
        if env in set(q["env"])
    }
    N = metrics["headline"]["budget"]
    K = metrics["headline"]["repetitions"]
    claims = "; ".join(
        f"on {env} by {ci(interval)}× (N = {interval.get('budget', N)})" for env, interval in head.items()
    )
    verdict = []
    for env, interval in head.items():
        if interval["lo"] > 1:
            verdict.append(f"{env}: the baseline reduces variance (CI above 1)")
        elif interval["hi"] < 1:
            verdict.append(f"{env}: the baseline increases variance (CI below 1)")
        else:
            verdict.append(f"{env}: no significant difference (CI contains 1)")
    fig_var = figures.lines_with_bands(q, "variance", "estimator", "env", ylabel="tr Cov(ĝ)")
    fig_ratio = figures.ratio_bars(ratios, ylabel="var(reinforce) / var(baseline)")
    fig_cos = figures.lines_with_bands(q, "cosine", "estimator", "env", logy=False, ylabel="mean cos(ĝ, ∇J)", hline=1.0)
    rows = []
    for (env, budget), g in q.groupby(["env", "budget"], sort=False):
        by_estimator = {r["estimator"]: r for _, r in g.iterrows()}
        row_plain, row_baseline = by_estimator.get("reinforce"), by_estimator.get("reinforce_baseline")
        ratio_rows = ratios[(ratios["env"] == env) & (ratios["budget"] == budget)]
        ratio = ci(ratio_rows.iloc[0].to_dict()) if len(ratio_rows) else "–"
        rows.append(
            [env, int(cast(float, budget))]  # a groupby key (typed Hashable): the budget column's number
            + [fmt(r["variance"]) if r is not None else "–" for r in (row_plain, row_baseline)]
            + [ratio]
            + [fmt(r["rel_mse"]) if r is not None else "–" for r in (row_plain, row_baseline)]
            + [fmt(r["p_value"], 2) if r is not None else "–" for r in (row_plain, row_baseline)]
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
            Figure(
                fig_var,
                f"Variance tr Cov(ĝ) vs episodes per estimate (log-log, 95% CI bands). At the largest budget the "
                f"baseline cut the variance {claims}.",
            ),
            Figure(
                fig_ratio,
                "Variance ratio reinforce / reinforce_baseline per budget with 95% CIs (jackknife on "
                "the log ratio: the percentile bootstrap under-covers on heavy-tailed returns); "
                "above the dashed line the baseline helps. " + "; ".join(verdict) + ".",
            ),
            Figure(
                fig_cos,
                "Mean cosine between ĝ and the exact ∇J (1 = perfect direction): the gradient's "
                "direction is only reliable once the budget is large enough.",
            ),
        ],
        tables=[
            Table(
                "Variance, relative MSE (MSE/‖∇J‖²) and the Hotelling T² p-value of H₀: E[ĝ] = ∇J (on the subspace "
                "the estimates span), per env and budget. The p-values are per cell, not corrected for the "
                f"{2 * len(q.groupby(['env', 'budget']))} tests in this table: expect about one in twenty below 0.05 "
                "by chance.",
                [
                    "env",
                    "N",
                    "var none",
                    "var baseline",
                    "ratio [95% CI]",
                    "rel MSE none",
                    "rel MSE baseline",
                    "p none",
                    "p baseline",
                ],
                rows,
            )
        ],
    )
