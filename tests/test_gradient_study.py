"""The gradient study's pieces: Gaussian/LQR REINFORCE through the Collector, the plan of cells,
per-env params, the compatible critic's natural-gradient weights, the headline helpers, and the
stage as units of work (same metrics on one or two worker processes, a rerun reuses the stored cells).

Statistical tolerances come from the estimates' own standard errors (z Bonferroni-corrected
over coordinates at alpha = 1e-3); seeds are fixed.
"""

import math

import numpy as np
import pytest
import torch
from scipy import stats

from pglab.analysis.gradient_quality import hotelling_test
from pglab.config import ParamsError
from pglab.config.params import validate_section
from pglab.estimators import ESTIMATORS, estimate
from pglab.mdp import garnet, library, natural_gradient
from pglab.studies import gradient as study

ALPHA = 1e-3


def _lqr():
    task = library.lqr(n=3, m=2, sigma=0.5, gamma=0.95, horizon=20, seed=0)
    theta = 0.1 * torch.randn(task.n_features, generator=torch.Generator().manual_seed(3), dtype=torch.float64)
    return task, theta


@pytest.mark.parametrize("name", ["reinforce", "reinforce_baseline"])
def test_gaussian_reinforce_is_unbiased_on_the_lqr(name):
    """ReinforceLoss with the linear Gaussian actor: E[g_hat] = exact grad J (moment recursion + autograd)."""
    task, theta = _lqr()
    g = task.grad(theta).numpy()
    G = estimate(task, theta, name, episodes=8, repetitions=400, seed=21).g.numpy()
    se = G.std(0, ddof=1) / math.sqrt(len(G))
    z = stats.norm.ppf(1 - ALPHA / (2 * len(g)))
    assert np.all(np.abs(G.mean(0) - g) <= z * se), (G.mean(0), g, se)
    assert hotelling_test(G, g).p_value > ALPHA


def test_dropping_gamma_t_is_biased_on_the_lqr_too():
    task, theta = _lqr()
    G = estimate(task, theta, "reinforce_no_discount_weight", episodes=64, repetitions=200, seed=22).g.numpy()
    assert hotelling_test(G, task.grad(theta).numpy()).p_value < 1e-6


def test_estimators_that_do_not_apply_are_rejected_or_skipped():
    task, theta = _lqr()
    with pytest.raises(ValueError, match="tabular"):
        estimate(task, theta, "ac_compatible", episodes=2, repetitions=2)
    with pytest.raises(ValueError, match="tabular"):
        estimate(task, theta, "reinforce_optimal_baseline", episodes=2, repetitions=2)
    applies = {n for n, e in ESTIMATORS.items() if e.applies(task)}
    assert applies == {"reinforce", "reinforce_baseline", "reinforce_no_discount_weight"}
    corridor = library.short_corridor(horizon=10)  # gamma = 1: the gamma^t variant is the same estimator
    assert not ESTIMATORS["reinforce_no_discount_weight"].applies(corridor)
    assert ESTIMATORS["fd_central"].applies(corridor)


def test_plan_uses_per_env_estimators_and_budgets():
    section = validate_section(
        "gradient_study",
        {
            "envs": {
                "short_corridor": {"horizon": 10, "theta": [0.0, 0.5]},
                "lqr": {"mdp": "lqr", "horizon": 5, "theta": {"seed": 0, "scale": 0.1}, "budgets": [3]},
                "g": {"mdp": "garnet", "n_features": 2, "theta": [0.1, 0.2], "estimators": ["fd_central"]},
            },
            "estimators": ["reinforce", "ac_td", "reinforce_no_discount_weight"],
            "budgets": [4, 2],
            "repetitions": 10,
            "bootstrap": 100,
        },
    )
    jobs = [(env, est, b) for env, _, est, b in study.plan(section)]
    assert jobs == [
        ("short_corridor", "reinforce", 2),
        ("short_corridor", "reinforce", 4),
        ("short_corridor", "ac_td", 2),
        ("short_corridor", "ac_td", 4),
        ("lqr", "reinforce", 3),
        ("lqr", "reinforce_no_discount_weight", 3),
        ("g", "fd_central", 2),
        ("g", "fd_central", 4),
    ]


