"""The tournament's games -> Elo, win rates and tables (the reduce of stage go_eval).

Elo: a Bradley-Terry maximum-likelihood fit with a tiny ridge, P(i beats j)
= 1 / (1 + 10^((r_j - r_i) / 400)), with 95 % percentile bootstrap CIs over
games, GNU Go at the lowest level anchored at ``elo.anchor_rating``
(:func:`pglab.go.play.elo.bootstrap_elo`). Win rates: Wilson 95 % intervals, a
draw counting ½. Everything here is a function of the games in schedule
order and the params, never of the order they finished in.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from pglab.go.rules.board import board_from_state, board_to_ascii, make_game, state_from_moves
from pglab.go.play.elo import bootstrap_elo
from pglab.go.play.match import wilson_interval
from pglab.go.rules.record import GameRecord
from pglab.go.play.tournament import Job, Setup, mcts_name, score_of, sgf_name

PAPER = {
    "elo": {"rvp": 2890, "rp": 2416, "vp": 2177, "rv": 2077, "v": 1655, "p": 1517, "r": 1457},
    "order": ["rvp", "rp", "vp", "rv", "v", "p", "r"],
    "best_lambda": 0.5, "c_puct": 5.0, "rl_vs_pachi_winrate": 0.85, "rl_vs_sl_winrate": 0.8,
    "source": "Silver et al. 2016, Extended Data Table 7 (single machine, 19x19, 5 s per move)",
}
"""AlphaGo's ablation (r = rollouts, v = value net, p = policy-net priors), λ = 0.5 best, p_rho beat Pachi 85%."""
OURS_TO_PAPER = {0.5: "rvp", 1.0: "rp", 0.0: "vp"}
"""Our MCTS with p_sigma priors at λ = 0.5 / 1 / 0 is AlphaGo's rvp / rp / vp."""


def final_board(rec: GameRecord) -> list[str]:
    state = state_from_moves(make_game(rec.board_size, rec.komi), rec.moves)
    return board_to_ascii(board_from_state(state, rec.board_size)).splitlines()


def fit_elo(names: Sequence[str], jobs: Sequence[Job], records: dict[int, GameRecord], anchor: str,
            elo_params: dict, seed: int) -> dict[str, dict]:
    """Each entrant's Elo with its bootstrap interval: name -> {value, lo, hi}."""
    index = {n: k for k, n in enumerate(names)}
    games = [(index[j.black], index[j.white], score_of(records[j.index], j.black)) for j in jobs]
    fit = bootstrap_elo(games, len(names), anchor=index[anchor], anchor_rating=elo_params["anchor_rating"],
                        ridge=elo_params["ridge"], n_boot=elo_params["bootstrap"], seed=seed)
    return {n: {"value": float(fit["elo"][k]), "lo": float(fit["lo"][k]), "hi": float(fit["hi"][k])}
            for n, k in index.items()}


def pair_table(names: Sequence[str], jobs: Sequence[Job], records: dict[int, GameRecord]) -> dict[str, dict]:
    """Per pair: games and score of the first-named entrant (a pairwise table for the report)."""
    order = {n: k for k, n in enumerate(names)}
    pairs: dict[str, dict] = {}
    for job in jobs:
        a, b = sorted((job.black, job.white), key=order.get)
        row = pairs.setdefault(f"{a} vs {b}", {"a": a, "b": b, "games": 0, "score_a": 0.0})
        row["games"] += 1
        row["score_a"] += score_of(records[job.index], a)
    return pairs


def winrate_vs(agent: str, opponent: str, jobs: Sequence[Job], records: dict[int, GameRecord]) -> dict:
    """``agent``'s score rate against ``opponent`` with its Wilson interval."""
    recs = [records[j.index] for j in jobs if {j.black, j.white} == {agent, opponent}]
    score = sum(score_of(r, agent) for r in recs)
    lo, hi = wilson_interval(score, len(recs))
    return {"value": score / len(recs) if recs else float("nan"), "lo": lo, "hi": hi, "games": len(recs)}


def sample_game(best: str, anchor: str, jobs: Sequence[Job], records: dict[int, GameRecord]) -> dict | None:
    """The best agent's first game against the anchor GNU Go (the report's board diagram)."""
    for j in jobs:
        if {j.black, j.white} == {best, anchor}:
            rec = records[j.index]
            return {"agent": best, "opponent": anchor, "agent_color": "black" if j.black == best else "white",
                    "result": rec.result, "moves": list(rec.moves), "final_board": final_board(rec),
                    "sgf": sgf_name(j)}
    return None


