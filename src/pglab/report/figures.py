"""Matplotlib figures as inline SVG strings (the HTML embeds them; WeasyPrint prints them), their text as text.

Every figure goes through :func:`to_svg`, which first hands the live figure to
each callable in :data:`AUDITS` (the tests check there that every line is
labelled).  Colours come from :mod:`pglab.report.palette`; panels that would
draw more than :data:`MAX_LINES` lines are split into one row per estimator
family (small multiples).
"""

from __future__ import annotations

import io
from collections.abc import Callable

import matplotlib.figure
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.colors import LogNorm
from matplotlib.lines import Line2D

from pglab.report import palette

plt.switch_backend("Agg")  # files only, never a window
# Text as SVG <text> elements in the figure's font stack (DejaVu Sans first, then sans-serif), not one path
# per glyph: drawing the glyph paths was half of WeasyPrint's PDF cost (benchmarks/report_cost.py), and as
# text the figures' labels are searchable and selectable in both the HTML and the PDF.
plt.rcParams.update(
    {
        "font.size": 9,
        "axes.spines.top": False,
        "axes.spines.right": False,
        "svg.hashsalt": "pglab",
        "svg.fonttype": "none",
    }
)
MAX_LINES = 7
AUDITS: list[Callable[[matplotlib.figure.Figure], None]] = []


def to_svg(fig) -> str:
    """The figure as an SVG string; the figure is audited first and closed after."""
    for audit in AUDITS:
        audit(fig)
    buf = io.StringIO()
    # A fixed date/hashsalt keeps the SVG identical for identical data.
    fig.savefig(buf, format="svg", bbox_inches="tight", metadata={"Date": None})
    plt.close(fig)
    svg = buf.getvalue()
    return svg[svg.index("<svg") :]


def data_lines(ax) -> list[Line2D]:
    """The lines of ``ax`` that draw a series: labelled ones, or unlabelled drawn lines through more than two points.

    Reference lines (axhline, grid lines: two points, no label), marker-only lines without a label (error-bar
    caps) and single points are not series.
    """
    return [
        line
        for line in ax.get_lines()
        if not line.get_label().startswith("_")
        or (len(np.atleast_1d(line.get_xdata())) > 2 and line.get_linestyle() not in ("None", "none", ""))
    ]


def shown_labels(fig) -> set[str]:
    """Every label the figure shows in a legend (of any axes or of the figure) or as text on an axes."""
    legends = [ax.get_legend() for ax in fig.axes] + list(fig.legends)
    shown = {t.get_text() for leg in legends if leg is not None for t in leg.get_texts()}
    return shown | {text.get_text() for ax in fig.axes for text in ax.texts}


def unlabelled_axes(fig) -> list[str]:
    """Axes with more than one series where some series' label is shown nowhere in the figure.

    One colour stands for one name throughout a figure, so a legend anywhere in it labels
    the lines of every panel.  Returns one description per offending axes.
    """
    shown = shown_labels(fig)
    bad = []
    for ax in fig.axes:
        lines = data_lines(ax)
        labelled = [collection for collection in ax.collections if not collection.get_label().startswith("_")]
        if len(lines) + len(labelled) <= 1:
            continue
        missing = [line.get_label() for line in lines + labelled if line.get_label() not in shown]
        if missing:
            bad.append(f"axes '{ax.get_title()}' ({ax.get_ylabel()}): unlabelled {missing}")
    return bad


def _family_rows(names: list[str]) -> list[tuple[str, list[str]]]:
    """Split ``names`` into one row per estimator family once there are more than MAX_LINES of them."""
    if len(names) <= MAX_LINES:
        return [("", names)]
    rows: dict[str, list[str]] = {}
    for name in names:
        rows.setdefault(palette.family(name), []).append(name)
    return list(rows.items())


