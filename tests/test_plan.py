"""pglab plan: unit counts from params, costs from the last tracked run, wall time on N workers."""

import json
import shutil
from pathlib import Path

import pytest
import yaml

from pglab.cli import main
from pglab.plan import STAGES, StagePlan, plan
from pglab.units import StageWork

ROOT = Path(__file__).resolve().parents[1]


def test_one_wave_takes_total_work_over_workers_but_never_less_than_its_longest_unit():
    sp = StagePlan("s", StageWork({"cell": 100}), cost_by_kind={"cell": 2.0}, serial_seconds=5.0, measured="x")
    assert sp.seconds(2) == pytest.approx(5 + 100 * 2 / 2)
    assert sp.seconds(1000) == pytest.approx(5 + 2.0)  # one unit is the floor of a wave


def test_waves_and_serial_kinds_run_in_sequence():
    work = StageWork({"selfplay": 40, "update": 10}, waves=10, serial_kinds=("update",))
    sp = StagePlan("go_rl", work, cost_by_kind={"selfplay": 1.0, "update": 0.5}, measured="x")
    # 10 waves of 4 selfplay units on 2 workers (2 s each) + 10 updates of 0.5 s in the driver
    assert sp.seconds(2) == pytest.approx(10 * 2.0 + 10 * 0.5)
    assert sp.seconds(64) == pytest.approx(10 * 1.0 + 10 * 0.5)
    assert StagePlan("go_rl", work, cost_by_kind={"selfplay": 1.0}).seconds(2) is None  # update unmeasured


def test_costs_come_from_the_last_run_and_scale_with_unit_size(tmp_path):
    for name in ("params.yaml", "experiments/profiles/tiny.yaml", "experiments/profiles/paper.yaml"):
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(ROOT / name, tmp_path / name)
    (tmp_path / "results").mkdir()
    run = {
        "profile": "default",
        "wall_time_s": 110.0,
        "workers": 2,
        "units": {"seconds_by_kind": {"cell": 149 * 1.2}, "computed_by_kind": {"cell": 149}},
    }
    (tmp_path / "results" / "gradient_study.json").write_text(json.dumps({"run": run}))
    default = {p.stage: p for p in plan(tmp_path / "params.yaml", "default", tmp_path)}["gradient_study"]
    assert default.cost_by_kind["cell"] == pytest.approx(1.2)
    assert default.serial_seconds == pytest.approx(110 - 149 * 1.2 / 2)
    paper = {p.stage: p for p in plan(tmp_path / "params.yaml", "paper", tmp_path)}["gradient_study"]
    ratio = paper.work.size_by_kind["cell"] / default.work.size_by_kind["cell"]
    assert ratio > 1 and paper.cost_by_kind["cell"] == pytest.approx(1.2 * ratio)
    assert paper.units > default.units


def test_the_command_prints_every_stage_for_each_worker_count(capsys):
    assert main(["plan", "--params", str(ROOT / "params.yaml"), "--profile", "paper", "--workers", "2", "16"]) == 0
    out = capsys.readouterr().out
    for stage in ("gradient_study", "learning", "gait", "go_expert_data", "go_rl", "go_value", "go_eval", "total"):
        assert stage in out
    assert "2 workers" in out and "16 workers" in out
    assert main(["plan", "--workers", "0"]) == 2


def test_the_stage_list_is_dvc_yaml_s_in_its_order():
    """pglab.plan.STAGES, which the report driver and the tests read, is dvc.yaml's list of stages."""
    stages = yaml.safe_load((Path(__file__).resolve().parents[1] / "dvc.yaml").read_text())["stages"]
    assert list(STAGES) == list(stages)


def test_go_sl_scales_its_measured_time_to_the_profile_under_its_time_cap(tmp_path):
    """A run that measured 172 s is planned at 172 s in its own profile (not at its 1200 s cap), and in the
    paper profile at 172 s times the work's ratio (epochs x games x net size), or the cap if that is less."""
    for name in ("params.yaml", "experiments/profiles/tiny.yaml", "experiments/profiles/paper.yaml"):
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(ROOT / name, tmp_path / name)
    (tmp_path / "results").mkdir()
    run = {"profile": "default", "wall_time_s": 172.0, "workers": 2, "units": {}}
    (tmp_path / "results" / "go_sl.json").write_text(json.dumps({"run": run}))
    default = {p.stage: p for p in plan(tmp_path / "params.yaml", "default", tmp_path)}["go_sl"]
    assert default.serial_seconds == pytest.approx(172.0)
    paper = {p.stage: p for p in plan(tmp_path / "params.yaml", "paper", tmp_path)}["go_sl"]
    from pglab.config import load_params

    def work(profile: str) -> float:
        params = load_params(tmp_path / "params.yaml", profile=profile)
        sl, expert = params["go_sl"]["sl"], params["go_expert_data"]
        return sl["epochs"] * expert["n_games"] * sl["filters"] ** 2 * sl["layers"], sl["max_seconds"]

    (paper_work, cap), (default_work, _) = work("paper"), work("default")
    assert paper.serial_seconds == pytest.approx(min(172.0 * paper_work / default_work, cap))
    assert paper_work > default_work  # the paper profile trains more: the scale is not 1