def tournament_metrics(p: dict, setup: Setup, names: Sequence[str], jobs: Sequence[Job],
                       records: dict[int, GameRecord], seed: int) -> tuple[dict, dict, dict]:
    """The go_eval section ``p`` and its games (by schedule index) -> (headline, results, elo by entrant)."""
    levels = sorted(p["gnugo_levels"])
    anchor = f"gnugo_l{levels[0]}"
    elo = fit_elo(names, jobs, records, anchor, p["elo"], seed)
    best = max((n for n in names if not n.startswith("gnugo_")), key=lambda n: elo[n]["value"])
    headline = {f"{n}_elo": elo[n] for n in names if n.startswith("mcts_lambda_")}
    for level in levels:
        headline[f"best_agent_winrate_vs_gnugo_level{level}"] = winrate_vs(best, f"gnugo_l{level}", jobs, records)
    headline.update({
        "best_agent": best,
        "elo": elo,
        "ranking": sorted(names, key=lambda n: -elo[n]["value"]),
        "anchor": {"entrant": anchor, "rating": p["elo"]["anchor_rating"]},
        "games": len(jobs), "games_per_pair": p["games_per_pair"], "simulations": p["mcts"]["simulations"],
        "board_size": setup.board_size, "komi": setup.komi,
        "paper": PAPER,
        "ours_to_paper": {mcts_name(lam): OURS_TO_PAPER[lam] for lam in p["lambdas"] if lam in OURS_TO_PAPER},
        "ci": "Elo: Bradley-Terry MLE (ridge %g), 95%% percentile bootstrap over games (%d resamples); "
              "win rates: Wilson 95%% (a draw counts 1/2)" % (p["elo"]["ridge"], p["elo"]["bootstrap"]),
    })
    results = {
        "entrants": setup.entrants,
        "pairs": pair_table(names, jobs, records),
        "games": [{"index": j.index, "black": j.black, "white": j.white, "result": records[j.index].result,
                   "moves": len(records[j.index].moves), "end": records[j.index].info.get("end")} for j in jobs],
        "sample_game": sample_game(best, anchor, jobs, records),
    }
    return headline, results, elo


def elo_rows(names: Sequence[str], setup: Setup, elo: dict[str, dict]) -> list[dict]:
    """plots/go_eval/elo.csv: one row per entrant."""
    return [{"entrant": n, "kind": setup.entrants[n]["kind"], "lam": setup.entrants[n].get("lam", ""),
             "elo": elo[n]["value"], "lo": elo[n]["lo"], "hi": elo[n]["hi"]} for n in names]


def timing(setup: Setup, jobs: Sequence[Job], records: dict[int, GameRecord]) -> dict:
    """Wall-clock numbers of the games as played (they differ between executions: the ``run`` block).

    Simulations per second of each MCTS entrant, also per CPU second of the
    searching process (what one idle core would do on a shared machine), and
    the mean seconds of its games against GNU Go.
    """
    sims: dict[str, int] = {}
    secs: dict[str, float] = {}
    cpu: dict[str, float] = {}
    vs_gnugo: dict[str, list[float]] = {}
    for j in jobs:
        info = records[j.index].info
        against_gnugo = any(setup.entrants[o]["kind"] == "gnugo" for o in (j.black, j.white))
        for side, name in (("black", j.black), ("white", j.white)):
            if setup.entrants[name]["kind"] != "mcts":
                continue
            sims[name] = sims.get(name, 0) + int(info.get(f"{side}_sims", 0))
            secs[name] = secs.get(name, 0.0) + float(info.get(f"{side}_seconds", 0.0))
            cpu[name] = cpu.get(name, 0.0) + float(info.get(f"{side}_cpu_seconds", 0.0))
            if against_gnugo:
                vs_gnugo.setdefault(name, []).append(float(info.get("seconds", 0.0)))
    return {
        "simulations_per_second": {n: sims[n] / secs[n] for n in sims if secs[n] > 0},
        "simulations_per_cpu_second": {n: sims[n] / cpu[n] for n in sims if cpu[n] > 0},
        "mcts_game_seconds_vs_gnugo": {n: float(np.mean(v)) for n, v in vs_gnugo.items()},
        "mean_game_seconds": float(np.mean([records[j.index].info.get("seconds", 0.0) for j in jobs])),
    }