def lines_with_bands(
    df: pd.DataFrame,
    y: str,
    group: str,
    panels: str,
    x: str = "budget",
    logy: bool = True,
    ylabel: str | None = None,
    hline: float | dict | None = None,
    xlabel: str = "episodes per estimate",
    logx: bool = True,
) -> str:
    """One column per value of ``panels``, one line per ``group`` with its [y_lo, y_hi] band.

    With more than MAX_LINES groups the figure gets one row per estimator family, each row with its legend.
    ``hline``: a dashed reference level, or one per panel value.
    """
    keys = list(dict.fromkeys(df[panels]))
    rows = _family_rows([str(n) for n in dict.fromkeys(df[group])])
    fig, axes = plt.subplots(
        len(rows),
        len(keys),
        figsize=(2.0 + 2.6 * len(keys), 0.4 + 2.3 * len(rows)),
        squeeze=False,
        layout="constrained",
    )
    for r, (fam, names) in enumerate(rows):
        for ax, key in zip(axes[r], keys):
            sub = df[(df[panels] == key) & df[group].astype(str).isin(names)]
            if sub.empty:
                ax.set_axis_off()
                ax.text(
                    0.5,
                    0.5,
                    f"{fam or group} not run on {key}",
                    ha="center",
                    va="center",
                    fontsize=7,
                    color=palette.NEUTRAL,
                    transform=ax.transAxes,
                )
                continue
            for i, (name, g) in enumerate(sub.groupby(group, sort=False)):
                g = g.sort_values(x)
                colour = palette.color(str(name), i)
                ax.plot(
                    g[x],
                    g[y],
                    marker="o",
                    ms=2.5,
                    lw=1.2,
                    label=str(name),
                    color=colour,
                    ls=palette.linestyle(str(name)),
                )
                ax.fill_between(g[x], g[f"{y}_lo"], g[f"{y}_hi"], alpha=0.15, color=colour, lw=0)
            level = hline.get(key) if isinstance(hline, dict) else hline
            if level is not None:
                ax.axhline(level, color="grey", lw=0.8, ls="--")
            if logx:
                ax.set_xscale("log", base=2)
            if logy and (sub[y] > 0).all() and len(sub):
                ax.set_yscale("log")
            ax.set_title(
                f"{key}" + (f" — {fam}" if fam else ""),
                fontsize=8,
                color=palette.FAMILY_COLORS[fam] if fam else "black",
            )
            if r == len(rows) - 1:
                ax.set_xlabel(xlabel)
            if ax is axes[r][0]:
                ax.set_ylabel(ylabel or y)
        _row_legend(axes[r], names)
    return to_svg(fig)


def _row_legend(row_axes, names: list[str]) -> None:
    """One legend for a row of panels, right of its last panel, in the order of ``names``."""
    handles, labels = [], []
    for ax in row_axes:
        for handle, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in labels:
                handles.append(handle)
                labels.append(lab)
    order = sorted(range(len(labels)), key=lambda i: names.index(labels[i]) if labels[i] in names else len(names))
    if labels:
        row_axes[-1].legend(
            [handles[i] for i in order],
            [labels[i] for i in order],
            frameon=False,
            fontsize=7,
            loc="upper left",
            bbox_to_anchor=(1.02, 1.0),
            borderaxespad=0.0,
        )


def ratio_bars(
    df: pd.DataFrame,
    panels: str = "env",
    x: str = "budget",
    ylabel: str = "variance ratio",
    color: str = palette.COLORS["reinforce_baseline"],
) -> str:
    """Bars of a ratio with CI whiskers, one panel per ``panels``; the line at 1 is 'no effect'."""
    keys = list(dict.fromkeys(df[panels]))
    fig, axes = plt.subplots(1, len(keys), figsize=(2.0 + 2.6 * len(keys), 2.5), squeeze=False, layout="constrained")
    for ax, key in zip(axes[0], keys):
        sub = df[df[panels] == key].sort_values(x)
        pos = range(len(sub))
        err = [sub["value"] - sub["lo"], sub["hi"] - sub["value"]]
        ax.bar(pos, sub["value"], yerr=err, capsize=3, color=color, alpha=0.8)
        ax.axhline(1.0, color="grey", lw=0.8, ls="--")
        ax.set_xticks(list(pos), [str(v) for v in sub[x]])
        ax.set_title(str(key), fontsize=8)
        ax.set_xlabel("episodes per estimate")
        if ax is axes[0][0]:
            ax.set_ylabel(ylabel)
    return to_svg(fig)


