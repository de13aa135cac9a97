"""Report section for stages ``go_rl`` and ``go_value``: AlphaGo phases 2-3 on a small board
(docs/DESIGN.md, "The AlphaGo phases"; lecture §9.5.2).

Reads results/go_rl.json, results/go_value.json, plots/go_rl/winrate.csv,
plots/go_value/mse.csv and plots/go_value/mse_vs_games.csv only; draws the win
rate of p_rho vs p_sigma over the REINFORCE iterations (Wilson 95% bands), the
value nets' train/test MSE per epoch for the one-position-per-game and the
all-positions datasets beside the noise floor E[1 - v*(s)^2] and the best
constant predictor, the test MSE against the number of training games, and
tabulates the final numbers beside AlphaGo's anchors.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
from matplotlib.ticker import MaxNLocator, NullLocator

from pglab.report import figures, palette
from pglab.report.base import Figure, Section, Table, Tracked

DATASET_LABELS = {
    "one_per_game": "one position per game (AlphaGo's scheme)",
    "all_positions": "all positions of fewer games",
}


def _winrate_figure(curve, paper: dict) -> str:
    fig, ax = plt.subplots(figsize=(4.6, 2.8))
    g = curve.sort_values("iteration")
    ax.fill_between(g["iteration"], g["ci_low"], g["ci_high"], color=palette.color("rl"), alpha=0.2, lw=0)
    ax.plot(g["iteration"], g["winrate"], marker="o", ms=3, color=palette.color("rl"), label="p_ρ vs p_σ (ours)")
    ax.axhline(0.5, color="black", lw=0.6, ls="-.")
    ax.axhline(paper["rl_vs_sl_winrate"], color="grey", lw=0.8, ls="--")
    ax.annotate(
        f"AlphaGo {paper['rl_vs_sl_winrate']:.0%} after {paper['iterations']:,} iterations",
        (g["iteration"].min(), paper["rl_vs_sl_winrate"]),
        textcoords="offset points",
        xytext=(0, 3),
        fontsize=7,
    )
    ax.set_ylim(0.0, 1.0)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("REINFORCE iteration")
    ax.set_ylabel("win rate vs p_σ")
    ax.legend(frameon=False, fontsize=7, loc="lower right")
    fig.tight_layout()
    return figures.to_svg(fig)


def _floor_and_constant(ax, head: dict, x0: float, x1: float) -> None:
    """The noise floor (line and 95% band) and the best constant's test MSE, as horizontal references."""
    floor, const = head.get("value_mse_floor"), head.get("value_mse_constant")
    if floor is not None and floor.get("lo") is not None:
        ax.fill_between([x0, x1], floor["lo"], floor["hi"], color="black", alpha=0.12, lw=0)
    if floor is not None:
        ax.axhline(floor["value"], color="black", lw=0.9, label=f"noise floor E[1 − v*²] = {floor['value']:.3f}")
    if const is not None:
        ax.axhline(const["value"], color="black", lw=0.8, ls="-.", label=f"best constant = {const['value']:.3f}")


def _mse_figure(curves, paper: dict, head: dict) -> str:
    fig, axes = plt.subplots(1, 2, figsize=(6.8, 3.0), squeeze=False, sharey=True)
    for ax, name in zip(axes[0], ("one_per_game", "all_positions")):
        colour = palette.color(name)
        g = curves[curves["dataset"] == name].sort_values("epoch")
        ax.plot(g["epoch"], g["test_mse"], marker="o", ms=3, color=colour, label="test (held-out games)")
        ax.plot(g["epoch"], g["train_mse"], marker="o", ms=3, color=colour, ls=":", label="train")
        if name == "one_per_game":
            _floor_and_constant(ax, head, g["epoch"].min(), g["epoch"].max())
        a = paper[name]
        ax.axhline(a["test_mse"], color="grey", lw=0.8, ls="--")
        ax.axhline(a["train_mse"], color="grey", lw=0.8, ls=":")
        ax.annotate(
            f"AlphaGo {a['train_mse']} / {a['test_mse']}",
            (g["epoch"].min(), a["test_mse"]),
            textcoords="offset points",
            xytext=(0, 3),
            fontsize=7,
        )
        ax.set_title(DATASET_LABELS[name], fontsize=8)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_xlabel("epoch")
        ax.legend(frameon=False, fontsize=7)
    axes[0][0].set_ylabel("MSE of v_θ(s) vs z")
    fig.tight_layout()
    return figures.to_svg(fig)


