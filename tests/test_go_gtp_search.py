"""``pglab go gtp --agent mcts`` plays go_eval's search: its settings and checkpoints, flags over them, clocks."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
import yaml

from pglab.cli import _gtp_params
from pglab.go.models.checkpoint import save_checkpoint
from pglab.go.models.networks import PolicyNet, ValueNet
from pglab.go.models.rollout_numpy import RolloutPolicy
from pglab.go.play import gtp_engine
from pglab.go.play.gtp_search import CLOCKED_SIMULATIONS
from pglab.go.play.tournament import make_agent, setup_from_params
from pglab.go.search.evaluators import CompiledRolloutEvaluator
from pglab.go.search.mcts import MCTS, MCTSConfig

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"


@pytest.fixture()
def project(tmp_path):
    """A params.yaml with the repository's go_eval section, its checkpoints small 5x5 networks under tmp_path."""
    torch.manual_seed(0)
    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    params["profile"] = "default"
    paths = params["go_eval"]["checkpoints"]
    nets = {
        "sl": PolicyNet(board_size=5, filters=4, layers=2),
        "rl": PolicyNet(board_size=5, filters=4, layers=2),
        "value": ValueNet(board_size=5, filters=4, layers=2, hidden=8, colour_plane=True),
        "rollout": RolloutPolicy(),
    }
    for key, net in nets.items():
        (tmp_path / paths[key]).parent.mkdir(parents=True, exist_ok=True)
        save_checkpoint(tmp_path / paths[key], net)
    params["go_expert_data"]["board_size"] = 5
    params["go_expert_data"]["komi"] = 0.5
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(params))
    return tmp_path, params


def engine_for(project_dir: Path, *flags: str) -> gtp_engine.GtpEngine:
    args = gtp_engine.build_parser().parse_args(["--agent", "mcts", *flags])
    return gtp_engine.build_engine(args, _gtp_params(str(project_dir / "params.yaml")), str(project_dir))


def test_the_engine_builds_go_evals_search_with_its_settings_and_checkpoints(project):
    root, params = project
    engine = engine_for(root)
    search = engine.agent.mcts
    assert search.config == MCTSConfig(**params["go_eval"]["mcts"])
    assert isinstance(search.evaluator.rollout, CompiledRolloutEvaluator) and search.evaluator.lam == 0.5
    # the tournament's own entrant is the same search
    setup = setup_from_params(params["go_eval"], 5, 0.5, root)
    entrant = make_agent(setup.for_game(_job("mcts_lambda_0.5")), "mcts_lambda_0.5", 0).mcts
    assert entrant.config == search.config
    assert type(entrant.evaluator.rollout) is type(search.evaluator.rollout)
    assert entrant.evaluator.value is not None and search.evaluator.value is not None
    assert engine.komi == 0.5 and engine.board_size == 5


def _job(name: str):
    from pglab.go.play.tournament import Job

    return Job(0, name, "gnugo_l1", 1)


def test_a_flag_replaces_one_setting_and_leaves_the_others(project):
    root, params = project
    engine = engine_for(root, "--simulations", "17", "--lam", "1")
    config = engine.agent.mcts.config
    expected = MCTSConfig(**{**params["go_eval"]["mcts"], "simulations": 17})
    assert config == expected
    assert engine.agent.mcts.evaluator.lam == 1.0 and engine.agent.name == "mcts_lambda_1"


def test_a_komi_command_rebuilds_the_search_for_the_new_rules(project):
    root, _ = project
    engine = engine_for(root, "--simulations", "8")
    before = engine.agent.agent
    assert engine.handle("komi 6.5").startswith("=")
    assert engine.handle("genmove b").startswith("= ")
    assert engine.agent.agent is not before and engine.agent.rules == (5, 6.5)


def _record_budgets(monkeypatch) -> list[tuple[int, float]]:
    seen: list[tuple[int, float]] = []
    search = MCTS.search

    def recording(self, state):
        seen.append((self.config.simulations, self.config.max_seconds))
        return search(self, state)

    monkeypatch.setattr(MCTS, "search", recording)
    return seen