@pytest.mark.parametrize(
    "bad, key",
    [
        ({"estimators": ["reinforce_typo"]}, "gradient_study.envs.short_corridor.estimators[0]"),
        ({"budgets": [0]}, "gradient_study.envs.short_corridor.budgets[0]"),
    ],
)
def test_bad_per_env_params_name_the_key(bad, key):
    section = {
        "envs": {"short_corridor": {"horizon": 10, "theta": [0.0, 0.5], **bad}},
        "estimators": ["reinforce"],
        "budgets": [2],
        "repetitions": 10,
        "bootstrap": 100,
    }
    with pytest.raises(ParamsError, match=key.replace("[", r"\[").replace("]", r"\]")):
        validate_section("gradient_study", section)


def test_lqr_sigma_must_be_positive():
    section = {
        "envs": {"lqr": {"mdp": "lqr", "sigma": 0.0, "theta": {"seed": 0, "scale": 0.1}}},
        "estimators": ["reinforce"],
        "budgets": [2],
        "repetitions": 10,
        "bootstrap": 100,
    }
    with pytest.raises(ParamsError, match="gradient_study.envs.lqr.sigma"):
        validate_section("gradient_study", section)


@pytest.fixture(scope="module")
def critic_weights():
    """The compatible critic's weights w [100, 4] at 8 and at 128 episodes, and the exact F^+ grad J."""
    mdp = garnet(n_states=10, n_actions=3, branching=3, n_features=4, gamma=0.9, horizon=20, seed=5)
    theta = torch.tensor([0.3, -0.5, 0.2, 0.1], dtype=torch.float64)
    weights = {
        N: estimate(mdp, theta, "ac_compatible", episodes=N, repetitions=100, seed=4).critic_weights for N in (8, 128)
    }
    return {N: w.numpy() for N, w in weights.items()}, natural_gradient(mdp, theta).numpy()


def assert_weights_estimate_the_natural_gradient(W8, W128, ng):
    """w estimates F^+ grad J (Theorem 9.2), its spread shrinking like 1/N.

    The mean of the 128-episode weights lies within z x SE of F^+ grad J per coordinate (Bonferroni over d
    at alpha = 1e-3: a false-failure rate <= 1e-3 for an unbiased w; the finite-sample bias of the least
    squares is below this SE, |z| <= 0.9 measured).  16x the episodes divide the variance by 16: the ratio
    of the two traces of the sample covariance lies in 16 x the two-sided 1 - 1e-3 interval of F(K-1, K-1)
    (conservative: a trace of d coordinates has at least K-1 degrees of freedom; measured 15.3).
    """
    K, d = W128.shape
    se = W128.std(0, ddof=1) / math.sqrt(K)
    z = stats.norm.ppf(1 - ALPHA / (2 * d))
    assert np.all(np.abs(W128.mean(0) - ng) <= z * se), f"w is off F^+ grad J: {W128.mean(0)} {ng} {se}"
    ratio = W8.var(0, ddof=1).sum() / W128.var(0, ddof=1).sum()
    low, high = stats.f.ppf([ALPHA / 2, 1 - ALPHA / 2], K - 1, K - 1)
    assert 16 * low <= ratio <= 16 * high, f"the variance of w does not fall like 1/N: ratio {ratio:.2f}"


def test_compatible_critic_weights_estimate_the_natural_gradient(critic_weights):
    weights, ng = critic_weights
    assert weights[8].shape == weights[128].shape == (100, 4)
    assert_weights_estimate_the_natural_gradient(weights[8], weights[128], ng)
    mdp = garnet(n_states=10, n_actions=3, branching=3, n_features=4, gamma=0.9, horizon=20, seed=5)
    assert (
        estimate(mdp, torch.zeros(4, dtype=torch.float64), "ac_generic", episodes=4, repetitions=2).critic_weights
        is None
    )


def test_the_weights_check_catches_a_biased_or_a_non_converging_critic(critic_weights):
    """Mutations of the critic: w biased by 5 SE on every coordinate, and a critic whose spread does not
    shrink with N (the 8-episode weights given for 128 episodes): the check above fails on each."""
    weights, ng = critic_weights
    W8, W128 = weights[8], weights[128]
    with pytest.raises(AssertionError, match="w is off F"):
        assert_weights_estimate_the_natural_gradient(W8, W128 + 5 * W128.std(0, ddof=1) / math.sqrt(len(W128)), ng)
    stuck = ng + (W8 - W8.mean(0))  # unbiased, but with the small budget's spread
    with pytest.raises(AssertionError, match="does not fall like 1/N"):
        assert_weights_estimate_the_natural_gradient(W8, stuck, ng)


