"""DVC stage ``learning``: what the estimators do when they learn (SPEC §6, lecture §9.1-9.4).

Reads ``learning`` from params.yaml; writes metrics/learning.json,
plots/learning/{curves,sutton_barto,aliased,pennies,pendulum}.csv and
data/learning/units.json (every unit's full result, trajectories included).  Units of
work (:mod:`pglab.learning.units`): learning curves per (env, estimator), the
Sutton & Barto Figs. 13.1/13.2 batch, the aliased grid world, matching
pennies, one InvertedPendulum run per (method, seed).  Each finished unit is
checkpointed in data/learning/checkpoints/<unit>.json (keyed by the params
hash), so a re-run after a kill resumes with the unfinished units; the
checkpoints are removed once all outputs are written.  MLflow: one child run
per (experiment, estimator/method, aggregate or seed) with the same metric
names (``learning/J``, ``learning/final_J``, ...) across methods.
"""

from __future__ import annotations

import shutil
import sys

import numpy as np
from tqdm import tqdm

from pglab.config import params_hash
from pglab.io import read_json, write_json
from pglab.learning import units
from pglab.learning.stats import iqm_stratified_bootstrap, mean_ci
from pglab.stage import StageContext, run_stage
from pglab.tracking import write_series, write_stage_metrics

STAGE = "learning"


class Checkpoints:
    """Finished units as JSON files; a file written under other params is ignored."""

    def __init__(self, ctx: StageContext):
        self.dir = ctx.root / "data" / STAGE / "checkpoints"
        self.key = params_hash({"seed": ctx.seed, STAGE: ctx.section})
        self.resumed = 0

    def run(self, name: str, fn):
        path = self.dir / f"{name.replace('/', '__')}.json"
        if path.exists():
            saved = read_json(path)
            if saved.get("key") == self.key:
                self.resumed += 1
                return saved["result"]
        result = fn()
        write_json(path, {"key": self.key, "result": result})
        return read_json(path)["result"]  # the same JSON round trip as a resumed unit

    def clear(self) -> None:
        shutil.rmtree(self.dir, ignore_errors=True)


def _child(ctx, name, tags, params, metrics, curve=None):
    run = ctx.tracker.child(name, tags=tags, params={**params, "seed": ctx.seed})
    run.log_metrics(metrics)
    for step, values in curve or []:
        run.log_metrics(values, step=int(step))
    ctx.tracker.end_child(run)


def _ci_metrics(prefix: str, iv: dict) -> dict:
    return {prefix: iv["value"], f"{prefix}_lo": iv["lo"], f"{prefix}_hi": iv["hi"]}


