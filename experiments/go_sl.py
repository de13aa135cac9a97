"""DVC stage ``go_sl``: AlphaGo's SL policy network p_sigma, measured beside p_pi (Silver et al. 2016, phase 1).

Reads ``go_sl`` from params.yaml, the train/test tables of go_expert_data (split by game) and p_pi from
data/go/rollout/rollout_policy.pt (checked before any training). Trains p_sigma (``pglab.go.training.sl.fit_sl``,
8-fold symmetry augmentation) as the MLflow child run ``sl``, registered as ``go_sl_policy``, then measures both
policies with ``pglab.go.play.measure.phase1_metrics``: test accuracy (p_sigma's with a game-clustered 95% CI),
microseconds per move at batch 1 and win rates against GNU Go without search (Wilson 95% CIs); the glue is
``pglab.go.training.phase1_stages``. Writes data/go/sl/{sl_policy.pt, games_vs_gnugo/*.sgf}, results/go_sl.json
and plots/go_sl/accuracy.csv. A killed run starts again (every file is replaced atomically).
"""

from __future__ import annotations

import os
import sys

# Idle OpenMP threads sleep instead of spinning (spinning ones ran p_sigma's training ~6x slower on a loaded
# machine); read once, when torch loads its OpenMP runtime, so before the imports below. It changes no weight.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import torch

from pglab.go.models.checkpoint import save_checkpoint
from pglab.go.models.networks import PolicyNet
from pglab.go.play.measure import phase1_metrics
from pglab.go.rules.sgf import remove_other_sgfs, write_sgf
from pglab.go.training.phase1_stages import TIMING, TRAIN_THREADS, accuracy_rows, fit_logged, load_rollout, sl_documents
from pglab.go.training.positions import load_table
from pglab.go.training.sl import SLConfig, fit_sl
from pglab.stage import StageContext, run_stage
from pglab.tracking import write_series, write_stage_metrics

STAGE = "go_sl"
EXPERT = ("data", "go", "expert")
OUT = ("data", "go", "sl")


def body(ctx: StageContext) -> None:
    section = ctx.section
    expert = ctx.root.joinpath(*EXPERT)
    train, test = load_table(expert / "train.npz"), load_table(expert / "test.npz")
    rollout, rollout_meta = load_rollout(ctx.root, STAGE, test.board_size)
    x_train, x_test = train.features(), test.features()

    sl_cfg = SLConfig(**section["sl"], seed=ctx.seed)
    torch.manual_seed(ctx.seed)
    shape = {key: getattr(sl_cfg, key) for key in ("filters", "layers", "first_kernel")}
    sl_net = PolicyNet(board_size=train.board_size, in_planes=x_train.shape[1], **shape)
    params = {f"sl.{key}": value for key, value in vars(sl_cfg).items()}
    run = ctx.tracker.child("sl", tags={"policy": "sl", "kind": "p_sigma"}, params=params)
    torch.set_num_threads(TRAIN_THREADS)  # the driver is the stage's only process while p_sigma trains
    try:
        fit = fit_sl(sl_net, x_train, train.moves, x_test, test.moves, sl_cfg)
        sl_hist = fit_logged(run, fit, sl_cfg.epochs, f"{STAGE} sl")
    finally:
        torch.set_num_threads(1)  # the batch-1 timings and the games: one thread, like every worker
    meta = {"stage": STAGE, "seed": ctx.seed, "epochs_run": len(sl_hist)}
    path = save_checkpoint(ctx.root.joinpath(*OUT, "sl_policy.pt"), sl_net, meta=meta)
    run.log_artifact(path, "checkpoint")
    example = x_test[:2].astype("float32")  # two test positions: the registered model's input example
    ctx.tracker.register_network(run, sl_net, example, "go_sl_policy", checkpoint=path)
    ctx.tracker.end_child(run)
    sl_net.eval()

    evaluation = section["evaluation"]
    games, level = evaluation["games"], evaluation["level"]
    print(f"{STAGE}: timing and {2 * games} games against GNU Go level {level}", file=sys.stderr)
    phase1, records = phase1_metrics(
        sl_net,
        rollout,
        test,
        n_games=games,
        level=level,
        seed=ctx.seed,
        timing_states=evaluation["timing_states"],
        compiled=evaluation.get("compiled_rollout", True),
    )
    games_dir = ctx.root.joinpath(*OUT, "games_vs_gnugo")
    written = [
        write_sgf(games_dir / f"{name}_{game_index:03d}.sgf", rec)
        for name, recs in records.items()
        for game_index, rec in enumerate(recs)
    ]
    remove_other_sgfs(games_dir, written)  # an earlier run's games beyond this one's count

    headline, results = sl_documents(phase1, records, sl_net, x_test, sl_hist, rollout_meta, train, test, evaluation)
    write_series(ctx.root, STAGE, "accuracy", accuracy_rows("sl", sl_hist))
    ctx.tracker.parent.log_metrics({f"go/{key}": value for key, value in phase1.items()})
    timings = {key: phase1[key] for key in TIMING if key in phase1}
    stopped = len(sl_hist) < sl_cfg.epochs  # max_seconds, a safety cap the profiles never reach
    run_info = ctx.run_info(**timings, sl_train_seconds=sl_hist[-1]["seconds"], sl_stopped_by_max_seconds=stopped)
    write_stage_metrics(ctx.root, STAGE, headline, results, run_info)


if __name__ == "__main__":
    sys.exit(run_stage(STAGE, body, description=__doc__))
