"""Report section for stage ``gait``: Kohl & Stone's Aibo walk in MuJoCo (lecture §9.5.1).

Reads results/gait.json, plots/gait/{curves,params}.csv and the filmstrip PNG
the stage rendered; draws speed and fall rate vs traversals (mean over seeds,
95% Student-t bands), our numbers beside the paper's, the learned parameters
beside the start ones, and embeds the filmstrip as a base64 PNG so the HTML
stays self-contained.
"""

from __future__ import annotations

import base64
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from pglab.report import figures
from pglab.report.base import Figure, Section, Table, Tracked, ci, fmt

METHOD_LABELS = {
    "kohl_stone": "Kohl & Stone (t = 15, η = 2)",
    "central": "central differences (24 policies)",
    "lstsq_joint": "least squares on Gaussian perturbations",
    "hill_climb": "hill climbing (random search)",
}


def _bands(curves: pd.DataFrame, columns: list[str]) -> pd.DataFrame:
    """Mean over seeds with a 95% Student-t interval, per (method, evaluations)."""
    rows = []
    for (method, evals), g in curves.groupby(["method", "evaluations"], sort=False):
        row = {"method": method, "evaluations": evals}
        for col in columns:
            x = g[col].to_numpy(float)
            mean = x.mean()
            half = stats.t.ppf(0.975, x.size - 1) * x.std(ddof=1) / np.sqrt(x.size) if x.size > 1 else np.nan
            row.update({col: mean, f"{col}_lo": mean - half, f"{col}_hi": mean + half})
        rows.append(row)
    return pd.DataFrame(rows)


def _filmstrip_img(m: dict) -> str | None:
    """The stage's filmstrip as an inline <img>, or None if the file is not there."""
    candidates = [m.get("run", {}).get("filmstrip_file"), m["results"].get("filmstrip", {}).get("path")]
    for candidate in filter(None, candidates):
        path = Path(candidate)
        if path.is_file():
            data = base64.b64encode(path.read_bytes()).decode("ascii")
            return f'<img src="data:image/png;base64,{data}" alt="gait filmstrip" style="max-width:100%;height:auto">'
    return None


def _bound_note(res: dict) -> tuple[str, dict[str, str]]:
    """A sentence on the parameters the learned gaits pinned to a bound, and a per-param marker."""
    n_runs = len(res["runs"])
    counts: dict[tuple[str, str], int] = {}
    for per in res["methods"].values():
        for side in ("lower", "upper"):
            for name, k in per[f"runs_at_{side}_bound"].items():
                counts[(name, side)] = counts.get((name, side), 0) + k
    pinned = sorted(((k, name, side) for (name, side), k in counts.items() if 2 * k >= n_runs), reverse=True)
    marks = {name: f"{side} bound in {k}/{n_runs} runs" for k, name, side in pinned}
    if not pinned:
        return "No parameter of the learned gaits sits on a bound in the majority of runs.", marks
    parts = [f"{name.replace('_', ' ')} on its {side} bound in {k} of {n_runs} runs" for k, name, side in pinned]
    return (
        "Honest caveat: the learned gaits sit on the box we search in — " + "; ".join(parts) + ". "
        "A parameter on its bound is one the search would have pushed further, so the learned speed is partly a "
        "statement about the box (chosen to stay within what the simulated servos track), not only about the search.",
        marks,
    )


