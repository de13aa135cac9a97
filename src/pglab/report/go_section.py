"""Report section for ``go_expert_data``, ``go_rollout`` and ``go_sl``: AlphaGo phase 1 on a small board
(docs/DESIGN.md, "The AlphaGo phases"; lecture §9.5.2).

Reads results/go_expert_data.json, results/go_sl.json,
plots/go_sl/accuracy.csv (p_sigma's epochs) and plots/go_rollout/accuracy.csv
(p_pi's epochs) only; draws the per-epoch accuracy of p_sigma and
p_pi beside AlphaGo's anchors, tabulates accuracy and time per move beside the
paper's, states the win rates against GNU Go with their Wilson intervals, and
draws the final positions of a stored expert game and of p_sigma's first game
against GNU Go from the move records the stages wrote into their metrics.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import pandas as pd
from matplotlib.ticker import MaxNLocator

from pglab.report import figures, palette
from pglab.report.base import Figure, Section, Table, Tracked

POLICY_LABELS = {"sl": "SL policy p_σ (CNN)", "rollout": "rollout policy p_π (3×3 patterns)"}


def _accuracy_figure(curves, paper: dict, uniform: float) -> str:
    fig, axes = plt.subplots(1, 2, figsize=(6.8, 2.8), squeeze=False)
    anchors = {
        "sl": [(paper["sl_test_accuracy"], "AlphaGo p_σ 55.7%"), (paper["prior_art_accuracy"], "prior art 44.4%")],
        "rollout": [(paper["rollout_test_accuracy"], "AlphaGo p_π 24.2%")],
    }
    for ax, policy in zip(axes[0], ("sl", "rollout")):
        g = curves[curves["policy"] == policy].sort_values("epoch")
        if g.empty:
            ax.set_axis_off()
            continue
        colour = palette.color(policy)
        ax.plot(g["epoch"], g["test_accuracy"], marker="o", ms=3, color=colour, label="test (held-out games)")
        ax.plot(g["epoch"], g["train_accuracy"], marker="o", ms=3, color=colour, ls=":", label="train (augmented)")
        for y, label in anchors[policy]:
            ax.axhline(y, color="grey", lw=0.8, ls="--")
            ax.annotate(label, (g["epoch"].min(), y), textcoords="offset points", xytext=(0, 3), fontsize=7)
        ax.axhline(uniform, color="black", lw=0.6, ls="-.")
        ax.annotate(
            "uniform random", (g["epoch"].min(), uniform), textcoords="offset points", xytext=(0, 3), fontsize=7
        )
        ax.set_ylim(0.0, max(0.62, float(g[["test_accuracy", "train_accuracy"]].max().max()) + 0.05))
        ax.set_title(POLICY_LABELS[policy], fontsize=8)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_xlabel("epoch")
        ax.set_ylabel("top-1 move-prediction accuracy")
        ax.legend(frameon=False, fontsize=7, loc="center right")
    fig.tight_layout()
    return figures.to_svg(fig)


def _wilson(head: dict, policy: str) -> str:
    return (
        f"{head[f'{policy}_winrate_vs_gnugo']:.0%} [{head[f'{policy}_winrate_ci_low']:.0%}, "
        f"{head[f'{policy}_winrate_ci_high']:.0%}]"
    )


def go_phase1_section(t: Tracked) -> Section | None:
    if not t.has("go_sl") or "accuracy" not in t.series.get("go_sl", {}):
        return None
    metrics = t.metrics["go_sl"]
    head, res, run = metrics["headline"], metrics["results"], metrics.get("run", {})
    paper = head["paper"]
    n = head["board_size"]
    expert = t.metrics.get("go_expert_data")
    games = head["winrate_games"]
    sl_entry, ro_acc = head["sl_test_accuracy"], head["rollout_test_accuracy"]
    # {value, lo, hi, n, games} (a CI clustered by test game); a bare number in go_sl metrics of before the CI
    sl_acc = sl_entry["value"] if isinstance(sl_entry, dict) else sl_entry
    sl_ci = (
        f" (95% CI {sl_entry['lo']:.1%}–{sl_entry['hi']:.1%}, clustered by game)" if isinstance(sl_entry, dict) else ""
    )
    uniform = head["uniform_test_accuracy"]

    # p_pi's curve comes from go_rollout; go_sl outputs of before the split carried both policies' rows.
    curves = t.series["go_sl"]["accuracy"]
    if "accuracy" in t.series.get("go_rollout", {}):
        curves = pd.concat(
            [curves[curves["policy"] != "rollout"], t.series["go_rollout"]["accuracy"]], ignore_index=True
        )
    figs = [
        Figure(
            _accuracy_figure(curves, paper, uniform),
            (
                f"Move-prediction accuracy per epoch on {res['positions_test']:,} held-out positions (test games never "
                f"seen in training) and {res['positions_train']:,} training positions, {n}×{n}. p_σ reached "
                f"{sl_acc:.1%}{sl_ci} after {head['sl_epochs_run']} epoch(s), p_π {ro_acc:.1%}; uniform random over "
                f"legal moves scores {uniform:.1%}. AlphaGo's p_σ reached {paper['sl_test_accuracy']:.1%} on KGS 19×19 "
                f"(prior art {paper['prior_art_accuracy']:.1%}), its p_π {paper['rollout_test_accuracy']:.1%}: our "
                f"data are GNU Go level-{expert['headline']['gnugo_level'] if expert else '?'} games on a small board, "
                "so the numbers are comparable in kind, not in difficulty."
            ),
        )
    ]

    boards = []
    if expert and expert["results"].get("sample_game"):
        g = expert["results"]["sample_game"]
        boards.append((g["final_board"], f"expert game {g['game']} (GNU Go self-play), {g['result'] or 'no result'}"))
    if res.get("sample_game"):
        g = res["sample_game"]
        boards.append(
            (g["final_board"], f"p_σ (Black) vs GNU Go, {g['result'] or 'no result'}, {len(g['moves'])} moves")
        )
    if boards:
        figs.append(
            Figure(
                figures.go_boards(boards),
                (
                    "Final positions of the first stored expert game and of p_σ's first game against "
                    f"GNU Go level {head['gnugo_level']}, replayed from the move records the stages stored."
                ),
            )
        )

    sl_us, ro_us = run.get("sl_us_per_move"), run.get("rollout_us_per_move")
    ratio = run.get("sl_over_rollout_time")
    play_us, rate = run.get("rollout_us_per_move_playout"), run.get("rollout_playouts_per_second")
    numpy_us = run.get("rollout_us_per_move_numpy")

    def us(v):
        return "–" if v is None else (f"{v / 1000:.2f} ms" if v >= 1000 else f"{v:.0f} µs")

    rows = [
        [
            "SL policy p_σ",
            f"{sl_acc:.1%}" + (f" [{sl_entry['lo']:.1%}, {sl_entry['hi']:.1%}]" if sl_ci else ""),
            f"{paper['sl_test_accuracy']:.1%} (all features "
            f"{paper['sl_test_accuracy_all_features']:.1%}; prior art {paper['prior_art_accuracy']:.1%})",
            us(sl_us),
            "3 ms (GPU)",
            _wilson(head, "sl") if games else "not played",
        ],
        [
            "rollout policy p_π",
            f"{ro_acc:.1%}",
            f"{paper['rollout_test_accuracy']:.1%}",
            us(ro_us)
            + (f"; {play_us:.1f} µs inside compiled playouts ({rate:,.0f} playouts/s)" if play_us else "")
            + (f"; numpy path {us(numpy_us)}" if numpy_us else ""),
            "2 µs",
            _wilson(head, "rollout") if games else "not played",
        ],
        ["uniform random", f"{uniform:.1%}", "–", "–", "–", "–"],
    ]
    tables = [
        Table(
            f"Our phase-1 numbers beside AlphaGo's (Silver et al. 2016). Time per move is wall time of one "
            f"select_action at batch 1 on one CPU thread; p_σ / p_π time ratio {ratio:.1f}× (AlphaGo: 1500×). Win "
            f"rates are against GNU Go level {head['gnugo_level']} without search, {games} games per policy with "
            "colors alternating, Wilson 95% intervals (a draw counts ½)."
            if ratio
            else "Our phase-1 numbers.",
            ["policy", "test accuracy", "AlphaGo accuracy", "time per move", "AlphaGo time", "win rate vs GNU Go"],
            rows,
        )
    ]
    if expert:
        expert_headline = expert["headline"]
        tables.append(
            Table(
                "The expert data: GNU Go self-play games, split by game into train and test.",
                ["games", "board", "GNU Go level", "train positions", "test positions", "Black wins", "mean moves"],
                [
                    [
                        expert_headline["games"],
                        f"{expert_headline['board_size']}×{expert_headline['board_size']}",
                        expert_headline["gnugo_level"],
                        f"{expert_headline['positions_train']:,}",
                        f"{expert_headline['positions_test']:,}",
                        f"{expert_headline['black_win_rate']:.1%}",
                        f"{expert_headline['mean_moves']:.1f}",
                    ]
                ],
            )
        )

    shortfalls = []
    if sl_acc < paper["sl_test_accuracy"]:
        shortfalls.append(
            f"p_σ predicts {sl_acc:.1%} of expert moves, short of AlphaGo's "
            f"{paper['sl_test_accuracy']:.1%}"
            + (
                f" and below the prior art's {paper['prior_art_accuracy']:.1%}"
                if sl_acc < paper["prior_art_accuracy"]
                else ""
            )
            + f" ({head['sl_epochs_run']} epochs on one CPU thread, a small net, "
            f"{res['positions_train']:,} training positions)"
        )
    fast_us = play_us if play_us is not None else ro_us
    if fast_us is not None and fast_us > 10 * paper["rollout_us_per_move"]:
        shortfalls.append(
            f"p_π takes {us(fast_us)} per move, not AlphaGo's 2 µs in C++, so the "
            f"speed gap to p_σ is {sl_us / fast_us:.1f}×, not 1500×"
        )
    elif play_us is not None and ratio:
        shortfalls.append(
            f"p_π's move inside a compiled playout takes {play_us:.1f} µs (AlphaGo 2 µs), but one "
            f"move chosen from a pyspiel state costs {us(ro_us)} (the state's history is replayed), "
            f"so p_σ / p_π is {sl_us / play_us:.0f}× inside playouts and {ratio:.1f}× per agent move"
        )
    if games:
        shortfalls.append(
            f"without search p_σ wins {_wilson(head, 'sl')} and p_π {_wilson(head, 'rollout')} of "
            f"{games} games against GNU Go level {head['gnugo_level']}"
        )
    intro = (
        "AlphaGo's first phase learns from expert games: a convolutional SL policy p_σ trained by maximum "
        "likelihood on expert moves (Δσ ∝ ∂log p_σ(a|s)/∂σ, with the 8 board symmetries as augmentation), and a "
        "fast linear rollout policy p_π over local 3×3 patterns for playouts. With no human games offline, the "
        f"experts are GNU Go self-play games on {n}×{n}. Honest caveats: " + "; ".join(shortfalls) + "."
        if shortfalls
        else "AlphaGo's first phase: the SL policy p_σ and the rollout policy p_π."
    )
    return Section(
        id="alphago-phase1",
        title="AlphaGo phase 1: expert data, SL policy and rollout policy",
        lecture="§9.5.2",
        intro=intro,
        figures=figs,
        tables=tables,
    )
