"""DVC stage ``go_value``: AlphaGo's value network v_theta and why it needs one position per game (SPEC 8, phase 3).

Reads ``go_value`` from params.yaml, p_sigma (data/go/sl/sl_policy.pt) and p_rho
(data/go/rl/rl_policy.pt). Generates (``pglab.go.value_data``):

* one_per_game: ``games`` self-play games of the AlphaGo scheme (p_sigma before
  move U ~ unif{1..u_max}, a uniform random move at U, p_rho after), keeping
  only s_{U+1} and z for its player to move;
* all_positions: every position of as few games of the same scheme as give
  the same number of positions.

Both are split train/test by game and fit by a ValueNet of the same config and
training schedule (``pglab.go.train_value``); train/test MSE per epoch go to
one MLflow child run per dataset. The gap test - train is the result
(AlphaGo: 0.19 / 0.37 on all KGS positions vs 0.226 / 0.234 on one per game).
95% CIs of the final MSEs are clustered by game (positions of one game are
not independent).

The one-per-game net is data/go/value/value_net.pt (v in [-1, 1] = expected
outcome for the player to move; the input planes are p_sigma's); the other is
data/go/value/value_net_all_positions.pt. The generated sets are kept in
data/go/value/datasets.npz, so a run killed during training skips the games.

Writes data/go/value/*, metrics/go_value.json, plots/go_value/mse.csv.
"""

from __future__ import annotations

import hashlib
import io
import sys
import time

import numpy as np
import torch
from tqdm import tqdm

from pglab.go.checkpoint import load_checkpoint, load_model, save_checkpoint
from pglab.go.networks import ValueNet
from pglab.go.train_value import ValueConfig, fit_value
from pglab.go.value_data import ValueSet, all_positions, one_per_game
from pglab.io import atomic_write_bytes
from pglab.stage import StageContext, run_stage
from pglab.tracking import write_series, write_stage_metrics

STAGE = "go_value"
SL = ("data", "go", "sl", "sl_policy.pt")
RL = ("data", "go", "rl", "rl_policy.pt")
OUT = ("data", "go", "value")
DATASETS = ("one_per_game", "all_positions")
PAPER = {"one_per_game": {"train_mse": 0.226, "test_mse": 0.234},
         "all_positions": {"train_mse": 0.19, "test_mse": 0.37},
         "positions": 30_000_000, "source": "Silver et al. 2016 (19x19; all positions = KGS games)"}
"""AlphaGo's phase-3 anchors: MSE train/test 0.19/0.37 on all positions of KGS games vs 0.226/0.234 on one per game."""
PERSPECTIVE = "player to move"


def clustered_mse(net: torch.nn.Module, s: ValueSet) -> dict:
    """MSE with a 95% CI from the game-clustered standard error (sum of squared errors per game)."""
    with torch.inference_mode():
        v = torch.cat([net(torch.from_numpy(s.planes[i:i + 1024]).float()) for i in range(0, len(s), 1024)])
    err = (torch.from_numpy(s.z) - v).numpy().astype(np.float64) ** 2
    m = float(err.mean())
    games, inv = np.unique(s.game, return_inverse=True)
    g = len(games)
    sums = np.bincount(inv, weights=err)
    sizes = np.bincount(inv).astype(np.float64)
    se = float(np.sqrt(g / max(1, g - 1) * np.sum((sums - m * sizes) ** 2)) / len(err)) if g > 1 else float("nan")
    return {"value": m, "lo": m - 1.96 * se, "hi": m + 1.96 * se, "se": se, "positions": len(err), "games": g}


def weights_sha256(path) -> str:
    """A digest of a checkpoint's config and weights (not of the file's bytes, which torch.save does not fix)."""
    payload = load_checkpoint(path)
    h = hashlib.sha256(repr(sorted(payload["config"].items())).encode())
    for name, tensor in sorted(payload["state_dict"].items()):
        h.update(name.encode())
        h.update(tensor.contiguous().numpy().tobytes())
    return h.hexdigest()


def dataset_key(ctx: StageContext, sl_path, rl_path) -> str:
    h = hashlib.sha256()
    h.update(ctx.tracker.tags["pglab.params_hash"].encode())
    for path in (sl_path, rl_path):
        h.update(weights_sha256(path).encode())
    return h.hexdigest()


def save_sets(path, key: str, sets: dict[str, ValueSet]) -> None:
    buf = io.BytesIO()
    arrays = {"key": np.array(key)}
    for name, s in sets.items():
        arrays.update({f"{name}.planes": s.planes, f"{name}.z": s.z, f"{name}.game": s.game, f"{name}.ply": s.ply,
                       f"{name}.meta": np.array([s.dropped, s.games_played, s.info.get("games_used", -1)])})
    np.savez_compressed(buf, **arrays)
    atomic_write_bytes(path, buf.getvalue())


def load_sets(path, key: str) -> dict[str, ValueSet] | None:
    if not path.is_file():
        return None
    try:
        data = np.load(path)
        if str(data["key"]) != key:
            return None
        out = {}
        for name in DATASETS:
            dropped, played, used = (int(x) for x in data[f"{name}.meta"])
            out[name] = ValueSet(data[f"{name}.planes"], data[f"{name}.z"], data[f"{name}.game"], data[f"{name}.ply"],
                                 dropped=dropped, games_played=played,
                                 info={} if used < 0 else {"games_used": used})
        return out
    except (OSError, KeyError, ValueError) as err:
        print(f"{STAGE}: ignoring unreadable {path}: {err}", file=sys.stderr)
        return None