def panels_with_bands(
    df: pd.DataFrame,
    x: str,
    group: str,
    panels: list[dict],
    xlabel: str,
    colors: dict[str, str] | None = None,
    labels: dict[str, str] | None = None,
    title: str | None = None,
) -> str:
    """Linear-axis panels side by side, one per ``panels`` entry {"y", "ylabel"[, "hline", "points", "ylim"]}.

    Each panel draws one line per ``group`` with its [y_lo, y_hi] band; ``hline``
    is a dashed reference level and ``points`` a list of (x, y, label) markers
    (e.g. a published anchor).  One legend, right of the last panel.
    """
    colors, labels = colors or {}, labels or {}
    fig, axes = plt.subplots(
        1, len(panels), figsize=(2.2 + 2.9 * len(panels), 2.7), squeeze=False, layout="constrained"
    )
    names = [str(n) for n in dict.fromkeys(df[group])]
    for ax, panel in zip(axes[0], panels):
        y = panel["y"]
        for i, (name, g) in enumerate(df.groupby(group, sort=False)):
            g = g.sort_values(x)
            colour = colors.get(str(name)) or palette.color(str(name), i)
            ax.plot(g[x], g[y], lw=1.2, label=labels.get(str(name), str(name)), color=colour)
            ax.fill_between(g[x], g[f"{y}_lo"], g[f"{y}_hi"], alpha=0.15, color=colour, lw=0)
        if panel.get("hline") is not None:
            ax.axhline(panel["hline"], color="grey", lw=0.8, ls="--")
        for point_x, point_y, label in panel.get("points", []):
            ax.plot([point_x], [point_y], marker="*", ms=9, color="black", ls="none")
            ax.annotate(label, (point_x, point_y), textcoords="offset points", xytext=(-4, 6), ha="right", fontsize=7)
        if panel.get("ylim") is not None:
            ax.set_ylim(*panel["ylim"])
        ax.set_xlabel(xlabel)
        ax.set_ylabel(panel.get("ylabel", y), fontsize=8)
        if title:
            ax.set_title(title, fontsize=8)
    _row_legend(axes[0], [labels.get(name, name) for name in names])
    return to_svg(fig)


def pvalue_heatmap(p: pd.DataFrame, claimed: pd.DataFrame, title: str = "") -> str:
    """Env × estimator heatmap of p-values on a log colour scale; claimed-unbiased cells outlined and marked.

    ``p`` and ``claimed`` share index (estimators) and columns (envs); NaN cells (estimator not run) stay blank.
    Small p (dark) rejects H₀: E[ĝ] = ∇J.
    """
    values = p.to_numpy(float)
    floor = 1e-12
    fig, ax = plt.subplots(figsize=(1.6 + 0.62 * p.shape[1], 0.8 + 0.27 * p.shape[0]), layout="constrained")
    shown = np.ma.masked_invalid(np.clip(values, floor, 1.0))
    image = ax.imshow(shown, cmap="cividis", norm=LogNorm(vmin=floor, vmax=1.0), aspect="auto")
    for i in range(p.shape[0]):
        for j in range(p.shape[1]):
            v = values[i, j]
            if v != v:
                continue
            text = f"{v:.2f}" if v >= 0.01 else (f"{v:.0e}" if v >= floor else f"<1e{int(np.log10(floor))}")
            ax.text(j, i, text, ha="center", va="center", fontsize=5.5, color="white" if v < 1e-4 else "black")
            if bool(claimed.iloc[i, j]):
                ax.add_patch(
                    plt.Rectangle(
                        (j - 0.48, i - 0.48), 0.96, 0.96, fill=False, lw=1.4, edgecolor=palette.OKABE_ITO["vermillion"]
                    )
                )
    ax.set_xticks(range(p.shape[1]), list(p.columns), rotation=45, ha="right", fontsize=7)
    ax.set_yticks(range(p.shape[0]), list(p.index), fontsize=7)
    for label in ax.get_yticklabels():  # the row's estimator family, in the family's colour
        label.set_color(palette.FAMILY_COLORS[palette.family(label.get_text())])
    for side in ax.spines.values():
        side.set_visible(False)
    ax.set_title(title, fontsize=8)
    bar = fig.colorbar(image, ax=ax, shrink=0.8)
    bar.set_label("Hotelling p-value (log scale)", fontsize=7)
    return to_svg(fig)


