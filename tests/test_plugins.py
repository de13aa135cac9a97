"""Other people's estimators and MDPs: import paths, entry points, .npz files, pglab.compare and the CLI.

The example plugins of examples/ run through the real gradient study (serial and on two spawned
worker processes), the params validator, the report and the command line.  Statistical checks use
fixed seeds and the estimates' own CIs.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
import torch

from pglab.config import ParamsError
from pglab.config.params import validate_section
from pglab.estimators import EstimatorInfo, estimator, get
from pglab.mdp import exact, library, load_npz, save_npz
from pglab.plugins import UnknownName

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE_ESTIMATOR = ROOT / "examples" / "custom_estimator"
EXAMPLE_MDP = ROOT / "examples" / "custom_mdp"
PLUGIN = "pglab_custom_estimator:reinforce_constant_baseline"
ENTRY_POINT_NAME = "reinforce_constant_baseline"
CHAIN = "pglab_custom_mdp:chain"


@pytest.fixture
def on_path(monkeypatch):
    """The two example packages importable (as with PYTHONPATH=examples/custom_estimator:examples/custom_mdp)."""
    monkeypatch.syspath_prepend(str(EXAMPLE_ESTIMATOR))
    monkeypatch.syspath_prepend(str(EXAMPLE_MDP))


@pytest.fixture
def installed(tmp_path, monkeypatch, on_path):
    """The examples as installed distributions: a dist-info with their entry_points.txt on sys.path.

    What ``pip install examples/custom_estimator`` leaves in site-packages, minus the copy of the code.
    """
    site = tmp_path / "site"
    for dist, group, line in (
        ("pglab_custom_estimator", "pglab.estimators", f"{ENTRY_POINT_NAME} = {PLUGIN}"),
        ("pglab_custom_mdp", "pglab.mdps", f"chain = {CHAIN}"),
    ):
        info = site / f"{dist}-0.1.0.dist-info"
        info.mkdir(parents=True)
        (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist.replace('_', '-')}\nVersion: 0.1.0\n")
        (info / "entry_points.txt").write_text(f"[{group}]\n{line}\n")
    monkeypatch.syspath_prepend(str(site))
    return site


# ---------------------------------------------------------------- the one lookup: registry.get


def test_an_import_path_resolves_to_the_decorated_function(on_path):
    info = get(PLUGIN)
    assert (info.name, info.family, info.unbiased, info.origin) == (PLUGIN, "score_function", True, "import path")
    assert info.tasks == ("tabular", "lqr")
    assert info.source == str((EXAMPLE_ESTIMATOR / "pglab_custom_estimator" / "__init__.py").resolve())
    assert get("reinforce").origin == "built-in" and get("reinforce").source is None


def test_an_entry_point_resolves_with_its_distribution(installed):
    info = get(ENTRY_POINT_NAME)
    assert info.origin == "entry point pglab-custom-estimator" and info.family == "score_function"
    assert info.fn is get(PLUGIN).fn
    assert library.get_builder("chain") is library.get_builder(CHAIN)


@pytest.mark.parametrize(
    "name, why",
    [
        ("no_such_module_xyz:f", "module 'no_such_module_xyz' not found"),
        ("pglab_custom_estimator:nope", "has no attribute 'nope'"),
        ("pglab_custom_estimator:cross_fitted_constant", "not registered with the decorator"),
        ("pglab_custom_estimator:", "an import path is 'module:attr'"),
        ("no_such_estimator", "must be one of the built-in estimators"),
    ],
)
def test_a_bad_estimator_name_says_why_and_lists_the_built_in_ones(on_path, name, why):
    with pytest.raises(KeyError, match=re.escape(repr(name))) as e:
        get(name)
    message = str(e.value)
    assert isinstance(e.value, UnknownName) and repr(name) in message and why in message, message
    assert "reinforce_baseline" in message and "fd_kohl_stone" in message  # the built-in names


def test_a_module_that_fails_to_import_is_named_with_its_error(tmp_path, monkeypatch):
    (tmp_path / "broken_plugin.py").write_text("import not_installed_dependency_xyz\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(KeyError, match=r"importing 'broken_plugin' failed: No module named 'not_installed_dep"):
        get("broken_plugin:f")


def test_a_bad_mdp_name_says_why():
    with pytest.raises(KeyError, match=r"MDP builder 'pglab.mdp:MDPS' \(import path\) is a dict, not a function"):
        library.get_builder("pglab.mdp:MDPS")
    with pytest.raises(
        KeyError, match=r"module 'nowhere_xyz' not found.*built-in: aliased_gridworld, .*file, .*garnet"
    ):
        library.get_builder("nowhere_xyz:chain")


def test_the_decorator_checks_its_claims():
    with pytest.raises(ValueError, match="family must be one of"):
        estimator(family="magic", unbiased=True)
    with pytest.raises(ValueError, match="tasks must be"):
        estimator(family="other", unbiased=True, tasks=("atari",))

    @estimator(family="other", unbiased=False)
    def mine(task, theta, episodes, repetitions=1, seed=0):
        """My estimator."""

    assert isinstance(mine.pglab_estimator, EstimatorInfo) and mine.pglab_estimator.summary == "My estimator."


# ---------------------------------------------------------------- params: the validator calls get / get_builder


def _section(envs, estimators, **extra):
    return {"envs": envs, "estimators": estimators, "budgets": [4], "repetitions": 10, "bootstrap": 100, **extra}


CORRIDOR = {"short_corridor": {"horizon": 10, "theta": [0.0, 0.5]}}


def test_params_accept_import_paths_and_name_the_key_of_a_bad_one(on_path):
    ok = validate_section("gradient_study", _section(CORRIDOR, ["reinforce", PLUGIN]))
    assert ok["estimators"] == ["reinforce", PLUGIN]
    with pytest.raises(ParamsError, match=r"gradient_study\.estimators\[1\]: estimator 'pglab_custom_estimator:nope'"):
        validate_section("gradient_study", _section(CORRIDOR, ["reinforce", "pglab_custom_estimator:nope"]))
    envs = {"c": {"mdp": CHAIN, "n_states": 5, "theta": [0.0, 0.5], "estimators": ["nowhere_xyz:f"]}}
    with pytest.raises(ParamsError, match=r"gradient_study\.envs\.c\.estimators\[0\]: .*'nowhere_xyz' not found"):
        validate_section("gradient_study", _section(envs, ["reinforce"]))
    with pytest.raises(ParamsError, match=r"gradient_study\.envs\.c\.mdp: MDP 'nowhere_xyz:chain': module"):
        validate_section("gradient_study", _section({"c": {"mdp": "nowhere_xyz:chain", "theta": [0]}}, ["reinforce"]))
    with pytest.raises(ParamsError, match=r"gradient_study\.envs\.c\.colour: unknown key for pglab_custom_mdp:chain"):
        validate_section("gradient_study", _section({"c": {"mdp": CHAIN, "colour": 1, "theta": [0, 0]}}, ["reinforce"]))
    with pytest.raises(ParamsError, match=r"gradient_study\.envs\.c: chain: slip must be in \[0, 1\)"):
        validate_section("gradient_study", _section({"c": {"mdp": CHAIN, "slip": 1.5, "theta": [0, 0]}}, ["reinforce"]))


def test_params_name_the_file_and_the_array_of_a_bad_mdp_file(tmp_path, on_path):
    from pglab_custom_mdp import chain

    good = save_npz(chain(), tmp_path / "chain.npz")
    envs = {"c": {"mdp": "file", "path": str(good), "theta": [0.0, 0.5]}}
    assert validate_section("gradient_study", _section(envs, ["reinforce"]))["envs"]["c"]["path"] == str(good)
    with pytest.raises(ParamsError, match=r"gradient_study\.envs\.c\.path: missing \(required by file\)"):
        validate_section("gradient_study", _section({"c": {"mdp": "file", "theta": [0.0]}}, ["reinforce"]))
    arrays = dict(np.load(good))
    arrays["P"] = arrays["P"][:, :, :3]
    np.savez(tmp_path / "bad.npz", **arrays)
    bad = {"c": {"mdp": "file", "path": str(tmp_path / "bad.npz"), "theta": [0.0, 0.5]}}
    with pytest.raises(
        ParamsError, match=r"envs\.c: .*bad\.npz: P has shape \(4, 2, 3\); expected \(S, A, S\) = \(4, 2, 4\)"
    ):
        validate_section("gradient_study", _section(bad, ["reinforce"]))


# ---------------------------------------------------------------- the .npz MDP file


def _chain_arrays(tmp_path):
    path = save_npz(library.short_corridor(horizon=12), tmp_path / "corridor.npz")
    return path, dict(np.load(path))


def test_save_and_load_npz_round_trip_to_the_same_mdp_and_gradient(tmp_path):
    for mdp in (library.short_corridor(horizon=12), library.garnet(n_features=3, seed=4), library.aliased_gridworld()):
        back = load_npz(save_npz(mdp, tmp_path / f"{mdp.name}.npz"))
        for name in ("P", "r", "rho0", "terminal", "phi"):
            assert torch.equal(getattr(back, name), getattr(mdp, name)), name
        assert (back.gamma, back.horizon, back.name, back.state_names) == (
            mdp.gamma,
            mdp.horizon,
            mdp.name,
            mdp.state_names,
        )
        theta = torch.linspace(-0.5, 0.5, mdp.n_features, dtype=torch.float64)
        assert torch.equal(exact.grad_pgt(back, theta), exact.grad_pgt(mdp, theta))


def _bad(arrays, **changes):
    out = dict(arrays)
    for key, value in changes.items():
        if value is None:
            out.pop(key)
        else:
            out[key] = value
    return out


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda a: _bad(a, P=a["P"][:3]), r"P has shape \(3, 2, 4\); expected \(S, A, S\)"),
        (
            lambda a: _bad(a, P=a["P"] * np.where(np.arange(4) == 1, 0.7, 1.0)[:, None, None]),
            r"P\[1, 0\] sums to 0.7, not 1",
        ),
        (lambda a: _bad(a, P=a["P"] - 2 * (np.arange(4) == 0)[:, None, None]), r"P\[0, 0, 0\] is -2; probabilities"),
        (lambda a: _bad(a, phi=None), r"missing array 'phi'"),
        (lambda a: _bad(a, extra=np.zeros(2)), r"unknown array 'extra'"),
        (lambda a: _bad(a, r=np.full((4, 2), np.inf)), r"r\[0, 0\] is inf; every entry must be finite"),
        (lambda a: _bad(a, r=np.zeros((4, 3))), r"r has shape \(4, 3\); expected \(S, A\)"),
        (lambda a: _bad(a, phi=np.zeros((4, 2))), r"phi has shape \(4, 2\); expected \(S, A, d\) = \(4, 2, d\)"),
        (lambda a: _bad(a, rho0=np.array([0.5, 0, 0, 0])), r"rho0 sums to 0.5"),
        (lambda a: _bad(a, rho0=np.array([0.0, 0, 0, 1])), r"rho0\[3\] = 1 on a terminal state"),
        (lambda a: _bad(a, terminal=np.array([0.0, 0, 0, 1])), r"terminal has dtype float64; expected bool"),
        (lambda a: _bad(a, gamma=np.float64(1.5)), r"gamma is 1.5; expected 0 < gamma <= 1"),
        (lambda a: _bad(a, horizon=np.float64(3)), r"horizon is .*expected an integer scalar >= 1"),
        (lambda a: _bad(a, P=a["P"].astype(complex)), r"P has dtype complex128; expected a real number type"),
    ],
)
def test_a_bad_array_is_named_with_its_file(tmp_path, change, message):
    _, arrays = _chain_arrays(tmp_path)
    path = tmp_path / "foo.npz"
    np.savez(path, **change(arrays))
    with pytest.raises(ValueError, match=rf"foo\.npz: {message}"):
        load_npz(path)


def test_a_file_that_is_not_an_npz_is_named(tmp_path):
    path = tmp_path / "foo.npz"
    path.write_bytes(b"not a zip at all")
    with pytest.raises(ValueError, match=r"foo\.npz: not a readable \.npz of MDP arrays"):
        load_npz(path)
    with pytest.raises(ValueError, match=r"missing\.npz: no such MDP file"):
        load_npz(tmp_path / "missing.npz")


# ---------------------------------------------------------------- the study with plugins, serial and spawned


SMALL = {
    "envs": {
        "short_corridor": {"horizon": 10, "theta": [0.0, 0.5]},
        "chain4": {"mdp": CHAIN, "n_states": 4, "horizon": 12, "theta": [0.0, 0.5], "budgets": [8]},
    },
    "estimators": ["reinforce", PLUGIN],
    "budgets": [4, 8],
    "repetitions": 20,
    "bootstrap": 100,
}


def _run_study(directory: Path, monkeypatch, section: dict, **env) -> dict:
    import yaml
    from stage_driver import metrics, run_driver, save_params

    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    params["profile"] = "default"
    params["gradient_study"] = section
    save_params(directory, params)
    for name, value in env.items():
        monkeypatch.setenv(name, value)
    assert run_driver("gradient_study", directory) == 0
    return metrics(directory, "gradient_study")


def _tiny_section() -> dict:
    """The tiny profile's gradient_study with the plugin beside one built-in estimator on every env that takes
    the section's estimator list (an env with a list of its own never runs the plugin), one GAE sweep and two
    exact garnets: each kind of unit the stage has, with the plugin's cells, at a fifth of the tiny study's cost
    (the other estimators' cells would test nothing about the plugin)."""
    import yaml

    from pglab.config.load import deep_merge

    default = yaml.safe_load((ROOT / "params.yaml").read_text())["gradient_study"]
    tiny = yaml.safe_load((ROOT / "experiments" / "profiles" / "tiny.yaml").read_text())["gradient_study"]
    section = deep_merge(default, tiny)
    section["estimators"] = ["reinforce_baseline", PLUGIN]
    section["envs"] = {name: env for name, env in section["envs"].items() if "estimators" not in env}
    section["gae"] = {**section["gae"], "lambdas": [0, 1.0], "envs": ["garnet_d8"]}
    section["exact_garnets"] = {**section["exact_garnets"], "count": 2}
    return section


@pytest.mark.slow  # a gradient_study on the tiny profile's envs and its report section
def test_the_tiny_study_runs_a_plugin_and_the_report_shows_it(tmp_path, monkeypatch, on_path):
    from pglab.report.build import build

    doc = _run_study(tmp_path, monkeypatch, _tiny_section(), PGLAB_EXECUTOR="serial")
    cells = [c for c in doc["results"]["cells"] if c["estimator"] == PLUGIN]
    # the plugin applies to tabular and LQR tasks with gamma = 1 or < 1: every env with the section's list
    assert {c["env"] for c in cells} == {"short_corridor", "aliased_gridworld", "garnet_d8", "lqr"}
    unbiased = {env: r[PLUGIN] for env, r in doc["results"]["unbiasedness"].items() if PLUGIN in r}
    assert all(r["claimed_unbiased"] for r in unbiased.values())
    # unbiased (cross-fitted constant): Hotelling's test does not reject at 1e-3 on any env (4 tests)
    assert all(r["p_value"] > 1e-3 for r in unbiased.values()), unbiased
    quality = (tmp_path / "plots" / "gradient_study" / "quality.csv").read_text()
    assert quality.count(PLUGIN) == len(cells)
    out = build(tmp_path, ["gradient_study"], params={}, title="plugins", commit="test", dirty=False, pdf=False)
    html = out["html"].read_text()
    assert "all-estimators" in out["sections"] and PLUGIN in html
    table = (tmp_path / "reports" / "tables" / "table-A-1.csv").read_text()
    assert sum(PLUGIN in line for line in table.splitlines()) == len(unbiased)


@pytest.mark.slow  # spawns a pool of two worker processes that import torch and the plugin
def test_spawned_workers_resolve_plugins_by_name_with_the_serial_results(tmp_path, monkeypatch, installed):
    """Import path and entry point names travel to spawned workers, which import the plugins themselves."""
    section = {**SMALL, "estimators": ["reinforce", PLUGIN, ENTRY_POINT_NAME]}
    section["envs"] = {**SMALL["envs"], "chain_ep": {"mdp": "chain", "n_states": 3, "horizon": 8, "theta": [0.1, 0.2]}}
    serial = _run_study(tmp_path / "serial", monkeypatch, section, PGLAB_EXECUTOR="serial")
    spawned = _run_study(tmp_path / "spawned", monkeypatch, section, PGLAB_EXECUTOR="processes", PGLAB_WORKERS="2")
    assert (spawned["run"]["executor"], spawned["run"]["workers"]) == ("processes", 2)
    assert spawned["results"] == serial["results"] and spawned["headline"] == serial["headline"]
    names = {c["estimator"] for c in serial["results"]["cells"]}
    assert names == {"reinforce", PLUGIN, ENTRY_POINT_NAME}
    envs = {c["env"] for c in serial["results"]["cells"]}
    assert envs == {"short_corridor", "chain4", "chain_ep"}


def test_editing_a_plugin_recomputes_its_cells_only(tmp_path, monkeypatch):
    """A plugin's module file is part of its cells' fingerprints (it is outside the pglab source)."""
    package = tmp_path / "plugin" / "myest"
    package.mkdir(parents=True)
    source = (EXAMPLE_ESTIMATOR / "pglab_custom_estimator" / "__init__.py").read_text()
    (package / "__init__.py").write_text(source)
    monkeypatch.syspath_prepend(str(tmp_path / "plugin"))
    section = {**SMALL, "envs": {"short_corridor": SMALL["envs"]["short_corridor"]}}
    section["estimators"] = ["reinforce", "myest:reinforce_constant_baseline"]
    first = _run_study(tmp_path / "run", monkeypatch, section, PGLAB_EXECUTOR="serial")
    # 2 estimators x 2 budgets = 4 cells, and the env's exact-variance unit (exact/short_corridor), which no
    # estimator's code enters
    assert first["run"]["units"]["computed"] == 4 + 1
    (package / "__init__.py").write_text(source + "\n# an edit\n")
    again = _run_study(tmp_path / "run", monkeypatch, section, PGLAB_EXECUTOR="serial")
    assert (again["run"]["units"]["resumed"], again["run"]["units"]["computed"]) == (2 + 1, 2)


# ---------------------------------------------------------------- pglab.compare


def test_compare_is_the_study_cell_for_cell(tmp_path, monkeypatch, on_path):
    """Same labels, seed and bootstrap: compare's rows are the stage's cells (one implementation)."""
    import pglab

    doc = _run_study(tmp_path, monkeypatch, SMALL, PGLAB_EXECUTOR="serial")
    envs = {label: {k: v for k, v in spec.items() if k != "budgets"} for label, spec in SMALL["envs"].items()}
    df = pglab.compare(envs, SMALL["estimators"], [4, 8], repetitions=20, seed=doc_seed(tmp_path), bootstrap=100)
    study = {(c["env"], c["estimator"], c["budget"]): c for c in doc["results"]["cells"]}
    for row in df.to_dict("records"):
        cell = study.get((row["env"], row["estimator"], row["budget"]))
        if cell is None:  # chain4 has its own budgets [8] in the study
            assert row["env"] == "chain4" and row["budget"] == 4
            continue
        assert row["bias_norm"] == cell["bias"] and (row["bias_norm_lo"], row["bias_norm_hi"]) == (
            cell["bias_lo"],
            cell["bias_hi"],
        )
        for name in ("variance", "variance_lo", "variance_hi", "mse", "cosine", "cosine_lo", "grad_norm", "p_value"):
            assert row[name] == cell[name], name
    assert len(df) == 8 and set(df["origin"]) == {"built-in", "import path"}


def doc_seed(directory: Path) -> int:
    import yaml

    return yaml.safe_load((directory / "params.yaml").read_text())["seed"]


def test_compare_known_answers_on_a_small_mdp(on_path):
    """reinforce is unbiased: its bias CI covers 0; dropping gamma^t on a garnet (gamma = 0.9) is not;
    and MSE = bias^2 + variance (the debiased bias makes it an identity)."""
    from pglab_custom_mdp import chain

    import pglab

    garnet = library.garnet(n_states=5, n_actions=2, branching=2, n_features=2, horizon=10, seed=1)
    theta = torch.tensor([0.3, -0.2], dtype=torch.float64)
    df = pglab.compare(
        {"chain": chain(), "garnet": (garnet, theta)},
        ["reinforce", "reinforce_no_discount_weight", PLUGIN],
        budgets=[16],
        repetitions=200,
        seed=5,
        bootstrap=500,
    )
    by = {(r["env"], r["estimator"]): r for r in df.to_dict("records")}
    assert ("chain", "reinforce_no_discount_weight") not in by  # gamma = 1: skipped as in the study
    for key in [("chain", "reinforce"), ("garnet", "reinforce"), ("chain", PLUGIN), ("garnet", PLUGIN)]:
        assert by[key]["bias_norm_lo"] == 0.0, (key, by[key]["bias_norm"], by[key]["bias_norm_hi"])
    assert by[("garnet", "reinforce_no_discount_weight")]["bias_norm_lo"] > 0
    for r in by.values():
        if r["bias_norm"] > 0:
            assert r["mse"] == pytest.approx(r["bias_norm"] ** 2 + r["variance"], rel=1e-9)
        else:  # bias^2 clipped at 0: the identity becomes an inequality
            assert r["mse"] <= r["variance"] * (1 + 1e-12)
    assert df.attrs["exact_grad"]["chain"] == pytest.approx(
        exact.grad_pgt(chain(), torch.zeros(2, dtype=torch.float64)).tolist()
    )
    # the constant baseline cuts reinforce's variance on the chain (jackknife CI of the ratio above 1)
    assert by[("chain", PLUGIN)]["variance_hi"] < by[("chain", "reinforce")]["variance_lo"]


def test_compare_logs_to_mlflow(tmp_path, monkeypatch):
    from mlflow.tracking import MlflowClient

    import pglab

    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    df = pglab.compare(
        {"sc": {"mdp": "short_corridor", "horizon": 8, "theta": [0.0, 0.5]}},
        ["reinforce"],
        [4],
        repetitions=10,
        bootstrap=100,
        log_to_mlflow=True,
        root=tmp_path,
    )
    client = MlflowClient(uri)
    exp = client.get_experiment_by_name("compare")
    children = client.search_runs([exp.experiment_id], "tags.`pglab.role` = 'child'")
    assert len(children) == 1 and children[0].data.tags["estimator"] == "reinforce"
    assert children[0].data.metrics["grad/variance"] == pytest.approx(df["variance"][0])
    assert children[0].data.tags["mlflow.parentRunId"] == df.attrs["mlflow_run_id"]


def test_compare_refuses_bad_input_by_name():
    import pglab

    with pytest.raises(ValueError, match=r"envs\['short_corridor'\]: short_corridor has no horizon"):
        pglab.compare("short_corridor", ["reinforce"], [4], repetitions=10)
    with pytest.raises(KeyError, match="must be one of the built-in estimators"):
        pglab.compare({"sc": {"mdp": "short_corridor", "horizon": 5}}, ["nope"], [4], repetitions=10)
    with pytest.raises(ValueError, match="repetitions must be >= 2"):
        pglab.compare({"sc": {"mdp": "short_corridor", "horizon": 5}}, ["reinforce"], [4], repetitions=1)


def test_the_docs_compare_example_runs(on_path):
    text = (ROOT / "docs" / "plugins.md").read_text()
    code = next(block for block in re.findall(r"```python\n(.*?)```", text, re.S) if "pglab.compare(" in block)
    assert len(code.strip().splitlines()) <= 12
    scope: dict = {}
    exec(compile(code.replace("print(", "_shown = ("), "docs/plugins.md", "exec"), scope)
    df = scope["df"]
    assert {"bias_norm", "bias_norm_lo", "bias_norm_hi", "variance", "mse", "cosine", "grad_norm"} <= set(df.columns)
    assert len(df) >= 2 and (df["bias_norm_lo"] <= df["bias_norm"]).all()


def test_public_api_is_listed():
    import pglab

    for name in ("compare", "estimator", "get_estimator", "get_builder", "save_npz", "load_npz", "Estimates"):
        assert name in pglab.__all__ and getattr(pglab, name) is not None
    # docs/reference.md documents every name of pglab.__all__ (tests/test_docs.py)


# ---------------------------------------------------------------- the command line


def _cli(argv, capsys):
    from pglab.cli import main

    try:
        code = main(argv)
    except SystemExit as e:
        code = e.code
    out, err = capsys.readouterr()
    return code, out, err


def test_pglab_estimate_prints_bias_and_variance_with_cis(capsys, on_path):
    argv = ["estimate", "--env", CHAIN, "--estimator", PLUGIN, "--episodes", "8", "--repetitions", "50"]
    code, out, err = _cli([*argv, "--theta", "0", "0.5", "--bootstrap", "300"], capsys)
    assert code == 0, err
    result = json.loads(out)
    assert result["origin"] == "import path" and len(result["exact_grad"]) == 2
    assert all(lo <= b <= hi for lo, b, hi in zip(result["bias_lo"], result["bias"], result["bias_hi"], strict=True))
    norm, var = result["bias_norm"], result["variance"]
    assert norm["lo"] <= norm["value"] <= norm["hi"] and var["lo"] <= var["value"] <= var["hi"]
    # mean |g_hat - g|^2 = |mean - g|^2 + (K - 1)/K tr Cov (the identity holds for every sample: no escape for a
    # debiased bias norm clipped at 0, which norm^2 + variance would need)
    raw_bias2 = sum(b * b for b in result["bias"])
    assert result["mse"] == pytest.approx(raw_bias2 + (50 - 1) / 50 * var["value"], rel=1e-9)
    assert all(lo <= 0 <= hi for lo, hi in zip(result["bias_lo"], result["bias_hi"], strict=True))  # unbiased


def test_pglab_estimators_lists_plugins_with_their_origin(capsys, installed):
    code, out, err = _cli(["estimators"], capsys)
    assert code == 0, err
    line = next(line for line in out.splitlines() if line.startswith(ENTRY_POINT_NAME))
    assert "score_function" in line and "unbiased" in line and "entry point pglab-custom-estimator" in line
    assert re.search(r"^reinforce +score_function +unbiased +built-in", out, re.M)
    code, out, _ = _cli(["estimators", PLUGIN], capsys)
    assert code == 0 and "import path" in out
    code, _, err = _cli(["estimators", "pglab_custom_estimator:nope"], capsys)
    assert code == 1 and "has no attribute 'nope'" in err


@pytest.mark.parametrize("command", ["estimate", "estimators"])
def test_help(command, capsys):
    code, out, _ = _cli([command, "--help"], capsys)
    assert code == 0 and ("bias" in out if command == "estimate" else "origin" in out)