def _games_figure(curve, head: dict) -> str:
    """Test MSE (one position per game) against the training games, log x, 95% CIs, the floor and the constant."""
    fig, ax = plt.subplots(figsize=(4.6, 2.8))
    g = curve.sort_values("games")
    colour = palette.color("one_per_game")
    ax.fill_between(g["games"], g["lo"], g["hi"], color=colour, alpha=0.2, lw=0)
    ax.plot(g["games"], g["mse"], marker="o", ms=3, color=colour, label="v_θ test MSE (95% CI)")
    _floor_and_constant(ax, head, g["games"].min(), g["games"].max())
    ax.set_xscale("log")
    ax.set_xticks(g["games"], [f"{int(n):,}" for n in g["games"]])  # the fitted sizes, not powers of ten
    ax.xaxis.set_minor_locator(NullLocator())
    ax.set_xlabel("training games (one position each)")
    ax.set_ylabel("test MSE")
    ax.legend(frameon=False, fontsize=7)
    fig.tight_layout()
    return figures.to_svg(fig)


def _value_rows(vh: dict) -> list[list[str]]:
    """The floor, the net, the constant, the excess over the floor and the gain over the constant, with CIs."""
    names = (
        ("value_mse_floor", "noise floor E[1 − v*(s)²] (continuations)"),
        ("value_mse_test_one_per_game", "v_θ test MSE, one per game"),
        ("value_mse_constant", "best constant's test MSE"),
        ("value_mse_excess_over_floor", "v_θ's excess over the floor E[(v − v*)²] (floor positions)"),
        ("value_mse_gain_over_constant", "v_θ MSE − constant's (paired)"),
    )
    return [
        [label, _mse(vh[key]), "—", f"{vh[key]['n']:,} positions", "—"]
        for key, label in names
        if isinstance(vh.get(key), dict)
    ]


def _ablation_table(rows: list[dict], floor: dict) -> Table:
    """What each means bought v_theta: a row per variant, paired on one test set (``value_units.ablation_rows``)."""
    body = [
        [
            row["what"].replace("v_theta", "v_θ"),  # the stage's description, with the lecture's symbol
            _mse(row["mse_test"]),
            "—" if row["variant"] == "v_theta" else _mse(row["minus_v_theta"]),
            _mse(row["excess_over_floor"]),
        ]
        for row in rows
    ]
    return Table(
        "Ablation of v_θ: each row changes one thing. Test MSE and the paired difference to v_θ on the same "
        f"{rows[0]['mse_test']['positions']:,} held-out positions (95% CIs clustered by game; below 0: better than "
        "v_θ); the excess over the noise floor E[(v − v*)²] on the floor's "
        f"{rows[0]['excess_over_floor']['n']:,} positions, estimated from their {floor['floor']['continuations']} "
        "continuations each, (v − v̂)² − f̂/M, unbiased.",
        ["v_θ variant", "test MSE", "minus v_θ (paired)", "excess over the floor"],
        body,
    )


def _wilson(w: float, lo: float, hi: float) -> str:
    return f"{w:.1%} [{lo:.1%}, {hi:.1%}]"


def _mse(iv: dict) -> str:
    if iv.get("lo") is None:  # one game in the split: no clustered interval
        return f"{iv['value']:.3f} [no CI: 1 game]"
    return f"{iv['value']:.3f} [{iv['lo']:.3f}, {iv['hi']:.3f}]"


