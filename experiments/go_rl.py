"""DVC stage ``go_rl``: AlphaGo's RL policy network p_rho by self-play REINFORCE (SPEC section 8, phase 2).

Reads ``go_rl`` from params.yaml and p_sigma from data/go/sl/sl_policy.pt
(board size from the checkpoint, komi from ``go_expert_data``). p_rho starts
at sigma; each iteration plays ``games`` games at once through TorchRL
(``env.rollout`` of the batched ``GoSelfPlayEnv``; see ``pglab.go.selfplay``
for why not a Collector) against an opponent drawn uniformly from the pool of
snapshots (one added every ``snapshot_every`` iterations) and takes one
``ReinforceLoss`` step with the terminal z = ±1 (``pglab.go.rl``). The win
rate of p_rho vs p_sigma on fresh games (Wilson 95% CIs) is measured every
``eval_every`` iterations and, for the headline, on ``final_eval_games``
games at the end. Metrics go to MLflow per iteration.

After every iteration the whole training state (rho, optimizer, pool,
iteration, history) is written atomically to data/go/rl/train_state.pt, so a
killed run resumes where it stopped; every iteration's randomness is seeded
by (seed, iteration), so the resumed run ends with the same metrics. The
state is only resumed if the params and p_sigma's file are the same.

Writes data/go/rl/{rl_policy.pt, train_state.pt}, metrics/go_rl.json,
plots/go_rl/{winrate.csv, training.csv}.
"""

from __future__ import annotations

import hashlib
import io
import sys
import time

import torch
from tqdm import tqdm

from pglab.go.checkpoint import load_checkpoint, load_model, save_checkpoint
from pglab.go.rl import ReinforceTrainer, RLConfig
from pglab.io import atomic_write_bytes
from pglab.stage import StageContext, run_stage
from pglab.tracking import write_series, write_stage_metrics

STAGE = "go_rl"
SL = ("data", "go", "sl", "sl_policy.pt")
OUT = ("data", "go", "rl")
PAPER = {"rl_vs_sl_winrate": 0.80, "rl_vs_pachi_winrate": 0.85, "iterations": 10000, "games_per_iteration": 128,
         "snapshot_every": 500, "source": "Silver et al. 2016 (19x19; 50 GPUs for one day)"}
"""AlphaGo's phase-2 anchors: p_rho won 80% of its games against p_sigma (and 85% vs Pachi, no search)."""