def cost_bars(cost: pd.DataFrame, value: str, xlabel: str, panels: str = "env", group: str = "estimator") -> str:
    """Horizontal bars of ``value`` per ``group``, one panel per ``panels`` value, bars in each group's colour."""
    keys = list(dict.fromkeys(cost[panels]))
    ncols = min(4, len(keys))
    nrows = -(-len(keys) // ncols)
    most = max(int((cost[panels] == key).sum()) for key in keys)
    fig, axes = plt.subplots(
        nrows,
        ncols,
        figsize=(1.2 + 2.3 * ncols, 0.5 + (0.35 + 0.14 * most) * nrows),
        squeeze=False,
        layout="constrained",
    )
    for ax, key in zip(axes.flat, keys):
        sub = cost[cost[panels] == key]
        pos = np.arange(len(sub))
        ax.barh(pos, sub[value], color=[palette.color(str(n), i) for i, n in enumerate(sub[group])])
        ax.set_yticks(pos, [str(n) for n in sub[group]], fontsize=6)
        ax.invert_yaxis()
        ax.set_title(str(key), fontsize=8)
        ax.tick_params(axis="x", labelsize=6)
        ax.set_xlabel(xlabel, fontsize=7)
    for ax in list(axes.flat)[len(keys) :]:
        ax.set_axis_off()
    return to_svg(fig)


def go_boards(boards: list[tuple[list[str], str]], size: float = 2.6) -> str:
    """Several Go positions side by side: [(ascii rows, title), ...]."""
    fig, axes = plt.subplots(1, len(boards), figsize=(size * len(boards), size), squeeze=False)
    for ax, (rows, title) in zip(axes[0], boards):
        n = len(rows)
        ax.set_facecolor("#dcb35c")
        for i in range(n):
            ax.plot([0, n - 1], [i, i], color="black", lw=0.6, zorder=1)
            ax.plot([i, i], [0, n - 1], color="black", lw=0.6, zorder=1)
        for r, line in enumerate(rows):
            for x, char in enumerate(line):
                if char in "XO":
                    ax.add_patch(
                        plt.Circle(
                            (x, n - 1 - r),
                            0.45,
                            facecolor="black" if char == "X" else "white",
                            edgecolor="black",
                            lw=0.6,
                            zorder=2,
                        )
                    )
        ax.set_xticks(range(n), list("ABCDEFGHJKLMNOPQRST"[:n]))
        ax.set_yticks(range(n), [str(i + 1) for i in range(n)])
        ax.tick_params(length=0, labelsize=7)
        for side in ax.spines.values():
            side.set_visible(False)
        ax.set_xlim(-0.7, n - 0.3)
        ax.set_ylim(-0.7, n - 0.3)
        ax.set_aspect("equal")
        ax.set_title(title, fontsize=8)
    fig.tight_layout()
    return to_svg(fig)


def search_gain_fig(rows: list[dict], gain: dict | None, opponent: str) -> matplotlib.figure.Figure:
    """AlphaGo's ablation as win rates: each variant's score against ``opponent`` with its 95% CI (left), the
    search's gain over the policy alone with its CI (right).

    ``rows``: [{label, alphago, alphago_elo, value, lo, hi, games}] in the order to draw (weakest AlphaGo
    variant first); ``gain``: {value, lo, hi} or None.
    """
    fig, axes = plt.subplots(1, 2, figsize=(6.8, 2.9), gridspec_kw={"width_ratios": [3.2, 1]}, squeeze=False)
    ax = axes[0][0]
    x = np.arange(len(rows))
    for k, r in enumerate(rows):
        searched = r["alphago"] != "p"
        ax.errorbar(
            [k],
            [r["value"]],
            yerr=[[max(0.0, r["value"] - r["lo"])], [max(0.0, r["hi"] - r["value"])]],
            fmt="o" if searched else "s",
            color=palette.OKABE_ITO["blue"] if searched else palette.NEUTRAL,
            capsize=3,
        )
        ax.annotate(
            f"n = {r['games']}", (k, r["hi"]), textcoords="offset points", xytext=(0, 4), ha="center", fontsize=6.5
        )
    ax.axhline(0.5, color=palette.NEUTRAL, lw=0.8, ls=":")
    ax.set_xticks(x, [f"{row['label']}\nAlphaGo {row['alphago']}: {row['alphago_elo']}" for row in rows], fontsize=7)
    ax.set_ylim(-0.02, 1.1)
    ax.set_ylabel(f"win rate vs {opponent}\n(Wilson 95% CI)")
    ax.set_title("AlphaGo's ablation order (Fig. 4b), weakest left", fontsize=8)
    ax = axes[0][1]
    if gain is not None:
        ax.errorbar(
            [0],
            [gain["value"]],
            yerr=[[max(0.0, gain["value"] - gain["lo"])], [max(0.0, gain["hi"] - gain["value"])]],
            fmt="D",
            color=palette.OKABE_ITO["vermillion"],
            capsize=3,
        )
    ax.axhline(0.0, color=palette.NEUTRAL, lw=0.8, ls=":")
    ax.set_xticks([0], ["MCTS λ = 0.5\nminus p_σ"], fontsize=7)
    ax.set_xlim(-0.6, 0.6)
    ax.set_ylim(-1.0, 1.0)
    ax.set_ylabel("win-rate gain (Newcombe 95% CI)")
    ax.set_title("search gain", fontsize=8)
    fig.tight_layout()
    return fig


def search_gain(rows: list[dict], gain: dict | None, opponent: str) -> str:
    """:func:`search_gain_fig` as SVG."""
    return to_svg(search_gain_fig(rows, gain, opponent))


def ratio_distributions(df: pd.DataFrame, columns: dict[str, str], group: str = "d", xlabel: str = "ratio") -> str:
    """Empirical CDFs of ratios, one panel per ``columns`` entry (column -> title), one line per ``group``.

    The dashed line at 1 is 'no effect'; the legend (right of the last panel) names the groups.
    """
    fig, axes = plt.subplots(
        1, len(columns), figsize=(2.2 + 2.7 * len(columns), 2.6), squeeze=False, layout="constrained"
    )
    groups = list(dict.fromkeys(df[group]))
    names = [f"{group} = {value}" for value in groups]
    for ax, (column, title) in zip(axes[0], columns.items()):
        for i, value in enumerate(groups):
            ratios = np.sort(df.loc[df[group] == value, column].to_numpy(dtype=float))
            share = np.arange(1, len(ratios) + 1) / len(ratios)
            ax.step(ratios, share, where="post", lw=1.2, label=names[i], color=palette.color(names[i], i))
        ax.axvline(1.0, color="grey", lw=0.8, ls="--")
        ax.set_ylim(0, 1)
        ax.set_title(title, fontsize=8)
        ax.set_xlabel(xlabel)
        if ax is axes[0][0]:
            ax.set_ylabel("share of MDPs ≤ ratio")
    _row_legend(axes[0], names)
    return to_svg(fig)