def body(ctx: StageContext) -> None:
    p = ctx.section
    ck = Checkpoints(ctx)
    seed = ctx.seed
    c = p["curves"]
    jobs = [(env, spec, est) for env, spec in c["envs"].items() for est in c["estimators"]]
    curves, optima = [], {}
    for env, spec in c["envs"].items():
        optima[env] = ck.run(f"optimum/{env}", lambda: units.optimum_unit(env, spec))
    for env, spec, est in tqdm(jobs, desc=f"{STAGE}/curves", unit="curve", file=sys.stderr):
        res = ck.run(f"curves/{env}/{est}", lambda: units.curve_unit(env, spec, est, c, seed))
        curves.append(res)
        _child(ctx, f"curves/{env}/{est}", {"experiment": "curves", "env": env, "estimator": est, "seeds": "aggregate"},
               {"alpha": res["alpha"], "episodes_per_update": c["episodes"], "updates": c["updates"], "seeds": c["seeds"]},
               {**_ci_metrics("learning/final_J", res["final"]), "learning/J_star": optima[env]["J_star_loglinear"]},
               [(e, {"learning/J": m, "learning/J_iqm": q}) for e, m, q in zip(res["episodes"], res["J_mean"], res["J_iqm"])])
    aggregate = {}
    for est in c["estimators"]:
        scores = {}
        for r in curves:
            if r["estimator"] == est:
                lo, hi = r["J_start"], optima[r["env"]]["J_star_loglinear"]
                scores[r["env"]] = (np.array(r["J_final"]) - lo) / (hi - lo)
        aggregate[est] = iqm_stratified_bootstrap(scores, c["bootstrap"], seed)

    sb = ck.run("sutton_barto", lambda: units.sutton_barto_unit(p["sutton_barto"], seed))
    for cfg in sb["configs"]:
        _child(ctx, f"sutton_barto/{cfg['figure']}/{cfg['label']}",
               {"experiment": "sutton_barto", "figure": cfg["figure"], "estimator": "sb_reinforce", "seeds": "aggregate"},
               {"alpha": cfg["alpha"], "alpha_w": cfg["alpha_w"], "runs": sb["runs"]},
               {**_ci_metrics("learning/final_return", cfg["final_return"]),
                **_ci_metrics("learning/final_J", cfg["final_value"])},
               [(i + 1, {"learning/return": v}) for i, v in enumerate(cfg["return_mean"]) if i % 10 == 9])

    al = ck.run("aliased", lambda: units.aliased_unit(p["aliased"], seed))
    for name in ("best_deterministic", "q_learning_epsilon_greedy", "q_learning_greedy", "softmax", "uniform"):
        sr = al[name]["success_rate"]
        iv = sr if isinstance(sr, dict) else {"value": sr, "lo": sr, "hi": sr}
        _child(ctx, f"aliased/{name}", {"experiment": "aliased", "method": name, "seeds": "aggregate"},
               {"horizon": al["horizon"]}, _ci_metrics("learning/success_rate", iv))

    pn = ck.run("pennies", lambda: units.pennies_unit(p["pennies"], seed))
    for mode in ("exact", "sampled"):
        m = pn[mode]
        last = m["last_dist"] if isinstance(m["last_dist"], dict) else {"value": m["last_dist"]} | {"lo": m["last_dist"], "hi": m["last_dist"]}
        avg = m["average_dist"] if isinstance(m["average_dist"], dict) else {"value": m["average_dist"]} | {"lo": m["average_dist"], "hi": m["average_dist"]}
        _child(ctx, f"pennies/{mode}", {"experiment": "pennies", "method": f"simultaneous_pg_{mode}", "seeds": "aggregate"},
               {"eta": p["pennies"]["eta"], "iterations": p["pennies"]["iterations"]},
               {**_ci_metrics("learning/last_dist_to_nash", last), **_ci_metrics("learning/average_dist_to_nash", avg)})

    pp = p["pendulum"]
    pend = []
    for method in pp["methods"]:
        for k in range(pp["seeds"]):
            res = ck.run(f"pendulum/{method}/s{seed + k}", lambda: units.pendulum_unit(method, seed + k, pp))
            pend.append(res)
            _child(ctx, f"pendulum/{method}/s{seed + k}", {"experiment": "pendulum", "method": method, "seeds": str(seed + k)},
                   {"sigma": pp["sigma"], "lr": pp["lr"], "episodes": pp["episodes"], "max_env_steps": pp["max_env_steps"]},
                   {"learning/final_return": res["final_return"]},
                   [(s, {"learning/return": r}) for s, r in zip(res["env_steps"], res["returns"])])
    pend_final = {m: mean_ci([r["final_return"] for r in pend if r["method"] == m]) for m in pp["methods"]}

    sc = {r["estimator"]: r["final"] for r in curves if r["env"] == "short_corridor"}
    headline = {
        "short_corridor_final_value": sc,
        "short_corridor_optimum": units.SHORT_CORRIDOR_OPTIMUM,
        "short_corridor_optimum_at_horizon": optima.get("short_corridor", {}).get("J_star_loglinear"),
        "sutton_barto_final_value": {cfg["label"]: cfg["final_value"] for cfg in sb["configs"]},
        "aliased_stochastic_success_rate": al["softmax"]["success_rate"],
        "aliased_best_deterministic_success_rate": al["best_deterministic"]["success_rate"],
        "aliased_q_learning_success_rate": al["q_learning_epsilon_greedy"]["success_rate"],
        "aliased_horizon": al["horizon"],
        "pennies_last_iterate_dist_to_nash": pn["exact"]["last_dist"],
        "pennies_average_dist_to_nash": pn["exact"]["average_dist"],
        "pennies_sampled_last_iterate_dist_to_nash": pn["sampled"]["last_dist"],
        "pennies_sampled_average_dist_to_nash": pn["sampled"]["average_dist"],
        "inverted_pendulum_final_return": pend_final,
        "inverted_pendulum_max_return": 1000.0,
    }
    results = {
        "optima": optima,
        # wall time differs between executions: it goes to the run block, not to results
        "curves": [{k: v for k, v in r.items() if k not in ("J_lo", "J_hi", "J_iqm", "seconds")} for r in curves],
        "aggregate_iqm_normalised": aggregate,
        "sutton_barto": {"truncated": sb["truncated"], "runs": sb["runs"], "episodes": sb["episodes"],
                         "configs": [{k: v for k, v in cfg.items() if not k.startswith("return_")} for cfg in sb["configs"]]},
        "aliased": al,
        "pennies": {k: ({kk: vv for kk, vv in v.items() if "trajectory" not in kk} if isinstance(v, dict) else v)
                    for k, v in pn.items()},
        "pendulum": [{k: v for k, v in r.items() if k not in ("returns", "env_steps")} for r in pend],
    }
    write_series(ctx.root, STAGE, "curves", [
        {"env": r["env"], "estimator": r["estimator"], "episodes": e, "J": m, "J_lo": lo, "J_hi": hi, "J_iqm": q,
         "J_star": optima[r["env"]]["J_star_loglinear"]}
        for r in curves for e, m, lo, hi, q in zip(r["episodes"], r["J_mean"], r["J_lo"], r["J_hi"], r["J_iqm"])
    ])
    write_series(ctx.root, STAGE, "sutton_barto", [
        {"figure": cfg["figure"], "config": cfg["label"], "episode": i + 1, "return": m, "return_lo": lo, "return_hi": hi}
        for cfg in sb["configs"] for i, (m, lo, hi) in enumerate(zip(cfg["return_mean"], cfg["return_lo"], cfg["return_hi"]))
    ])
    cells = ["c0", "c1", "c2", "c3", "c4"]
    write_series(ctx.root, STAGE, "aliased", [
        {"policy": name, "cell": cell, "success": al[name]["success_by_cell"][i], "steps": al[name]["steps_by_cell"][i],
         **{a: al[name]["probs_mean"][i][j] for j, a in enumerate("NESW")}}
        for name in ("best_deterministic", "q_learning_epsilon_greedy", "softmax", "uniform") for i, cell in enumerate(cells)
    ])
    write_series(ctx.root, STAGE, "pennies", [
        {"mode": mode, "iteration": i * pn["every"], "p": t[0], "q": t[1], "p_avg": a[0], "q_avg": a[1]}
        for mode in ("exact", "sampled") for i, (t, a) in enumerate(zip(pn[mode]["trajectory"], pn[mode]["average_trajectory"]))
    ])
    write_series(ctx.root, STAGE, "pendulum", [
        {"method": r["method"], "seed": r["seed"], "env_steps": s, "return": v}
        for r in pend for s, v in zip(r["env_steps"], r["returns"])
    ], columns=["method", "seed", "env_steps", "return"])
    ctx.tracker.parent.log_metrics({
        "headline/aliased_stochastic_success_rate": al["softmax"]["success_rate"]["value"],
        "headline/aliased_best_deterministic_success_rate": al["best_deterministic"]["success_rate"],
        "headline/pennies_last_iterate_dist_to_nash": pn["exact"]["last_dist"],
        "headline/pennies_average_dist_to_nash": pn["exact"]["average_dist"],
        **{f"headline/short_corridor_final_value/{k}": v["value"] for k, v in sc.items()},
        **{f"headline/inverted_pendulum_final_return/{k}": v["value"] for k, v in pend_final.items()},
    })
    write_json(ctx.root / "data" / STAGE / "units.json", {"curves": curves, "sutton_barto": sb, "aliased": al,
                                                        "pennies": pn, "pendulum": pend, "optima": optima})
    write_stage_metrics(ctx.root, STAGE, headline, results, ctx.run_info(
        resumed_units=ck.resumed, estimator_seconds={f"{r['env']}/{r['estimator']}": r["seconds"] for r in curves}))
    ck.clear()


if __name__ == "__main__":
    sys.exit(run_stage(STAGE, body, description=__doc__))
