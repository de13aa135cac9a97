"""The params models: strict types, every field documented, and docs/params.schema.json generated from them."""

from pathlib import Path

import pytest

from pglab.config import ParamsError
from pglab.config.params import validate_section
from pglab.config.schema_json import render
from pglab.go.search.mcts import MCTSConfig

ROOT = Path(__file__).resolve().parents[1]

RL = {
    "iterations": 4,
    "games": 6,
    "lr": 0.001,
    "optimizer": "adam",
    "snapshot_every": 2,
    "eval_every": 4,
    "eval_games": 6,
    "final_eval_games": 12,
}


def test_the_committed_schema_is_generated_from_the_models():
    committed = (ROOT / "docs" / "params.schema.json").read_text(encoding="utf-8")
    assert committed == render(), "docs/params.schema.json is stale: run `pglab schema > docs/params.schema.json`"


def test_params_yaml_points_editors_at_the_schema():
    first = (ROOT / "params.yaml").read_text(encoding="utf-8").splitlines()[0]
    assert first == "# yaml-language-server: $schema=docs/params.schema.json"


def _undocumented(schema: dict) -> list[str]:
    defs = schema["$defs"]
    missing = []
    for owner, node in [("params", schema), *defs.items()]:
        for name, prop in node.get("properties", {}).items():
            ref = prop.get("$ref", "").rsplit("/", 1)[-1]
            if not prop.get("description") and not defs.get(ref, {}).get("description"):
                missing.append(f"{owner}.{name}")
    return missing


def test_every_field_has_a_description():
    import json

    schema = json.loads(render())
    assert len(schema["$defs"]) > 20
    assert _undocumented(schema) == []


@pytest.mark.parametrize(
    "key, value, message",
    [
        ("games", True, r"go_rl\.games: must be an integer >= 2, got True"),  # no bool for an int
        ("iterations", 2.0, r"go_rl\.iterations: must be an integer >= 1, got 2\.0"),
        ("lr", "0.1", r"go_rl\.lr: must be a number > 0\.0, got '0\.1'"),  # no string for a number
        ("lr", False, r"go_rl\.lr: must be a number > 0\.0, got False"),
        ("optimizer", "rmsprop", r"go_rl\.optimizer: must be one of adam, sgd, got 'rmsprop'"),
        ("games", 7, r"go_rl\.games: must be even \(half the games with each color\), got 7"),
        ("gamez", 8, r"go_rl\.gamez: unknown key; known keys: iterations, games, .*final_eval_games, got 8"),
    ],
)
def test_strict_types_name_the_key(key, value, message):
    with pytest.raises(ParamsError, match=message):
        validate_section("go_rl", {**RL, key: value})


def test_an_int_where_a_number_is_expected_becomes_a_float():
    section = validate_section("go_rl", {**RL, "lr": 1})
    assert section["lr"] == 1.0 and isinstance(section["lr"], float)


def test_params_yaml_writes_every_value_but_code_gets_the_defaults():
    with pytest.raises(ParamsError, match=r"go_rl\.eval_games: missing \(required\)"):
        validate_section("go_rl", {k: v for k, v in RL.items() if k != "eval_games"})
    assert MCTSConfig(simulations=7).c_puct == 5.0


def test_library_configs_reject_what_params_would():
    with pytest.raises(ValueError, match="simulations"):
        MCTSConfig(simulations=0)
    with pytest.raises(ValueError, match="unknown key"):
        MCTSConfig(simulation=7)


def test_a_config_in_a_units_arguments_is_fingerprinted_by_its_values():
    """Not by pickling the model: its bytes hold the set of given fields, ordered by the process's hashing."""
    from pglab.gait.evaluate import EvalConfig
    from pglab.units import _canonical

    given = EvalConfig(duration=1.0, settle=0.4, ramp=0.2)
    same = EvalConfig(ramp=0.2, settle=0.4, duration=1.0, timestep=0.004)
    assert _canonical(given) == _canonical(same) == ("EvalConfig", _canonical(dict(vars(given))))