def test_headline_helpers_on_a_small_study():
    spec = {"mdp": "garnet", "n_features": 2, "horizon": 10, "theta": [0.1, -0.2]}
    cells = [
        study.run_cell("g", spec, est, 16, 60, 100, seed=0)
        for est in ("reinforce", "reinforce_baseline", "fd_central", "ac_compatible")
    ]
    fd = study.fd_over_sf_mse_per_step(cells, ["fd_central"], "reinforce_baseline", 100, 0)["g"]["fd_central"]
    assert fd["lo"] <= fd["value"] <= fd["hi"] and fd["d"] == 2
    by = {c.estimator: c for c in cells}
    expected = (
        by["fd_central"].quality["mse"].value
        * by["fd_central"].env_steps
        / (by["reinforce_baseline"].quality["mse"].value * by["reinforce_baseline"].env_steps)
    )
    assert fd["value"] == pytest.approx(expected, rel=1e-9)
    # the cell's cosine is the mean over K of cos(w_k, F^+ grad J) of the critic's own weights, redrawn here
    mdp, theta = study.build_env(spec)
    weights = estimate(mdp, theta, "ac_compatible", 16, 60, seed=study.cell_seed(0, "g", "ac_compatible", 16))
    target = natural_gradient(mdp, theta).numpy()
    w = weights.critic_weights.numpy()
    cosines = w @ target / (np.linalg.norm(w, axis=1) * np.linalg.norm(target))
    cosine = by["ac_compatible"].natural_gradient_cosine
    assert cosine.value == pytest.approx(cosines.mean(), rel=1e-9) and cosine.lo <= cosine.value <= cosine.hi
    assert by["reinforce"].natural_gradient_cosine is None
    unb = study.unbiasedness(cells)["g"]
    assert unb["reinforce"]["claimed_unbiased"] and not unb["fd_central"]["claimed_unbiased"]
    rows = [c.row() for c in cells]
    assert len({frozenset(r) for r in rows}) == 1  # every cell has the same columns (and child-run metrics)


# The stage as units of work: plan keys, work(), and the driver on any executor.

SMALL_STUDY = {
    "envs": {
        "short_corridor": {"horizon": 10, "theta": [0.0, 0.5]},
        "g": {"mdp": "garnet", "n_features": 2, "horizon": 10, "theta": [0.1, -0.2], "budgets": [8]},
    },
    "estimators": ["reinforce", "reinforce_baseline"],
    "budgets": [4, 8],
    "repetitions": 20,
    "bootstrap": 100,
}


def test_units_are_one_cell_each_keyed_by_kind_and_counted_by_work():
    section = validate_section("gradient_study", SMALL_STUDY)
    units = study.units(section, seed=3)
    assert [u.key for u in units] == [
        "cell/short_corridor/reinforce/N=4",
        "cell/short_corridor/reinforce/N=8",
        "cell/short_corridor/reinforce_baseline/N=4",
        "cell/short_corridor/reinforce_baseline/N=8",
        "cell/g/reinforce/N=8",
        "cell/g/reinforce_baseline/N=8",
        "exact/short_corridor",
        "exact/g",
    ]
    assert study.work({"seed": 3, "gradient_study": section}).units_by_kind == {"cell": 6, "exact": 2}
    # an env's own lists are not arguments of its cells: adding a budget keeps the other cells' fingerprints
    assert all("budgets" not in u.args[1] and "estimators" not in u.args[1] for u in units)
    assert units[4].meta["params"]["cell_seed"] == study.cell_seed(3, "g", "reinforce", 8)
    cell = units[0].fn(*units[0].args)
    assert (cell.env, cell.estimator, cell.budget, cell.G.shape) == ("short_corridor", "reinforce", 4, (20, 2))


def _run_small_study(directory, monkeypatch, section=SMALL_STUDY, **env):
    import yaml
    from stage_driver import ROOT, metrics, run_driver, save_params

    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    params["profile"] = "default"
    params["gradient_study"] = section
    save_params(directory, params)
    for name, value in env.items():
        monkeypatch.setenv(name, value)
    assert run_driver("gradient_study", directory) == 0
    return metrics(directory, "gradient_study")


@pytest.mark.slow  # runs the gradient_study stage twice
def test_a_rerun_reuses_every_stored_cell_and_a_new_budget_computes_only_its_cells(tmp_path, monkeypatch):
    first = _run_small_study(tmp_path, monkeypatch, PGLAB_EXECUTOR="serial")
    again = _run_small_study(tmp_path, monkeypatch, PGLAB_EXECUTOR="serial")
    assert again["run"]["units"]["resumed"] == 8 and again["run"]["units"]["computed"] == 0  # 6 cells, 2 exact
    assert again["headline"] == first["headline"] and again["results"] == first["results"]
    wider = _run_small_study(tmp_path, monkeypatch, {**SMALL_STUDY, "budgets": [4, 8, 16]}, PGLAB_EXECUTOR="serial")
    assert wider["run"]["units"]["resumed"] == 8 and wider["run"]["units"]["computed"] == 2  # short_corridor N=16
    assert wider["results"]["cells"][:2] == first["results"]["cells"][:2]