def file_sha(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def save_state(path, trainer: ReinforceTrainer, key: dict) -> None:
    buf = io.BytesIO()
    torch.save({"key": key, "trainer": trainer.state_dict()}, buf)
    atomic_write_bytes(path, buf.getvalue())


def try_resume(path, trainer: ReinforceTrainer, key: dict) -> bool:
    """Load a saved state made with the same params and p_sigma; False (start afresh) otherwise."""
    if not path.is_file():
        return False
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # a damaged file: start again rather than fail
        print(f"{STAGE}: ignoring unreadable {path}: {err}", file=sys.stderr)
        return False
    if state.get("key") != key:
        print(f"{STAGE}: {path} is from other params or another p_sigma; starting afresh", file=sys.stderr)
        return False
    trainer.load_state_dict(state["trainer"])
    return True


def iteration_metrics(rec: dict) -> dict:
    return {"go/train_winrate": rec["train_winrate"], "go/loss": rec["loss"], "go/pool_size": rec["pool_size"],
            "go/mean_length": rec["mean_length"], "go/opponent_iteration": rec["opponent"]}


def eval_metrics(rec: dict) -> dict:
    return {"go/winrate_vs_sl": rec["winrate"], "go/winrate_vs_sl_ci_low": rec["ci_low"],
            "go/winrate_vs_sl_ci_high": rec["ci_high"]}


def body(ctx: StageContext) -> None:
    p = ctx.section
    sl_path = ctx.root.joinpath(*SL)
    sigma = load_model(sl_path, "policy")
    board_size = sigma.config["board_size"]
    expert = ctx.params["go_expert_data"]
    if expert["board_size"] != board_size:
        raise ValueError(f"{sl_path} is a {board_size}x{board_size} net but go_expert_data.board_size is "
                         f"{expert['board_size']}: re-run go_sl")
    komi = expert["komi"]
    cfg = RLConfig(**{k: v for k, v in p.items() if k != "final_eval_games"}, seed=ctx.seed)
    trainer = ReinforceTrainer(sigma, cfg, board_size, komi)

    out = ctx.root.joinpath(*OUT)
    state_path = out / "train_state.pt"
    key = {"params_hash": ctx.tracker.tags["pglab.params_hash"], "sl_sha256": file_sha(sl_path)}
    resumed = try_resume(state_path, trainer, key)
    start_iteration = trainer.iteration
    run = ctx.tracker.parent
    # a resumed run re-logs the curves of the iterations done before the kill
    for rec in trainer.history:
        run.log_metrics(iteration_metrics(rec), step=rec["iteration"])
    for rec in trainer.evals:
        run.log_metrics(eval_metrics(rec), step=rec["iteration"])

    started, started_cpu = time.perf_counter(), time.process_time()
    games_played = 0
    if trainer.due_for_evaluation():
        run.log_metrics(eval_metrics(trainer.evaluate()), step=trainer.iteration)
        games_played += cfg.eval_games
    with tqdm(total=cfg.iterations, initial=trainer.iteration, desc=STAGE, unit="it", file=sys.stderr) as bar:
        while not trainer.done():
            rec = trainer.step()
            games_played += cfg.games
            run.log_metrics(iteration_metrics(rec), step=rec["iteration"])
            if trainer.due_for_evaluation():
                ev = trainer.evaluate()
                games_played += cfg.eval_games
                run.log_metrics(eval_metrics(ev), step=ev["iteration"])
                bar.set_postfix_str(f"vs sl {ev['winrate']:.2f}")
            save_state(state_path, trainer, key)
            bar.update(1)
    final = trainer.final_evaluation(p["final_eval_games"])
    games_played += p["final_eval_games"]
    seconds, cpu_seconds = time.perf_counter() - started, time.process_time() - started_cpu

    meta = {"stage": STAGE, "seed": ctx.seed, "iterations": trainer.iteration, "initialised_from": "/".join(SL),
            "komi": komi, "features": "pglab.go.features.encode_batch(bins=4): the same planes as p_sigma",
            "winrate_vs_sl": final["winrate"]}
    path = save_checkpoint(out / "rl_policy.pt", trainer.rho, meta=meta)
    load_checkpoint(path, "policy")  # what go_eval will load
    run.log_artifact(path, "checkpoint")

    headline = {
        "rl_vs_sl_winrate": final["winrate"], "rl_vs_sl_ci_low": final["ci_low"], "rl_vs_sl_ci_high": final["ci_high"],
        "rl_vs_sl_games": final["games"],
        "entropy_rho": final["entropy_rho"], "entropy_sigma": final["entropy_sigma"],
        "initial_vs_sl_winrate": trainer.evals[0]["winrate"] if trainer.evals and trainer.evals[0]["iteration"] == 0
        else None,
        "iterations": trainer.iteration, "games_per_iteration": cfg.games,
        "training_games": trainer.iteration * cfg.games, "pool_size": len(trainer.pool),
        "snapshot_every": cfg.snapshot_every, "board_size": board_size, "komi": komi,
        "paper": PAPER,
        "ci": "Wilson 95% score intervals (a draw counts 1/2); colors split evenly; both players sample",
    }
    results = {"history": trainer.history, "evaluations": trainer.evals, "final": final,
               "pool_iterations": list(trainer.pool.iterations)}
    write_series(ctx.root, STAGE, "winrate", [{k: e[k] for k in ("iteration", "winrate", "ci_low", "ci_high", "games")}
                                              for e in trainer.evals])
    write_series(ctx.root, STAGE, "training", trainer.history)
    run.log_metrics({"go/rl_vs_sl_winrate": final["winrate"], "go/rl_vs_sl_ci_low": final["ci_low"],
                     "go/rl_vs_sl_ci_high": final["ci_high"]}, step=trainer.iteration)
    # Wall-clock numbers differ between executions of the same params: they go in ``run``.
    write_stage_metrics(ctx.root, STAGE, headline, results,
                        ctx.run_info(cpu_time_s=round(time.process_time(), 3),
                                     resumed=resumed, resumed_at_iteration=start_iteration if resumed else None,
                                     selfplay_games=games_played, selfplay_seconds=round(seconds, 3),
                                     selfplay_games_per_second=round(games_played / seconds, 3),
                                     selfplay_games_per_cpu_second=round(games_played / cpu_seconds, 3)))


if __name__ == "__main__":
    sys.exit(run_stage(STAGE, body, description=__doc__))
