"""DVC stage ``go_eval``: AlphaGo's MCTS variants in a tournament with the policies and GNU Go (lecture §9.5.2).

Reads ``go_eval`` from params.yaml and the checkpoints of go_sl (p_sigma), go_rollout (p_pi), go_rl (p_rho)
and go_value (v_theta). Entrants: the policies without search (uniform random, p_pi, p_sigma, p_rho, each
sampling its moves), PUCT MCTS with p_sigma priors and leaf value (1 - λ) v_theta + λ z for each λ in
``lambdas`` (a fixed ``mcts.simulations`` per move), and GNU Go at ``gnugo_levels`` through GTP. A round
robin of ``games_per_pair`` games per pair plus ``featured`` games for the pairs the headline claims rest on,
one unit of work per game (``pglab.go.play.tournament``), kept in data/go/eval/units/ so a rerun after a kill
plays only the games that were in flight. Elo and win rates: ``pglab.go.play.tournament_reduce``.

Writes data/go/eval/sgf/*.sgf, results/go_eval.json (win rates with Wilson 95% CIs, the search's gain over
p_σ with Newcombe's, the λ table beside AlphaGo's ablation, Elo with bootstrap CIs; wall-clock numbers in
``run``) and plots/go_eval/elo.csv. One MLflow child run per entrant with its rating.
"""

from __future__ import annotations

import sys

from pglab.go.play.tournament import (
    check_checkpoints,
    entrant_names,
    plan_games,
    schedule_from_params,
    setup_from_params,
    sgf_name,
    unit_key,
)
from pglab.go.play.tournament_reduce import elo_rows, entrant_metrics, headline_metrics, timing, tournament_metrics
from pglab.go.rules.sgf import remove_other_sgfs, write_sgf
from pglab.stage import StageContext, run_stage
from pglab.tracking import write_series, write_stage_metrics

STAGE = "go_eval"
OUT = ("data", "go", "eval")


def body(ctx: StageContext) -> None:
    section = ctx.section
    check_checkpoints(section, ctx.root)
    # The board and komi are the expert data's: every network was trained on them.
    expert = ctx.params["go_expert_data"]
    setup = setup_from_params(section, expert["board_size"], expert["komi"], ctx.root)
    names = entrant_names(section)
    jobs = schedule_from_params(section, ctx.seed)
    out_dir = ctx.root.joinpath(*OUT)
    ctx.data_dir = out_dir  # the unit store lives in the stage's persistent DVC output
    print(f"{STAGE}: {len(names)} entrants, {len(jobs)} games", file=sys.stderr)

    def write_game(unit, record, resumed: bool) -> None:
        # resumed games too: the SGFs are outputs, complete whatever the store held
        write_sgf(out_dir / "sgf" / sgf_name(jobs[unit.meta["index"]]), record)

    results_by_key = ctx.run_units(plan_games(setup, jobs), on_result=write_game, what="game")
    records = {job.index: results_by_key[unit_key(job)] for job in jobs}
    remove_other_sgfs(out_dir / "sgf", (sgf_name(job) for job in jobs))  # an earlier schedule's games
    headline, results, elo = tournament_metrics(section, setup, names, jobs, records, ctx.seed)

    write_series(ctx.root, STAGE, "elo", elo_rows(names, setup, elo))
    for name in names:
        entrant = setup.entrants[name]
        tags = {"entrant": name, "kind": entrant["kind"]}
        params = {f"entrant.{key}": value for key, value in entrant.items()}
        ctx.tracker.log_child(name, tags, params, entrant_metrics(elo, name))
    ctx.tracker.parent.log_metrics(headline_metrics(headline))
    run_extra = {
        **timing(setup, jobs, records),
        "mcts_batch_size": section["mcts"]["batch_size"],
        "games_played_now": ctx.units_summary.computed,
    }
    write_stage_metrics(ctx.root, STAGE, headline, results, ctx.run_info(**run_extra))


if __name__ == "__main__":
    sys.exit(run_stage(STAGE, body, description=__doc__))