def test_seconds_per_move_clocks_the_search_and_restores_the_fixed_count(project, monkeypatch):
    root, params = project
    seen = _record_budgets(monkeypatch)
    engine = engine_for(root, "--seconds-per-move", "0.05")
    assert engine.handle("genmove b").startswith("= ")
    assert seen == [(CLOCKED_SIMULATIONS, 0.05)]
    assert (engine.agent.mcts.config.simulations, engine.agent.mcts.config.max_seconds) == (
        params["go_eval"]["mcts"]["simulations"],
        0.0,
    )
    capped = engine_for(root, "--seconds-per-move", "0.05", "--simulations", "9")
    capped.handle("genmove b")
    assert seen[-1] == (9, 0.05)


def test_gtp_time_settings_clock_the_search_with_use_time(project, monkeypatch):
    root, params = project
    seen = _record_budgets(monkeypatch)
    engine = engine_for(root, "--use-time")
    engine.handle("genmove b")  # no clock yet: go_eval's fixed simulations
    assert engine.handle("time_settings 0 1 1").startswith("=")
    engine.handle("genmove w")  # byo-yomi: 1 s for 1 stone -> 0.8 * 1 - 0.05 s
    assert seen == [(params["go_eval"]["mcts"]["simulations"], 0.0), (CLOCKED_SIMULATIONS, pytest.approx(0.75))]


@pytest.mark.parametrize(
    "flags, edit, named",
    [
        (["--simulations", "0"], None, "--simulations"),
        (["--batch-size", "-1"], None, "--batch-size"),
        (["--seconds-per-move", "0"], None, "--seconds-per-move"),
        (["--lam", "2"], None, "--lam"),
        ([], ("batch_size", 0), "go_eval.mcts.batch_size"),
    ],
)
def test_a_bad_setting_is_one_line_naming_its_flag_or_key(project, flags, edit, named):
    root, params = project
    if edit is not None:
        params["go_eval"]["mcts"][edit[0]] = edit[1]
        (root / "params.yaml").write_text(yaml.safe_dump(params))
    with pytest.raises(ValueError, match=named.replace(".", r"\.")):
        engine_for(root, *flags)


def test_a_missing_go_eval_checkpoint_names_its_key(project):
    root, params = project
    (root / params["go_eval"]["checkpoints"]["value"]).unlink()
    with pytest.raises(ValueError, match=r"go_eval\.checkpoints\.value = .* does not exist"):
        engine_for(root)


COUNT_COMPILATIONS = """
import io, json, sys
from numba.core import event

compiled = []


class Count(event.Listener):
    def on_start(self, ev):
        compiled.append(ev.data["dispatcher"].py_func.__qualname__)

    def on_end(self, ev):
        pass


event.register("numba:compile", Count())

import numba


@numba.njit  # no cache: compiled by every start, so the count is seen to count
def uncached_probe(x):
    return x + 1


uncached_probe(1)
from pglab.cli import _gtp_params
from pglab.go.play import gtp_engine

args = gtp_engine.build_parser().parse_args(["--agent", "mcts", "--simulations", "32"])
engine = gtp_engine.build_engine(args, _gtp_params("params.yaml"), ".")
out = io.StringIO()
engine.serve(io.StringIO("genmove b\\ngenmove w\\nquit\\n"), out)
print(json.dumps({"compiled": compiled, "answers": out.getvalue().split()}))
"""


@pytest.mark.slow  # two engine starts (the first compiles the kernels if no test or stage has yet: ≈ 1 CPU-minute)
def test_a_second_start_compiles_no_kernel(project):
    """numba's cache (``cache=True`` on every kernel): the second engine process loads them all, compiling none.

    Both starts use the cache every run of the checkout uses (numba's, beside the sources): the first fills it
    unless an earlier test or stage already did, so the suite compiles the kernels once, not once more here.  An
    uncached probe kernel, compiled by each start, shows that the count sees a compilation."""
    root, _ = project
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"} | {"PYTHONPATH": str(SRC)}

    def start() -> dict:
        done = subprocess.run(
            [sys.executable, "-c", COUNT_COMPILATIONS], cwd=root, env=env, capture_output=True, text=True, timeout=900
        )
        assert done.returncode == 0, done.stderr[-2000:]
        return json.loads(done.stdout.strip().splitlines()[-1])

    first, second = start(), start()
    assert "uncached_probe" in first["compiled"]
    assert second["compiled"] == ["uncached_probe"], second["compiled"]
    assert second["answers"][:1] == ["="]
