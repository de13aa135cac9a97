"""params are validated before any work: one clear message naming the bad key."""

import shutil
from pathlib import Path

import pytest
import yaml

from pglab.config import ParamsError, load_params

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def params_dir(tmp_path):
    shutil.copy(ROOT / "params.yaml", tmp_path / "params.yaml")
    shutil.copytree(ROOT / "experiments" / "profiles", tmp_path / "experiments" / "profiles")
    return tmp_path


def edit(path: Path, fn):
    data = yaml.safe_load(path.read_text())
    fn(data)
    path.write_text(yaml.safe_dump(data))


def test_the_shipped_params_and_profiles_are_valid(params_dir):
    for profile in ("default", "tiny", "paper"):
        edit(params_dir / "params.yaml", lambda d, profile=profile: d.update(profile=profile))
        params = load_params(params_dir / "params.yaml")
        assert params["profile"] == profile


def test_tiny_profile_overrides_merge_into_the_defaults(params_dir):
    default = load_params(params_dir / "params.yaml")
    edit(params_dir / "params.yaml", lambda d: d.update(profile="tiny"))
    tiny = load_params(params_dir / "params.yaml")
    assert tiny["gradient_study"]["repetitions"] < default["gradient_study"]["repetitions"]
    t_envs, d_envs = tiny["gradient_study"]["envs"], default["gradient_study"]["envs"]
    assert t_envs.keys() == d_envs.keys()
    assert t_envs["short_corridor"] == d_envs["short_corridor"]  # not overridden: kept
    # overridden keys of one env merge into it; the others are kept
    assert t_envs["garnet_d64"]["budgets"] != d_envs["garnet_d64"]["budgets"]
    assert t_envs["garnet_d64"]["n_features"] == d_envs["garnet_d64"]["n_features"] == 64


@pytest.mark.parametrize(
    "mutate, message",
    [
        (
            lambda d: d["gradient_study"].update(budgets=[4, -1]),
            r"gradient_study\.budgets\[1\]: must be an integer >= 1",
        ),
        (
            lambda d: d["gradient_study"].update(estimators=["reinforce", "nope"]),
            r"estimators\[1\]: must be one of .*reinforce_baseline",
        ),
        (lambda d: d["gradient_study"].update(repetitons=3), r"gradient_study\.repetitons: unknown key"),
        (lambda d: d.update(profile="huge"), r"profile: must be one of default, tiny, paper"),
        (
            lambda d: d["gradient_study"]["envs"]["short_corridor"].update(horizon=0),
            r"envs\.short_corridor\.horizon: must be an integer >= 1",
        ),
        (lambda d: d["gradient_study"]["envs"].update(bogus={"theta": [0]}), r"envs\.bogus\.mdp: must be one of"),
        (
            lambda d: d["gradient_study"]["envs"]["short_corridor"].update(colour=3),
            r"short_corridor\.colour: unknown key",
        ),
        (lambda d: d["gradient_study"].update(repetitions="many"), r"repetitions: must be an integer"),
        (lambda d: d.pop("seed"), r"seed: missing"),
        (
            lambda d: d["gradient_study"]["envs"]["short_corridor"].update(theta=[0.0]),
            r"short_corridor\.theta: must have 2 entries",
        ),
        (
            lambda d: d["gradient_study"]["envs"].update(
                g={"mdp": "garnet", "n_states": 3, "branching": 5, "theta": {"seed": 0, "scale": 1.0}}
            ),
            r"envs\.g: garnet: branching must be in \[1, n_states=3\]",
        ),
    ],
)
def test_bad_values_name_their_key(params_dir, mutate, message):
    edit(params_dir / "params.yaml", mutate)
    with pytest.raises(ParamsError, match=message):
        load_params(params_dir / "params.yaml")


def test_corrupt_params_file_is_named(params_dir):
    (params_dir / "params.yaml").write_text("gradient_study: [unclosed\n")
    with pytest.raises(ParamsError, match="params.yaml: not valid YAML"):
        load_params(params_dir / "params.yaml")


def test_missing_profile_file_is_named(params_dir):
    edit(params_dir / "params.yaml", lambda d: d.update(profile="tiny"))
    (params_dir / "experiments" / "profiles" / "tiny.yaml").unlink()
    with pytest.raises(ParamsError, match="tiny.yaml: file not found"):
        load_params(params_dir / "params.yaml")