GYM_GAE_STUDY = {
    **SMALL_STUDY,
    "envs": {
        **SMALL_STUDY["envs"],
        "frozen_lake_8x8": {"features": "coordinates", "horizon": 20, "theta": {"seed": 4, "scale": 0.5}},
    },
    "budgets": [4],
    "gae": {"lam": 0.95, "lambdas": [0.0, 0.9, 1.0], "envs": ["g", "frozen_lake_8x8"], "budgets": [4]},
}


@pytest.mark.slow  # runs the gradient_study stage on Gymnasium envs
def test_the_stage_runs_gymnasium_envs_and_the_gae_sweep(tmp_path, monkeypatch):
    import csv

    from pglab.tracking.dvc_outputs import stage_metric_view

    section = validate_section("gradient_study", GYM_GAE_STUDY)
    keys = [u.key for u in study.units(section, seed=0)]
    assert keys[-5:] == [
        "gae/g/N=4",
        "gae/frozen_lake_8x8/N=4",
        "exact/short_corridor",
        "exact/g",
        "exact/frozen_lake_8x8",
    ]
    assert study.work({"gradient_study": section}).units_by_kind == {"cell": 6, "gae": 2, "exact": 3}
    m = _run_small_study(tmp_path, monkeypatch, GYM_GAE_STUDY, PGLAB_EXECUTOR="serial")
    head = m["headline"]
    assert set(head["gae_best_lambda"]) == {"g", "frozen_lake_8x8"}
    for iv in head["gae_best_lambda"].values():
        assert iv["lo"] <= iv["value"] <= iv["hi"] and iv["value"] in (0.0, 0.9, 1.0) and iv["budget"] == 4
        assert sum(iv["share"].values()) == pytest.approx(1.0)
    assert "frozen_lake_8x8" in head["baseline_variance_ratio"]
    exact = m["results"]["exact_variance"]  # every tabular env gets exact per-episode variances
    assert set(head["exact_baseline_variance_ratio"]) == {"short_corridor", "g", "frozen_lake_8x8"}
    assert {(r["env"], r["estimator"], r["budget"]) for r in exact["beside_sampled"]} == {
        ("short_corridor", "reinforce", 4),
        ("g", "reinforce", 8),  # its own budgets
        ("frozen_lake_8x8", "reinforce", 4),
    }
    assert max(exact["mean_minus_exact_gradient_max_abs"].values()) < 1e-10
    rows = m["results"]["gae"]["rows"]
    assert [(r["env"], r["lambda"]) for r in rows] == [
        (e, lam) for e in ("g", "frozen_lake_8x8") for lam in (0, 0.9, 1)
    ]
    assert m["run"]["child_runs"] == m["run"]["cells"] + len(rows) + 3 and m["run"]["gae_sweeps"] == 2
    with open(tmp_path / "plots" / "gradient_study" / "gae_lambda.csv") as f:
        series = list(csv.DictReader(f))
    assert len(series) == len(rows) and {"lambda", "mse", "mse_lo", "bias2_hi", "variance"} <= set(series[0])
    view = stage_metric_view("gradient_study", head)
    assert {name.split(".", 1)[1] for name in view if name.startswith("gae_best_lambda.")} == {"g", "frozen_lake_8x8"}
    again = _run_small_study(tmp_path, monkeypatch, GYM_GAE_STUDY, PGLAB_EXECUTOR="serial")
    assert again["run"]["units"]["computed"] == 0 and again["results"] == m["results"]


def test_gae_sweep_envs_must_be_tabular_envs_of_the_section():
    bad = {**GYM_GAE_STUDY, "gae": {**GYM_GAE_STUDY["gae"], "envs": ["g", "nowhere"]}}
    with pytest.raises(ParamsError, match=r"gradient_study\.gae\.envs\[1\]: must be a tabular env"):
        validate_section("gradient_study", bad)
    bad = {**GYM_GAE_STUDY, "gae": {**GYM_GAE_STUDY["gae"], "lambdas": [0.0, 1.5]}}
    with pytest.raises(ParamsError, match=r"gradient_study\.gae\.lambdas\[1\]"):
        validate_section("gradient_study", bad)
