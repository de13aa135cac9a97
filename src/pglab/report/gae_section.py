"""Report section "GAE's λ: bias against variance" (docs/DESIGN.md, "GAE(λ)"; lecture §9.4).

Reads metrics/gradient_study.json (``headline.gae_best_lambda``, ``results.gae``) and
plots/gradient_study/gae_lambda.csv only.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import pandas as pd

from pglab.report import figures, palette
from pglab.report.base import Figure, Section, Table, Tracked, fmt

QUANTITIES = (("bias2", "bias²"), ("variance", "variance"), ("mse", "MSE"))
COLORS = {"bias2": palette.OKABE_ITO["vermillion"], "variance": palette.OKABE_ITO["blue"], "mse": "black"}
STYLES = {"bias2": "-", "variance": "--", "mse": "-"}  # variance dashed: it often lies on the MSE


def _lambda_figure(df: pd.DataFrame, best: dict[str, dict], schulman: tuple[float, float]) -> str:
    """One panel per env: bias², variance and MSE of ac_gae vs lambda with 95% CI bands; Schulman's range shaded."""
    envs = list(dict.fromkeys(df["env"]))
    fig, axes = plt.subplots(1, len(envs), figsize=(2.0 + 2.8 * len(envs), 2.7), squeeze=False, layout="constrained")
    for ax, env in zip(axes[0], envs):
        sub = df[df["env"] == env]
        sub = sub[sub["budget"] == sub["budget"].max()].sort_values("lambda")
        # log scale wherever the MSE is positive; a debiased bias^2 of 0 is then not drawn (masked)
        positive = bool((sub["mse"] > 0).all())
        values = sub[[q for q, _ in QUANTITIES]]
        floor = float(values.where(values > 0).min().min()) / 10 if positive else 0.0
        ax.axvspan(*schulman, color=palette.NEUTRAL, alpha=0.15, lw=0)
        for q, label in QUANTITIES:
            ax.plot(sub["lambda"], sub[q], marker="o", ms=2.5, lw=1.2, color=COLORS[q], ls=STYLES[q], label=label)
            lo = sub[f"{q}_lo"].clip(lower=floor) if positive else sub[f"{q}_lo"]
            ax.fill_between(sub["lambda"], lo, sub[f"{q}_hi"], alpha=0.15, color=COLORS[q], lw=0)
        if positive:
            ax.set_yscale("log", nonpositive="mask")
        if env in best:
            ax.axvline(best[env]["value"], color="black", lw=0.8, ls=":")
        ax.set_title(f"{env} (N = {int(sub['budget'].iloc[0])})", fontsize=8)
        ax.set_xlabel("λ")
        if ax is axes[0][0]:
            ax.set_ylabel("squared error of ĝ")
    axes[0][-1].legend(fontsize=7, loc="best")
    return figures.to_svg(fig)


def gae_section(t: Tracked) -> Section | None:
    if not t.has("gradient_study"):
        return None
    metrics = t.metrics["gradient_study"]
    best = metrics["headline"].get("gae_best_lambda") or {}
    frame = t.series["gradient_study"].get("gae_lambda")
    if not best or frame is None or frame.empty:
        return None
    gae = metrics["results"]["gae"]
    lo_s, hi_s = gae["schulman_range"]
    K = metrics["headline"]["repetitions"]
    fig = _lambda_figure(frame, best, (lo_s, hi_s))
    rows, verdicts = [], []
    for env, interval in best.items():
        inside = lo_s <= interval["value"] <= hi_s
        overlap = interval["lo"] <= hi_s and interval["hi"] >= lo_s
        rows.append(
            [
                env,
                interval["budget"],
                f"{interval['value']:g} [{interval['lo']:g}, {interval['hi']:g}]",
                fmt(interval["mse"]),
                fmt(interval["mse_at_1"]),
                f"[{lo_s:g}, {hi_s:g}]",
                "inside" if inside else ("CI overlaps" if overlap else "outside"),
            ]
        )
        verdicts.append(f"{env}: λ* = {interval['value']:g} [{interval['lo']:g}, {interval['hi']:g}]")
    return Section(
        id="gae-lambda",
        title="GAE's λ: bias against variance",
        lecture="§9.4",
        intro=(
            "Generalised advantage estimation (Schulman et al. 2016) uses Â_t = Σ_l (γλ)^l δ_{t+l} with "
            "δ_t = r_t + γV(s_{t+1}) − V(s_t) as the actor's signal (TorchRL's GAE). λ = 1 telescopes to "
            "G_t − V(s_t), REINFORCE with the baseline (unbiased); λ = 0 is the TD error, whose bias is the "
            "critic's error at the next state. V is linear in the critic's features and cross-fitted on the other "
            f"half of the episodes. All λ use the same episodes (common random numbers), K = {K} estimates each; "
            "95% bootstrap CIs. The best λ's CI is a paired bootstrap of the argmin of the MSE over λ."
        ),
        figures=[
            Figure(
                fig,
                "Squared bias (debiased), variance and MSE of ac_gae against the exact ∇J vs λ (95% CI bands; "
                f"grey: Schulman et al.'s recommended λ ∈ [{lo_s:g}, {hi_s:g}]; dotted: the MSE-minimising λ; a "
                "debiased bias² of 0 is not drawn on the log scale). " + "; ".join(verdicts) + ".",
            )
        ],
        tables=[
            Table(
                "The MSE-minimising λ per env with its 95% paired-bootstrap CI, its MSE, the MSE at λ = 1 "
                "(REINFORCE with the baseline) and Schulman et al.'s recommended range.",
                ["env", "N", "best λ [95% CI]", "MSE at best λ", "MSE at λ = 1", "Schulman et al.", "best λ is"],
                rows,
            )
        ],
    )