def gait_section(t: Tracked) -> Section | None:
    if not t.has("gait") or "curves" not in t.series.get("gait", {}):
        return None
    metrics = t.metrics["gait"]
    head, res = metrics["headline"], metrics["results"]
    paper = res["paper"]
    methods = list(head["learned_speed_mm_s"])
    n_seeds = head["start_speed_mm_s"]["n"]
    budget = head["evaluations"]
    start = head["start_speed_mm_s"]

    curves = t.series["gait"]["curves"]
    curves = curves.assign(rel_speed=curves["speed_mm_s"] / start["value"])
    bands = _bands(curves, ["speed_mm_s", "rel_speed", "fall_rate"])
    fig_curves = figures.panels_with_bands(
        bands,
        "evaluations",
        "method",
        [
            {"y": "speed_mm_s", "ylabel": "mean speed of the iteration's policies (mm/s)", "hline": start["value"]},
            {
                "y": "rel_speed",
                "ylabel": "speed / start speed",
                "hline": 1.0,
                "points": [(paper["traversals"], paper["learned_mm_s"] / paper["start_mm_s"], "Aibo (paper)")],
            },
            {"y": "fall_rate", "ylabel": "fall rate of the iteration", "ylim": (0.0, None)},
        ],
        xlabel="traversals used",
    )
    ks_method = "kohl_stone" if "kohl_stone" in methods else methods[0]
    best = max(methods, key=lambda k: head["learned_speed_mm_s"][k]["value"])
    falls = ", ".join(f"{k} {head['fall_rate'][k]:.1%}" for k in methods)
    caption_curves = (
        f"Speed vs traversals, mean over {n_seeds} seeds with 95% Student-t bands (dashed: the start gait, "
        f"{ci(start, 0)} mm/s). {ks_method} raised the speed to {ci(head['learned_speed_mm_s'][ks_method], 0)} mm/s, "
        f"×{ci(head['improvement_ratio'][ks_method])} the start, in {budget} traversals; the Aibo gained "
        f"×{head['paper_improvement_ratio']:.2f} in ≈ {paper['traversals']} (star). Fastest learned gait on "
        f"average: {best}, {ci(head['learned_speed_mm_s'][best], 0)} mm/s. Falls during the search: {falls}."
    )
    bound_note, marks = _bound_note(res)

    figs = [Figure(fig_curves, caption_curves)]
    img = _filmstrip_img(metrics)
    if img is not None:
        film = res["filmstrip"]
        figs.append(
            Figure(
                img,
                (
                    "One gait cycle of the start gait (top) and of the fastest learned gait "
                    f"({film['best_method']}, seed {film['best_seed']}, {film['best_speed_mm_s']:.0f} mm/s over "
                    "the stage's fresh noisy traversals) from the side camera, simulated without noise."
                ),
            )
        )

    rows = [["start gait", f"{ci(start, 0)}", "1", f"< {paper['start_mm_s']:.0f}", "–"]]
    for k in methods:
        published, rel = "–", "–"
        if k == "kohl_stone":
            published = f"≈ {paper['learned_mm_s']:.0f} in ≈ {paper['traversals']} traversals"
            rel = f"≈ {head['paper_improvement_ratio']:.2f}"
        elif k == "hill_climb":
            published = f"{paper['hill_climbing_mm_s']} (evolutionary hill climbing)"
        rows.append(
            [
                METHOD_LABELS.get(k, k),
                ci(head["learned_speed_mm_s"][k], 0),
                ci(head["improvement_ratio"][k]),
                published,
                rel,
            ]
        )
    rows.append(["Powell's method", "not run", "–", f"{paper['powell_mm_s']:.0f}", "–"])
    table_anchor = Table(
        f"Learned speed after {budget} traversals (mean [95% Student-t CI] over {n_seeds} seeds, scored on fresh "
        "noisy traversals) beside the published ERS-210 numbers (Kohl & Stone 2004 and the gaits they compare "
        "with). Our robot is a simulation of the Aibo's size, not the Aibo: compare the relative improvement, "
        "not the mm/s.",
        ["gait", "pglab speed (mm/s)", "pglab × start", "published (mm/s)", "published × start"],
        rows,
    )

    params = t.series["gait"].get("params")
    tables = [table_anchor]
    if params is not None and not params.empty:
        names = list(dict.fromkeys(params["param"]))
        prow = []
        for name in names:
            g = params[params["param"] == name].set_index("method")
            first = g.iloc[0]
            prow.append(
                [name, f"[{fmt(first['lower'])}, {fmt(first['upper'])}]", fmt(first["start"])]
                + [fmt(g.loc[k, "learned"]) if k in g.index else "–" for k in methods]
                + [marks.get(name, "")]
            )
        tables.append(
            Table(
                f"The 12 gait parameters (m, s): start gait and the learned ones (mean over {n_seeds} seeds) per "
                "method.",
                ["parameter", "bounds", "start", *methods, "note"],
                prow,
            )
        )

    intro = (
        "Kohl & Stone learned a faster Aibo trot by estimating the gradient of walking speed from t = 15 "
        "perturbed gaits per iteration (each parameter moved by −ε, 0 or +ε) and stepping η = 2 along the "
        "normalised estimate. Here the robot is an Aibo-sized MuJoCo quadruped with the lecture's 12 parameters; "
        "a traversal is a noisy timed walk (random start pose, friction, servo gains and noise) and a fall scores "
        "0. Every method spends the same traversal budget; CIs are 95% Student-t intervals over seeds. " + bound_note
    )
    return Section(
        id="aibo-gait",
        title="Learning to walk: Kohl & Stone's Aibo gait",
        lecture="§9.5.1",
        intro=intro,
        figures=figs,
        tables=tables,
    )