def go_rl_section(t: Tracked) -> Section | None:
    if not t.has("go_rl") or "winrate" not in t.series.get("go_rl", {}):
        return None
    rl_metrics = t.metrics["go_rl"]
    head, paper = rl_metrics["headline"], rl_metrics["headline"]["paper"]
    n = head["board_size"]
    final = _wilson(head["rl_vs_sl_winrate"], head["rl_vs_sl_ci_low"], head["rl_vs_sl_ci_high"])
    figs = [
        Figure(
            _winrate_figure(t.series["go_rl"]["winrate"], paper),
            (
                f"Win rate of p_ρ against p_σ on fresh sampled games during REINFORCE ({head['games_per_iteration']} "
                f"games per iteration against a pool opponent, a snapshot every {head['snapshot_every']} iterations), "
                f"Wilson 95% bands, {n}×{n}. After {head['iterations']} iterations ({head['training_games']:,} "
                f"training games) p_ρ wins {final} of {head['rl_vs_sl_games']} games against p_σ"
                + (
                    f" (at iteration 0, p_ρ = p_σ: {head['initial_vs_sl_winrate']:.1%})"
                    if head.get("initial_vs_sl_winrate") is not None
                    else ""
                )
                + f"; AlphaGo's p_ρ won {paper['rl_vs_sl_winrate']:.0%} after {paper['iterations']:,} iterations of "
                f"{paper['games_per_iteration']} games."
            ),
        )
    ]
    rows = [
        [
            "p_ρ vs p_σ win rate",
            final,
            f"{paper['rl_vs_sl_winrate']:.0%}",
            f"{head['iterations']} × {head['games_per_iteration']} games",
            f"{paper['iterations']:,} × {paper['games_per_iteration']} games",
        ]
    ]
    tables = []
    intro_value = ""
    if t.has("go_value") and "mse" in t.series.get("go_value", {}):
        v = t.metrics["go_value"]
        value_headline, vres = v["headline"], v["results"]["datasets"]
        value_paper = value_headline["paper"]
        one, allp = vres["one_per_game"], vres["all_positions"]
        figs.append(
            Figure(
                _mse_figure(t.series["go_value"]["mse"], value_paper, value_headline),
                (
                    "Value network v_θ: train/test MSE per epoch, the same net and schedule on "
                    f"{value_headline['positions']:,} "
                    f"positions either one per game ({one['games']:,} games) or all positions of {allp['games']} "
                    f"games, split by game. Final train/test MSE: one per game {_mse(one['mse_train'])} / "
                    f"{_mse(one['mse_test'])} (gap {one['gap']:+.3f}); all positions {_mse(allp['mse_train'])} / "
                    f"{_mse(allp['mse_test'])} (gap {allp['gap']:+.3f}); 95% CIs clustered by game. AlphaGo: "
                    f"{value_paper['one_per_game']['train_mse']} / {value_paper['one_per_game']['test_mse']} vs "
                    f"{value_paper['all_positions']['train_mse']} / {value_paper['all_positions']['test_mse']} on "
                    f"{value_paper['positions']:,} "
                    "positions."
                    + (
                        " Black line and band: the noise floor E[1 − v*(s)²] = "
                        f"{_mse(value_headline['value_mse_floor'])}, from "
                        f"{value_headline['floor_continuations']} p_ρ continuations of each of "
                        f"{value_headline['value_mse_floor']['n']} "
                        "held-out positions; dash-dotted: the best constant (mean training z), "
                        f"{_mse(value_headline['value_mse_constant'])}."
                        if isinstance(value_headline.get("value_mse_floor"), dict)
                        else ""
                    )
                ),
            )
        )
        if "mse_vs_games" in t.series["go_value"] and isinstance(value_headline.get("value_mse_floor"), dict):
            curve = t.series["go_value"]["mse_vs_games"]
            figs.append(
                Figure(
                    _games_figure(curve, value_headline),
                    (
                        "Test MSE of v_θ (one position per game, the same "
                        f"{value_headline['value_mse_test_one_per_game']['n']:,} "
                        "test positions) against the number of training games (nested subsets, log scale), 95% CIs "
                        "clustered by game; the floor and the best constant as in the previous figure. Excess over the "
                        f"floor at {int(curve['games'].max()):,} games: "
                        f"{_mse(value_headline['value_mse_excess_over_floor'])}; "
                        f"gain over the constant (paired): {_mse(value_headline['value_mse_gain_over_constant'])}."
                    ),
                )
            )
        for name in ("one_per_game", "all_positions"):
            dataset = vres[name]
            rows.append(
                [
                    f"v_θ MSE train / test, {DATASET_LABELS[name]}",
                    f"{_mse(dataset['mse_train'])} / {_mse(dataset['mse_test'])}",
                    f"{value_paper[name]['train_mse']} / {value_paper[name]['test_mse']}",
                    f"{dataset['positions']:,} positions",
                    f"{value_paper['positions']:,} positions",
                ]
            )
        rows += _value_rows(value_headline)
        if v["results"].get("ablation"):
            tables.append(_ablation_table(v["results"]["ablation"], v["results"]["floor"]))  # after the main table
        dropped = one["games_dropped"]
        intro_value = (
            " The value network v_θ regresses the outcome z (for the player to move) on positions of self-play "
            "games, Δθ ∝ (z − v_θ(s)) ∇v_θ(s). AlphaGo found that all positions of a game are so correlated that "
            "the network memorises games (test MSE 0.37 vs 0.19 train) and took one position per game: s_{U+1} "
            "after p_σ for U − 1 moves and one uniform random move, with p_ρ playing on to the end. We ran both on "
            f"the same number of positions: the gap test − train is {one['gap']:+.3f} for one per game against "
            f"{allp['gap']:+.3f} for all positions"
            + (
                f" ({dropped} of {one['games_played']} one-per-game games ended before move U and gave no position)"
                if dropped
                else ""
            )
            + ". With thousands of positions instead of AlphaGo's 30 million, both test MSEs stay near 1; how near "
            "1 any predictor must stay is the noise floor E[1 − v*(s)²] (v*(s) the expected outcome from s under "
            "the self-play policies), which we estimate from repeated p_ρ continuations of held-out positions: "
            "an unbiased f̂(s) = (1 − v̂²) M / (M − 1) per position."
        )
    tables.insert(
        0,
        Table(
            "Our phase-2/3 numbers beside AlphaGo's (Silver et al. 2016; 19×19, 50 GPUs). Win rates: both players "
            "sample from their policies, colors split evenly, Wilson 95% intervals (a draw counts ½). MSE intervals: "
            "±1.96 standard errors clustered by game.",
            ["quantity", "ours", "AlphaGo", "our budget", "AlphaGo budget"],
            rows,
        ),
    )
    intro = (
        "AlphaGo's second phase improves p_σ by policy-gradient self-play: p_ρ starts at σ, plays mini-batches of "
        "games against an opponent drawn uniformly from a pool of its own earlier snapshots, and follows REINFORCE "
        "with the terminal reward, Δρ ∝ z_t ∇_ρ log p_ρ(a_t|s_t) over its own moves (z = ±1), here TorchRL's "
        "ReinforceLoss with a zero critic. The pool keeps p_ρ from overfitting to its current self. "
        f"On {n}×{n} with {head['training_games']:,} training games on one CPU thread, p_ρ wins {final} against p_σ "
        f"(AlphaGo: {paper['rl_vs_sl_winrate']:.0%} after {paper['iterations'] * paper['games_per_iteration']:,} "
        "games)."
        + (
            f" On the positions of those games p_ρ's mean policy entropy is {head['entropy_rho']:.2f} nats against "
            f"p_σ's {head['entropy_sigma']:.2f}: the gain "
            + (
                "is not a collapse to near-deterministic play."
                if head["entropy_rho"] >= 0.8 * head["entropy_sigma"]
                else "comes with a much sharper policy, partly a collapse towards deterministic play against a "
                "sampling opponent."
            )
            if head.get("entropy_rho") is not None
            else ""
        )
        + intro_value
    )
    return Section(
        id="alphago-phase2-3",
        title="AlphaGo phases 2–3: RL policy p_ρ and value network v_θ",
        lecture="§9.5.2",
        intro=intro,
        figures=figs,
        tables=tables,
    )
