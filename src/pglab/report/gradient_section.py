"""Report sections for the comparisons of stage ``gradient_study``
(docs/DESIGN.md, "The gradient study"; lecture §9.2–9.4).

Reads results/gradient_study.json (headline numbers with CIs, per-estimator
unbiasedness tests) and plots/gradient_study/{quality,cost,optimal_ratios,fd_vs_sf}.csv.
One section per comparison: all estimators (MSE and cosine vs budget in one row
per estimator family, the unbiasedness p-values as a heatmap, cost per estimate
as bars; the full tables go to the appendix), compatible vs generic critic, FD vs score function as d
grows, critic variants, and the gamma^t-dropping variant.  The baseline-vs-none
section is :mod:`pglab.report.baseline_section`.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from pglab.report import figures, palette
from pglab.report.base import Figure, Section, Table, Tracked, ci_g

STAGE = "gradient_study"
RATIO_CI = "CIs of ratios: jackknife on the log ratio (the percentile bootstrap under-covers on heavy-tailed returns)"


def _loaded(t: Tracked) -> tuple[dict, pd.DataFrame] | None:
    if not t.has(STAGE) or "quality" not in t.series.get(STAGE, {}):
        return None
    metrics = t.metrics[STAGE]
    if "compatible_rel_bias" not in metrics["headline"]:
        return None  # metrics of an older stage version
    return metrics, t.series[STAGE]["quality"]


def _curve_envs(q: pd.DataFrame) -> list[str]:
    """Envs measured at more than one budget (the d-sweep garnets have one)."""
    n = q.groupby("env", sort=False)["budget"].nunique()
    return [env for env in dict.fromkeys(q["env"]) if n[env] > 1]


def _bars(df: pd.DataFrame, columns: list[tuple[str, str, bool]], group: str = "estimator", panels: str = "env") -> str:
    """Bars with CI whiskers: one panel per (panel value, column), one bar per ``group``.

    ``columns`` holds (name, label, logy) triples.
    """
    keys = list(dict.fromkeys(df[panels]))
    fig, axes = plt.subplots(len(columns), len(keys), figsize=(3.0 * len(keys), 2.4 * len(columns)), squeeze=False)
    for j, (col, label, logy) in enumerate(columns):
        for ax, key in zip(axes[j], keys):
            sub = df[df[panels] == key]
            pos = np.arange(len(sub))
            val = sub[col].to_numpy(float)
            err = np.stack([val - sub[f"{col}_lo"].to_numpy(float), sub[f"{col}_hi"].to_numpy(float) - val]).clip(0)
            ax.bar(pos, val, yerr=err, capsize=2, color=[palette.color(str(n), i) for i, n in enumerate(sub[group])])
            ax.set_xticks(
                pos,
                [str(n).replace("reinforce", "rf").replace("_", " ") for n in sub[group]],
                rotation=60,
                ha="right",
                fontsize=6,
            )
            if logy and (val > 0).all():
                ax.set_yscale("log")
            ax.set_title(f"{key}", fontsize=8)
            ax.set_ylabel(label, fontsize=7)
    fig.tight_layout()
    return figures.to_svg(fig)


def _pvalue_figure(unb: dict) -> str:
    """The Hotelling p-values as an estimator × env heatmap, claimed-unbiased cells marked."""
    cells = [
        {"env": env, "estimator": est, "p": r["p_value"], "claimed": bool(r["claimed_unbiased"])}
        for env, by_est in unb.items()
        for est, r in by_est.items()
    ]
    frame = pd.DataFrame(cells)
    order_env = list(dict.fromkeys(frame["env"]))
    family_order = [name for names in palette.FAMILIES.values() for name in names]
    order_est = sorted(
        dict.fromkeys(frame["estimator"]),
        key=lambda n: family_order.index(n) if n in family_order else len(family_order),
    )
    p = frame.pivot(index="estimator", columns="env", values="p").reindex(index=order_est, columns=order_env)
    claimed = (
        frame.pivot(index="estimator", columns="env", values="claimed")
        .reindex(index=order_est, columns=order_env)
        .fillna(False)
    )
    return figures.pvalue_heatmap(p, claimed)


def _ratio_vs_d(fd: pd.DataFrame) -> str:
    fig, ax = plt.subplots(figsize=(4.2, 3.0))
    for name, g in fd.groupby("estimator", sort=False):
        g = g.sort_values("d")
        colour = palette.color(str(name))
        ax.plot(g["d"], g["value"], marker="o", ms=3, color=colour, label=str(name))
        ax.fill_between(g["d"], g["lo"], g["hi"], alpha=0.2, color=colour)
    ax.axhline(1.0, color="grey", lw=0.8, ls="--")
    ax.set_xscale("log", base=2)
    ax.set_yscale("log")
    ax.set_xlabel("feature dimension d (garnet)")
    ax.set_ylabel("(MSE × steps) FD / score function")
    ax.legend(frameon=False, fontsize=7)
    fig.tight_layout()
    return figures.to_svg(fig)


def all_estimators(t: Tracked) -> Section | None:
    loaded = _loaded(t)
    if loaded is None:
        return None
    metrics, q = loaded
    envs = _curve_envs(q)
    quality_curves = q[q["env"].isin(envs)]
    K = metrics["headline"]["repetitions"]
    fig_mse = figures.lines_with_bands(quality_curves, "rel_mse", "estimator", "env", ylabel="MSE / ‖∇J‖²")
    fig_cos = figures.lines_with_bands(
        quality_curves, "cosine", "estimator", "env", logy=False, ylabel="mean cos(ĝ, ∇J)", hline=1.0
    )
    unb = metrics["results"]["unbiasedness"]
    rows, rejected, claimed = [], [], 0
    for env, by_est in unb.items():
        for est, r in by_est.items():
            p = r["p_value"]
            if r["claimed_unbiased"]:
                claimed += 1
                if p == p and p < 0.001:
                    rejected.append(f"{est} on {env}")
            rows.append(
                [
                    env,
                    est,
                    "yes" if r["claimed_unbiased"] else "no",
                    r["budget"],
                    f"{r['t2']:.3g}",
                    r["rank"],
                    f"{p:.3g}",
                ]
            )
    verdict = (
        f"none of the {claimed} (env, estimator) pairs claimed unbiased is rejected at p < 0.001"
        if not rejected
        else f"rejected at p < 0.001: {', '.join(rejected)}"
    )
    opt = metrics["headline"].get("optimal_baseline_variance_ratio", {})
    opt_txt = "; ".join(f"{env} {ci_g(interval)}× (N = {interval['budget']})" for env, interval in opt.items())
    cost = t.series[STAGE].get("cost")
    figs = [
        Figure(
            fig_mse,
            f"Relative MSE vs episodes per estimate (log-log, 95% bootstrap bands), every estimator that "
            f"applies, one row per estimator family, K = {K} estimates per point. FD estimators spend their "
            "budget on d + 1 … 2d rollout groups, so their first points sit at the budget they round up to.",
        ),
        Figure(
            fig_cos,
            "Mean cosine between ĝ and the exact ∇J vs episodes per estimate (cf. Ilyas et al. 2020, "
            "Fig. 1–2, but against the exact gradient): the direction of a small-budget estimate is unreliable.",
        ),
        Figure(
            _pvalue_figure(unb),
            "Unbiasedness test per env and estimator at its largest budget: Hotelling's T² "
            "p-value of H₀: E[ĝ] = ∇J on the subspace the estimates span, uncorrected (dark = rejected; blank = "
            "not run). Outlined: claimed unbiased (REINFORCE ± baselines); " + verdict + ". Critic-based and "
            "FD estimators are biased by construction (finite critic data, δ > 0): small p expected. Every "
            "number: the appendix.",
        ),
    ]
    tables = []
    if opt_txt:
        tables.append(
            Table(
                f"Variance ratio reinforce / reinforce_optimal_baseline (exact b*(s)): {opt_txt}. {RATIO_CI}.",
                ["env", "N", "ratio [95% CI]"],
                [[env, interval["budget"], ci_g(interval)] for env, interval in opt.items()],
            )
        )
    appendix = [
        Table(
            "Unbiasedness test per env and estimator at its largest budget: Hotelling's T² of H₀: E[ĝ] = ∇J on the "
            "subspace the estimates span (rank r), p-value uncorrected. Claimed unbiased: REINFORCE ± baselines; "
            f"{verdict}.",
            ["env", "estimator", "claimed unbiased", "N", "T²", "r", "p"],
            rows,
        )
    ]
    if cost is not None and len(cost):
        top = cost.loc[cost.groupby(["env", "estimator"], sort=False)["budget"].idxmax()]
        top = top.assign(ms_per_estimate=1000 * top["seconds_per_estimate"])
        figs.append(
            Figure(
                figures.cost_bars(top[top["env"].isin(envs)], "ms_per_estimate", "ms per estimate"),
                "Wall time per estimate at each env's largest budget (K estimates share one Collector batch; wall time "
                "divided by K). Env steps and the d-sweep garnets: the appendix.",
            )
        )
        appendix.append(
            Table(
                "Cost per estimate at each env's largest budget: env steps (complete episodes) and wall time "
                "(K estimates share one Collector batch; wall time divided by K).",
                ["env", "estimator", "N", "env steps", "ms / estimate"],
                [
                    [r["env"], r["estimator"], int(r["budget"]), f"{r['env_steps']:.4g}", f"{r['ms_per_estimate']:.3g}"]
                    for r in top.to_dict("records")
                ],
            )
        )
    return Section(
        id="all-estimators",
        title="Every estimator against the exact gradient",
        lecture="§9.2–9.4",
        intro=(
            "K independent estimates of ∇J(θ) per (env, estimator, budget) at a fixed θ, each from N complete "
            "episodes through TorchRL's Collector, against the exact ∇J. Envs: the short corridor, the aliased "
            "grid world, a garnet MDP (d = 8, γ = 0.9) and an LQR with a linear Gaussian policy (exact gradient "
            "by the moment recursion, Fazel et al. 2018)."
        ),
        figures=figs,
        tables=tables,
        appendix=appendix,
    )


def compatible_vs_generic(t: Tracked) -> Section | None:
    loaded = _loaded(t)
    if loaded is None:
        return None
    metrics, q = loaded
    headline = metrics["headline"]
    sub = q[q["estimator"].isin(["ac_compatible", "ac_generic"]) & q["env"].isin(_curve_envs(q))].copy()
    if sub.empty:
        return None
    for col in ("bias", "bias_lo", "bias_hi"):
        sub[col.replace("bias", "rel_bias")] = sub[col] / sub["grad_norm"]
    fig = figures.lines_with_bands(sub, "rel_bias", "estimator", "env", logy=False, ylabel="bias / ‖∇J‖", hline=0.0)
    comp, gen, nat_grad_cos = (
        headline["compatible_rel_bias"],
        headline["generic_rel_bias"],
        headline["natural_gradient_cosine"],
    )
    claims = "; ".join(f"{env}: compatible {ci_g(comp[env])}, generic {ci_g(gen[env])}" for env in comp if env in gen)
    rows = [
        [
            env,
            comp[env]["budget"],
            ci_g(comp[env]),
            ci_g(gen[env]) if env in gen else "–",
            ci_g(nat_grad_cos[env]) if env in nat_grad_cos else "–",
        ]
        for env in comp
    ]
    return Section(
        id="compatible-vs-generic",
        title="Compatible vs generic critic (Theorem 9.2)",
        lecture="§9.4, Theorem 9.2",
        intro=(
            "Both critics are fitted by γᵗ-weighted least squares of the Monte-Carlo return on the other half of "
            "the episodes. With compatible features ψ = ∇θ log π the fitted Q_w gives the exact gradient in the "
            "limit (Theorem 9.2) and w itself estimates the natural gradient F⁻¹∇J; the raw features φ carry no such "
            "guarantee."
        ),
        figures=[
            Figure(
                fig,
                "Debiased bias ‖E ĝ − ∇J‖ / ‖∇J‖ vs episodes per estimate (95% bootstrap bands). At each "
                f"env's largest budget: {claims}. Expected: compatible → 0 as N grows, generic plateaus.",
            )
        ],
        tables=[
            Table(
                "Relative bias of the two critics at the largest budget, and the mean cosine between the "
                "compatible critic's least-squares w (fitted on all N episodes) and the exact natural gradient "
                "F⁻¹∇J (1 = same direction), with 95% bootstrap CIs.",
                ["env", "N", "compatible bias/‖∇J‖", "generic bias/‖∇J‖", "cos(w, F⁻¹∇J)"],
                rows,
            )
        ],
    )


def fd_vs_score_function(t: Tracked) -> Section | None:
    loaded = _loaded(t)
    if loaded is None:
        return None
    metrics, _ = loaded
    fd_series = t.series[STAGE].get("fd_vs_sf")
    if fd_series is None or fd_series.empty:
        return None
    ratios = metrics["headline"]["fd_over_sf_mse_per_step"]
    central = {dim: r["fd_central"] for dim, r in ratios.items() if "fd_central" in r}
    claim = ", ".join(
        f"d = {dim}: {ci_g(interval)}×" for dim, interval in sorted(central.items(), key=lambda kv: int(kv[0]))
    )
    rows = [
        [int(r["d"]), r["estimator"], int(r["budget"]), ci_g({"value": r["value"], "lo": r["lo"], "hi": r["hi"]})]
        for r in fd_series.sort_values(["d", "estimator"]).to_dict("records")
    ]
    return Section(
        id="fd-vs-score-function",
        title="Finite differences vs score function as d grows",
        lecture="§9.2.1, §9.3",
        intro=(
            "FD estimates J by rollouts at d + 1 … 3d perturbed parameters, so at a fixed episode budget each "
            "rollout group gets fewer episodes as d grows; the score function's cost does not depend on d. "
            "Cost-adjusted error: (MSE × env steps per estimate) of each FD estimator over that of "
            "reinforce_baseline at the same budget, on garnets that differ only in d."
        ),
        figures=[
            Figure(
                _ratio_vs_d(fd_series),
                f"(MSE × steps) FD / score function vs d (log-log, 95% CI bands; {RATIO_CI}). "
                f"Central differences: {claim}. Above 1 the score function is cheaper for the same error.",
            )
        ],
        tables=[
            Table(
                "Cost-adjusted MSE ratio FD / reinforce_baseline per garnet dimension.",
                ["d", "FD estimator", "N", "ratio [95% CI]"],
                rows,
            )
        ],
    )


def critic_variants(t: Tracked) -> Section | None:
    loaded = _loaded(t)
    if loaded is None:
        return None
    _, q = loaded
    names = ["reinforce_baseline", "ac_q", "ac_advantage", "ac_td"]
    with_critics = set(q.loc[q["estimator"].isin(names[1:]), "env"])
    sub = q[
        q["estimator"].isin(names)
        & q["env"].isin([env_name for env_name in _curve_envs(q) if env_name in with_critics])
    ]
    sub = sub.loc[sub.groupby(["env", "estimator"], sort=False)["budget"].idxmax()]
    if sub[sub["estimator"] != "reinforce_baseline"].empty:
        return None
    fig = _bars(sub, [("bias", "bias ‖E ĝ − ∇J‖", False), ("variance", "tr Cov(ĝ)", True)])
    rows = [
        [
            r["env"],
            r["estimator"],
            int(r["budget"]),
            f"{r['bias']:.3g} [{r['bias_lo']:.3g}, {r['bias_hi']:.3g}]",
            f"{r['variance']:.3g} [{r['variance_lo']:.3g}, {r['variance_hi']:.3g}]",
            f"{r['rel_mse']:.3g} [{r['rel_mse_lo']:.3g}, {r['rel_mse_hi']:.3g}]",
        ]
        for r in sub.to_dict("records")
    ]
    best = {  # the first estimator of the lowest relative MSE (NaN skipped), as idxmin
        str(env): str(g["estimator"].iloc[int(np.nanargmin(g["rel_mse"].to_numpy(dtype=float)))])
        for env, g in sub.groupby("env", sort=False)
    }
    return Section(
        id="critic-variants",
        title="Critic variants: Q vs advantage vs TD error",
        lecture="§9.4",
        intro=(
            "The actor's signal from a SARSA critic Q(s, a; w) (LSTD-Q), its advantage Q − Σ_b π Q, or the TD "
            "error of a state-value critic (LSTD), each cross-fitted; REINFORCE with a baseline for reference. "
            "The linear critics cannot represent the horizon-T values exactly, which shows up as bias."
        ),
        figures=[
            Figure(
                fig,
                "Bias (debiased) and variance at each env's largest budget with 95% bootstrap CIs. "
                "Lowest relative MSE: " + "; ".join(f"{env}: {env_name}" for env, env_name in best.items()) + ".",
            )
        ],
        tables=[
            Table(
                "Bias, variance and relative MSE of the critic variants at the largest budget [95% CI].",
                ["env", "estimator", "N", "bias", "variance", "rel MSE"],
                rows,
            )
        ],
    )


def discount_weight(t: Tracked) -> Section | None:
    loaded = _loaded(t)
    if loaded is None:
        return None
    metrics, q = loaded
    no_discount = metrics["headline"]["no_discount_weight_rel_bias"]
    if not no_discount:
        return None
    sub = q[
        q["estimator"].isin(["reinforce", "reinforce_no_discount_weight"]) & q["env"].isin(list(no_discount))
    ].copy()
    for col in ("bias", "bias_lo", "bias_hi"):
        sub[col.replace("bias", "rel_bias")] = sub[col] / sub["grad_norm"]
    curve = sub[sub["env"].isin(_curve_envs(q))]
    fig = figures.lines_with_bands(curve, "rel_bias", "estimator", "env", logy=False, ylabel="bias / ‖∇J‖", hline=0.0)
    unb = metrics["results"]["unbiasedness"]
    rows = [
        [
            env,
            interval["budget"],
            ci_g(interval),
            f"{unb[env]['reinforce_no_discount_weight']['p_value']:.3g}",
            f"{unb[env]['reinforce']['p_value']:.3g}",
        ]
        for env, interval in no_discount.items()
    ]
    claim = "; ".join(f"{env}: {ci_g(interval)}" for env, interval in no_discount.items())
    top = sub.loc[sub.groupby(["env", "estimator"], sort=False)["budget"].idxmax()]
    ref = top[top["estimator"] == "reinforce"]
    ref_txt = "; ".join(
        f"{r.env}: {r.rel_bias:.2g} [{r.rel_bias_lo:.2g}, {r.rel_bias_hi:.2g}]" for r in ref.itertuples()
    )
    return Section(
        id="discount-weight",
        title="Dropping γᵗ: the common biased variant",
        lecture="§9.3–9.4",
        intro=(
            "∇J = Σ_t γᵗ E[Q_t ∇log π]; most code drops the γᵗ factor and so estimates Σ_t E[Q_t ∇log π], a "
            "different vector for γ < 1 (for γ = 1 the two coincide and the variant is not run)."
        ),
        figures=[
            Figure(
                fig,
                f"Relative bias of REINFORCE with and without γᵗ (95% bootstrap bands). At the largest "
                f"budget the γᵗ-dropping variant's bias/‖∇J‖ is {claim}; REINFORCE's: {ref_txt}.",
            )
        ],
        tables=[
            Table(
                "Relative bias of reinforce_no_discount_weight and the Hotelling p-values of both estimators.",
                ["env", "N", "bias/‖∇J‖ [95% CI]", "p (no γᵗ)", "p (reinforce)"],
                rows,
            )
        ],
    )


SECTIONS = [all_estimators, compatible_vs_generic, fd_vs_score_function, critic_variants, discount_weight]
