"""DVC stage ``go_eval``: AlphaGo's MCTS variants in a tournament with the policies and GNU Go (SPEC section 8).

Reads ``go_eval`` from params.yaml and the checkpoints of go_sl (p_sigma),
go_rollout (p_pi), go_rl (p_rho) and go_value (v_theta). Entrants: the policies without
search (uniform random, p_pi, p_sigma, p_rho: each samples its moves, as
AlphaGo evaluated its policy networks), PUCT MCTS with p_sigma priors and
leaf value (1 - λ) v_theta + λ z for each λ in ``lambdas``, and GNU Go at
``gnugo_levels`` through GTP. Round robin, ``games_per_pair`` games per pair
with colours alternating, over spawned worker processes; every game is saved
as SGF under data/go/eval/sgf/ as it ends, and a rerun after a kill plays
only the missing games. Elo: a Bradley-Terry maximum-likelihood fit with a
tiny ridge and percentile bootstrap CIs over games, GNU Go at the lowest
level anchored at ``elo.anchor_rating`` (0 by default).

Writes data/go/eval/sgf/*.sgf, metrics/go_eval.json (headline Elo of each
MCTS λ with CIs, the best agent's win rate against each GNU Go level with a
Wilson interval; wall-clock numbers such as simulations/s in ``run``) and
plots/go_eval/elo.csv. One MLflow child run per entrant with its rating.
"""

from __future__ import annotations

import os
import sys

import numpy as np
from tqdm import tqdm

from pglab.config.go_eval_schema import entrant_names
from pglab.go.board import board_from_state, board_to_ascii, make_game, state_from_moves
from pglab.go.elo import bootstrap_elo
from pglab.go.match import wilson_interval
from pglab.go.sgf import write_sgf
from pglab.go.tournament import Setup, mcts_name, run_games, schedule, score_of, sgf_name, stored_games
from pglab.stage import StageContext, run_stage
from pglab.tracking import write_series, write_stage_metrics

STAGE = "go_eval"
OUT = ("data", "go", "eval")
PAPER = {
    "elo": {"rvp": 2890, "rp": 2416, "vp": 2177, "rv": 2077, "v": 1655, "p": 1517, "r": 1457},
    "order": ["rvp", "rp", "vp", "rv", "v", "p", "r"],
    "best_lambda": 0.5, "c_puct": 5.0, "rl_vs_pachi_winrate": 0.85, "rl_vs_sl_winrate": 0.8,
    "source": "Silver et al. 2016, Extended Data Table 7 (single machine, 19x19, 5 s per move)",
}
"""AlphaGo's ablation (r = rollouts, v = value net, p = policy-net priors), λ = 0.5 best, p_rho beat Pachi 85%."""
OURS_TO_PAPER = {0.5: "rvp", 1.0: "rp", 0.0: "vp"}
"""Our MCTS with p_sigma priors at λ = 0.5 / 1 / 0 is AlphaGo's rvp / rp / vp."""


def entrants(p: dict) -> dict[str, dict]:
    out = {name: {"kind": name} for name in p["policies"]}
    for lam in p["lambdas"]:
        out[mcts_name(lam)] = {"kind": "mcts", "lam": float(lam), "prior": "sl"}
    for level in sorted(p["gnugo_levels"]):
        out[f"gnugo_l{level}"] = {"kind": "gnugo", "level": int(level)}
    return out


def needed_checkpoints(p: dict) -> dict[str, str]:
    """Only the models some entrant uses (a missing one is an error naming the file)."""
    use = set(p["policies"]) & {"rollout", "sl", "rl"}
    for lam in p["lambdas"]:
        use |= {"sl"} | ({"value"} if lam < 1 else set()) | ({"rollout"} if lam > 0 else set())
    return {k: v for k, v in p["checkpoints"].items() if k in use}


def final_board(rec) -> list[str]:
    state = state_from_moves(make_game(rec.board_size, rec.komi), rec.moves)
    return board_to_ascii(board_from_state(state, rec.board_size)).splitlines()