def body(ctx: StageContext) -> None:
    p = ctx.section
    sl_path, rl_path = ctx.root.joinpath(*SL), ctx.root.joinpath(*RL)
    sigma, rho = load_model(sl_path, "policy"), load_model(rl_path, "policy")
    board_size = sigma.config["board_size"]
    if rho.config != sigma.config:
        raise ValueError(f"{rl_path} and {sl_path} have different architectures: re-run go_rl")
    komi = ctx.params["go_expert_data"]["komi"]
    out = ctx.root.joinpath(*OUT)
    sets_path = out / "datasets.npz"
    key = dataset_key(ctx, sl_path, rl_path)

    started = time.perf_counter()
    sets = load_sets(sets_path, key)
    resumed = sets is not None
    if sets is None:
        print(f"{STAGE}: {p['games']} games, one position each", file=sys.stderr)
        one = one_per_game(rho, sigma, p["games"], board_size, komi, p["u_max"], ctx.seed, batch=p["batch"])
        print(f"{STAGE}: all positions of as few games as give {len(one)} positions", file=sys.stderr)
        allp = all_positions(rho, sigma, len(one), board_size, komi, p["u_max"], ctx.seed + 1_000_003,
                             batch=max(2, min(p["batch"], 16)))
        sets = {"one_per_game": one, "all_positions": allp}
        save_sets(sets_path, key, sets)
    generation_seconds = time.perf_counter() - started

    cfg = ValueConfig(**p["train"], seed=ctx.seed)
    summary, rows, nets = {}, [], {}
    for name in DATASETS:
        s = sets[name]
        train, test = s.split_by_game(p["test_fraction"], ctx.seed)
        torch.manual_seed(ctx.seed)
        net = ValueNet(board_size=board_size, in_planes=s.planes.shape[1], **p["net"])
        run = ctx.tracker.child(name, tags={"dataset": name, "kind": "v_theta"},
                                params={f"train.{k}": v for k, v in vars(cfg).items()})
        history = []
        for rec in tqdm(fit_value(net, train.planes, train.z, test.planes, test.z, cfg), total=cfg.epochs,
                        desc=f"{STAGE} {name}", unit="epoch", file=sys.stderr):
            history.append(rec)
            run.log_metrics({"go/value_mse_train": rec["train_mse"], "go/value_mse_test": rec["test_mse"]},
                            step=rec["epoch"])
            rows.append({"dataset": name, "epoch": rec["epoch"], "train_mse": rec["train_mse"],
                         "test_mse": rec["test_mse"], "seconds": rec["seconds"]})
        net.eval()
        mse_train, mse_test = clustered_mse(net, train), clustered_mse(net, test)
        games = int(len(np.unique(s.game)))
        summary[name] = {"mse_train": mse_train, "mse_test": mse_test, "gap": mse_test["value"] - mse_train["value"],
                         "positions": len(s), "positions_train": len(train), "positions_test": len(test),
                         "games": games, "games_played": s.games_played, "games_dropped": s.dropped,
                         "mean_z": float(s.z.mean()), "history": [{k: v for k, v in r.items() if k != "seconds"}
                                                                  for r in history]}
        fname = "value_net.pt" if name == "one_per_game" else "value_net_all_positions.pt"
        path = save_checkpoint(out / fname, net, meta={
            "stage": STAGE, "seed": ctx.seed, "dataset": name, "perspective": PERSPECTIVE,
            "output": "tanh in [-1, 1]: expected outcome z for the player to move in the position",
            "features": "pglab.go.features.encode_batch(bins=4): the same planes as p_sigma", "komi": komi,
            "mse_train": mse_train["value"], "mse_test": mse_test["value"]})
        run.log_artifact(path, "checkpoint")
        ctx.tracker.end_child(run)
        nets[name] = net

    one, allp = summary["one_per_game"], summary["all_positions"]
    headline = {
        "value_mse_train_one_per_game": one["mse_train"]["value"],
        "value_mse_test_one_per_game": one["mse_test"]["value"],
        "value_mse_train_all_positions": allp["mse_train"]["value"],
        "value_mse_test_all_positions": allp["mse_test"]["value"],
        "value_mse_ci": {name: {"train": [summary[name]["mse_train"]["lo"], summary[name]["mse_train"]["hi"]],
                                "test": [summary[name]["mse_test"]["lo"], summary[name]["mse_test"]["hi"]]}
                         for name in DATASETS},
        "gap_one_per_game": one["gap"], "gap_all_positions": allp["gap"],
        "positions": one["positions"], "games_one_per_game": one["games"], "games_all_positions": allp["games"],
        "board_size": board_size, "komi": komi, "perspective": PERSPECTIVE,
        "checkpoint": "/".join(OUT) + "/value_net.pt",
        "paper": PAPER,
        "ci": "95% intervals: MSE +- 1.96 standard errors clustered by game",
    }
    write_series(ctx.root, STAGE, "mse", rows)
    ctx.tracker.parent.log_metrics({f"go/{k}": v for k, v in headline.items() if isinstance(v, float)})
    write_stage_metrics(ctx.root, STAGE, headline, {"datasets": summary},
                        ctx.run_info(cpu_time_s=round(time.process_time(), 3),
                                     datasets_resumed=resumed, generation_seconds=round(generation_seconds, 3),
                                     games_per_second=None if resumed else round(
                                         (one["games_played"] + allp["games_played"]) / generation_seconds, 3)))


if __name__ == "__main__":
    sys.exit(run_stage(STAGE, body, description=__doc__))