def body(ctx: StageContext) -> None:
    p = ctx.section
    names = entrant_names(p)
    checkpoints = needed_checkpoints(p)
    for key, path in checkpoints.items():
        if not (ctx.root / path).is_file():
            raise SystemExit(f"{STAGE}: checkpoint go_eval.checkpoints.{key} = {path} does not exist "
                             "(run its stage first)")
    # The board and komi are the expert data's: every network was trained on them.
    expert = ctx.params["go_expert_data"]
    board_size, komi = expert["board_size"], expert["komi"]
    setup = Setup(entrants=entrants(p), checkpoints={k: str(ctx.root / v) for k, v in checkpoints.items()},
                  board_size=board_size, komi=komi, mcts=dict(p["mcts"]),
                  policy_sampling=p["policy_sampling"], scorer_level=min(p["gnugo_levels"]),
                  rollout_impl=p["rollout_impl"])
    jobs = schedule(names, p["games_per_pair"], ctx.seed, p["skip_pairs"])
    sgf_dir = ctx.root.joinpath(*OUT, "sgf")
    records = stored_games(setup, jobs, sgf_dir)
    todo = [j for j in jobs if j.index not in records]
    workers = p["workers"] or len(os.sched_getaffinity(0))
    print(f"{STAGE}: {len(names)} entrants, {len(jobs)} games ({len(records)} stored), {workers} workers",
          file=sys.stderr)
    with tqdm(total=len(jobs), initial=len(records), desc=STAGE, unit="game", file=sys.stderr) as bar:
        def on_game(i, rec):
            write_sgf(sgf_dir / sgf_name(jobs[i]), rec)
            bar.update(1)
        records.update(run_games(setup, todo, workers, on_game=on_game))

    index = {n: k for k, n in enumerate(names)}
    games = [(index[jobs[i].black], index[jobs[i].white], score_of(records[i], jobs[i].black)) for i in range(len(jobs))]
    anchor_name = f"gnugo_l{min(p['gnugo_levels'])}"
    e = p["elo"]
    fit = bootstrap_elo(games, len(names), anchor=index[anchor_name], anchor_rating=e["anchor_rating"],
                        ridge=e["ridge"], n_boot=e["bootstrap"], seed=ctx.seed)
    elo = {n: {"value": float(fit["elo"][k]), "lo": float(fit["lo"][k]), "hi": float(fit["hi"][k])}
           for n, k in index.items()}

    # Per pair: games and score of the first-named entrant (a pairwise table for the report).
    pairs = {}
    for job in jobs:
        a, b = sorted((job.black, job.white), key=index.get)
        row = pairs.setdefault(f"{a} vs {b}", {"a": a, "b": b, "games": 0, "score_a": 0.0})
        row["games"] += 1
        row["score_a"] += score_of(records[job.index], a)

    players = [n for n in names if not n.startswith("gnugo_")]
    best = max(players, key=lambda n: elo[n]["value"])
    headline = {f"{n}_elo": elo[n] for n in names if n.startswith("mcts_lambda_")}
    for level in sorted(p["gnugo_levels"]):
        g = f"gnugo_l{level}"
        recs = [records[j.index] for j in jobs if {j.black, j.white} == {best, g}]
        score = sum(score_of(r, best) for r in recs)
        lo, hi = wilson_interval(score, len(recs))
        headline[f"best_agent_winrate_vs_gnugo_level{level}"] = {
            "value": score / len(recs) if recs else float("nan"), "lo": lo, "hi": hi, "games": len(recs)}
    headline.update({
        "best_agent": best,
        "elo": elo,
        "ranking": sorted(names, key=lambda n: -elo[n]["value"]),
        "anchor": {"entrant": anchor_name, "rating": e["anchor_rating"]},
        "games": len(jobs), "games_per_pair": p["games_per_pair"], "simulations": p["mcts"]["simulations"],
        "board_size": board_size, "komi": komi,
        "paper": PAPER,
        "ours_to_paper": {mcts_name(lam): OURS_TO_PAPER[lam] for lam in p["lambdas"] if lam in OURS_TO_PAPER},
        "ci": "Elo: Bradley-Terry MLE (ridge %g), 95%% percentile bootstrap over games (%d resamples); "
              "win rates: Wilson 95%% (a draw counts 1/2)" % (e["ridge"], e["bootstrap"]),
    })

    sample = None
    gnugo_games = [j for j in jobs if best in (j.black, j.white) and anchor_name in (j.black, j.white)]
    if gnugo_games:
        j = gnugo_games[0]
        rec = records[j.index]
        sample = {"agent": best, "opponent": anchor_name, "agent_color": "black" if j.black == best else "white",
                  "result": rec.result, "moves": list(rec.moves), "final_board": final_board(rec),
                  "sgf": sgf_name(j)}
    results = {
        "entrants": setup.entrants,
        "pairs": pairs,
        "games": [{"index": j.index, "black": j.black, "white": j.white, "result": records[j.index].result,
                   "moves": len(records[j.index].moves), "end": records[j.index].info.get("end")} for j in jobs],
        "sample_game": sample,
    }

    # Wall-clock numbers (they differ between executions): simulations / s as played, seconds per game.
    sims, secs, cpu, vs_gnugo = {}, {}, {}, {}
    for j in jobs:
        info = records[j.index].info
        for side, name in (("black", j.black), ("white", j.white)):
            if setup.entrants[name]["kind"] == "mcts":
                sims[name] = sims.get(name, 0) + int(info.get(f"{side}_sims", 0))
                secs[name] = secs.get(name, 0.0) + float(info.get(f"{side}_seconds", 0.0))
                cpu[name] = cpu.get(name, 0.0) + float(info.get(f"{side}_cpu_seconds", 0.0))
                if any(setup.entrants[o]["kind"] == "gnugo" for o in (j.black, j.white)):
                    vs_gnugo.setdefault(name, []).append(float(info.get("seconds", 0.0)))
    run_extra = {
        "simulations_per_second": {n: sims[n] / secs[n] for n in sims if secs[n] > 0},
        # per CPU second of the searching process: what one idle core would do (the machine may be shared)
        "simulations_per_cpu_second": {n: sims[n] / cpu[n] for n in sims if cpu[n] > 0},
        "mcts_batch_size": p["mcts"]["batch_size"],
        "mcts_game_seconds_vs_gnugo": {n: float(np.mean(v)) for n, v in vs_gnugo.items()},
        "mean_game_seconds": float(np.mean([records[j.index].info.get("seconds", 0.0) for j in jobs])),
        "games_played_now": len(todo), "workers": workers,
    }

    rows = [{"entrant": n, "kind": setup.entrants[n]["kind"], "lam": setup.entrants[n].get("lam", ""),
             "elo": elo[n]["value"], "lo": elo[n]["lo"], "hi": elo[n]["hi"]} for n in names]
    write_series(ctx.root, STAGE, "elo", rows)
    for n in names:
        run = ctx.tracker.child(n, tags={"entrant": n, "kind": setup.entrants[n]["kind"]},
                                params={f"entrant.{k}": v for k, v in setup.entrants[n].items()})
        run.log_metrics({"go/elo": elo[n]["value"], "go/elo_lo": elo[n]["lo"], "go/elo_hi": elo[n]["hi"]})
        ctx.tracker.end_child(run)
    ctx.tracker.parent.log_metrics({f"go/{k}": v["value"] for k, v in headline.items()
                                    if isinstance(v, dict) and "value" in v})
    write_stage_metrics(ctx.root, STAGE, headline, results, ctx.run_info(**run_extra))


if __name__ == "__main__":
    sys.exit(run_stage(STAGE, body, description=__doc__))
