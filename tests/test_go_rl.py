"""AlphaGo phases 2-3 (go_rl, go_value): pool sampler, REINFORCE gradient, value-data scheme, resume, tiny stages."""

from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from stage_driver import metrics, run_driver, save_params

from pglab.config import ParamsError, load_params
from pglab.config.load import deep_merge
from pglab.go.models.checkpoint import load_checkpoint, load_model, save_checkpoint
from pglab.go.models.features import num_planes
from pglab.go.models.networks import PolicyNet, ValueNet
from pglab.go.training.opponent_pool import OpponentPool
from pglab.go.training.rl import play_match, reinforce_loss, score
from pglab.go.training.rl_params import RLConfig
from pglab.go.training.rl_selfplay import RANDOM, game_results, live_steps, outcome_for_mover
from pglab.go.training.rl_units import SelfPlayTraining, train
from pglab.go.training.value_data import all_positions, concatenate, first_positions, one_per_game, play_scheme_batch

ROOT = Path(__file__).resolve().parents[1]
N, KOMI = 7, 5.5


def tiny_net(seed=0, board_size=N):
    torch.manual_seed(seed)
    return PolicyNet(board_size=board_size, in_planes=num_planes(4), filters=8, layers=3).eval()


# ------------------------------------------------------------------ the pool
def test_pool_samples_uniformly_and_keeps_copies():
    pool, net = OpponentPool(), tiny_net()
    for it in (0, 5, 10):
        pool.add(net, it)
        with torch.no_grad():
            net.point_bias += 1.0  # a later change must not reach the stored snapshot
    assert [float(s["point_bias"][0]) for s in pool.snapshots] == [0.0, 1.0, 2.0]
    rng = np.random.default_rng(0)
    n = 6000
    counts = np.bincount([pool.sample(rng) for _ in range(n)], minlength=3)
    se = np.sqrt(n * (1 / 3) * (2 / 3))
    assert np.all(np.abs(counts - n / 3) < 4 * se), counts
    restored = OpponentPool()
    restored.load_state_dict(pool.state_dict())
    assert restored.iterations == [0, 5, 10]
    assert float(restored.load_into(2, tiny_net(1)).point_bias[0]) == 2.0
    with pytest.raises(ValueError, match="empty"):
        OpponentPool().sample(rng)


def run_serially(units, desc):
    from pglab.executor.serial import SerialExecutor
    from pglab.units import run_units

    return run_units(units, SerialExecutor(), None)


def test_training_adds_a_snapshot_every_k_iterations(tmp_path):
    sl_path = save_checkpoint(tmp_path / "sl.pt", tiny_net(), meta={})
    cfg = RLConfig(iterations=4, games=2, snapshot_every=2, eval_every=4, eval_games=2)
    tr = SelfPlayTraining(tiny_net(), cfg, N, KOMI, sl_path, final_games=2)
    from pglab.executor import Executor

    records, evals = [], []
    final = train(tr, run_serially, Executor(1).share, records.append, evals.append)
    assert [r["pool_size"] for r in records] == [1, 2, 2, 3] and tr.pool.iterations == [0, 2, 4]
    assert [e["iteration"] for e in evals] == [0, 4] and final["games"] == 2
    assert all(r["opponent"] in (0, 2) for r in records) and records[0]["opponent"] == 0
    # rho moved away from sigma, and the snapshot at 2 is rho_2, not a later one
    assert not np.array_equal(tr.rho["point_bias"], tiny_net().state_dict()["point_bias"].numpy())
    assert not np.array_equal(tr.pool.snapshots[1]["point_bias"], tr.rho["point_bias"])


# --------------------------------------------------- self-play and REINFORCE
def test_selfplay_games_finish_and_z_is_for_the_player_to_move():
    a, b = tiny_net(0), tiny_net(1)
    td, color, winner = play_match(a, b, 6, N, KOMI, seed=3)
    live = live_steps(td)
    _, length = game_results(td)
    assert torch.equal(live.sum(1), length) and bool((length > 0).all())
    assert set(winner.tolist()) <= {-1, 1}
    z = outcome_for_mover(td, winner)
    idx = torch.arange(6)
    last = length - 1
    # the last mover's z is the sign of the env's terminal reward (its z)
    assert torch.equal(z[idx, last], torch.sign(td["next", "reward"][idx, last, 0]))
    # a is the actor 0 exactly when its color is to move
    own = (td["to_play"][..., 0].to(torch.int64) == color[:, None]) & live
    assert torch.equal(own, (td["actor"] == 0) & live)
    assert score(color, winner) == float((winner == color).sum())


def test_selfplay_planes_equal_the_sl_agents_planes():
    """Mover-view boards with to_play = BLACK give p_sigma's planes of the true board and color.

    go_eval relies on it."""
    from pglab.go.models.features import encode_batch
    from pglab.go.rules.board import board_from_state, make_game, to_play
    from pglab.go.training.rl_selfplay import planes_of

    game, rng, checked = make_game(N, KOMI), np.random.default_rng(0), 0
    for _ in range(40):
        s = game.new_initial_state()
        for _ in range(int(rng.integers(1, 40))):
            if not s.is_terminal():
                s.apply_action(int(rng.choice(s.legal_actions())))
        if s.is_terminal():
            continue
        board, color = board_from_state(s, N), to_play(s)
        hist = np.array((s.history()[::-1] + [-1] * 4)[:4])[None]
        legal = np.array(s.legal_actions_mask(), bool)[None]
        ours = planes_of((board * color)[None], hist, legal, 4)
        assert np.array_equal(ours, encode_batch(board[None], color, hist, legal, 4))
        checked += 1
    assert checked > 20


def test_reinforce_loss_gradient_is_z_times_grad_log_p():
    net = tiny_net()
    td, color, winner = play_match(net, tiny_net(1), 4, N, KOMI, seed=1)
    own = live_steps(td) & (td["actor"] == 0)
    z = outcome_for_mover(td, winner)[own]
    planes, mask, action = td["planes"][own], td["mask"][own], td["action"][own]
    from tensordict import TensorDict

    batch = TensorDict(
        {"planes": planes, "mask": mask, "action": action, "advantage": z[:, None], "value_target": z[:, None]},
        batch_size=[len(z)],
    )
    net.zero_grad()
    reinforce_loss(net)(batch)["loss_actor"].backward()
    got = net.point_bias.grad.clone()
    net.zero_grad()
    logp = torch.log_softmax(net(planes.float()).masked_fill(~mask, float("-inf")), 1)
    (-(z * logp[torch.arange(len(z)), action]).mean()).backward()
    torch.testing.assert_close(got, net.point_bias.grad)


# ---------------------------------------------------------------- value data
def test_value_scheme_plays_sigma_then_random_then_rho():
    rho, sigma = tiny_net(0), tiny_net(1)
    td, u, _ = play_scheme_batch(rho, sigma, 8, N, KOMI, u_max=10, seed=0)
    live = live_steps(td)
    for i in range(8):
        ply = td["ply"][i, :, 0]
        actors = td["actor"][i][live[i]]
        plies = ply[live[i]]
        assert torch.equal(plies, torch.arange(len(plies)))  # one move per step from the empty board
        expected = torch.where(plies < u[i] - 1, 1, torch.where(plies == u[i] - 1, RANDOM, 0))
        assert torch.equal(actors, expected)


def test_value_data_takes_exactly_one_position_per_game():
    rho, sigma = tiny_net(0), tiny_net(1)
    s = one_per_game(rho, sigma, 20, N, KOMI, u_max=12, seed=0, first_game=40)
    assert len(s) + s.dropped == 20 and s.games_played == 20
    assert len(np.unique(s.game)) == len(s) and np.all((s.game >= 40) & (s.game < 60))  # one position per game
    assert np.all((s.ply >= 1) & (s.ply <= 12)) and set(np.unique(s.z)) <= {-1.0, 1.0}
    # the position is s_{U+1}: U stones or fewer (captures) on the board, planes 0/1 = own/opponent stones
    stones = s.planes[:, 0].sum((1, 2)) + s.planes[:, 1].sum((1, 2))
    assert np.all(stones <= s.ply) and np.all(stones >= 1)


def test_all_positions_chunks_cut_in_game_order():
    rho, sigma = tiny_net(0), tiny_net(1)
    chunks = [all_positions(rho, sigma, 3, N, KOMI, u_max=12, seed=c, first_game=3 * c) for c in range(2)]
    whole = concatenate(chunks)
    assert whole.games_played == 6 and list(np.unique(whole.game)) == list(range(6))
    for g in range(6):  # every position of every game, in order
        assert np.array_equal(whole.ply[whole.game == g], np.arange(int((whole.game == g).sum())))
    n = int((whole.game <= 2).sum()) + 2  # all of games 0..2, two positions of game 3
    contrast = first_positions(whole, n)
    assert len(contrast) == n and contrast.info["games_used"] == 4
    assert np.array_equal(contrast.game, whole.game[:n]) and np.array_equal(contrast.planes, whole.planes[:n])
    with pytest.raises(ValueError, match="play more games"):
        first_positions(whole, len(whole) + 1)
    train, test = contrast.split_by_game(0.25, seed=0)
    assert set(train.game).isdisjoint(test.game) and len(train) + len(test) == n


# ------------------------------------------------------------ the noise floor
def test_floor_estimator_is_unbiased_for_one_minus_v_star_squared():
    from pglab.go.training.value_floor import floor_terms

    rng = np.random.default_rng(0)
    v_star = rng.uniform(-0.9, 0.9, size=4000)  # known expected outcomes of 4000 positions
    target = float(np.mean(1 - v_star**2))
    for m in (2, 5, 32):
        z = np.where(rng.random((len(v_star), m)) < (1 + v_star[:, None]) / 2, 1, -1)
        f = floor_terms(z)
        se = f.std(ddof=1) / np.sqrt(len(f))
        assert abs(f.mean() - target) < 4 * se, m
    # the plug-in 1 - v_hat^2 is biased low by (1 - v*^2) / M: visible at M = 2
    z = np.where(rng.random((len(v_star), 2)) < (1 + v_star[:, None]) / 2, 1, -1)
    plug_in = 1 - z.mean(1) ** 2
    assert target - plug_in.mean() > 4 * plug_in.std(ddof=1) / np.sqrt(len(plug_in))


def test_floor_with_two_continuations_is_two_when_they_differ_and_zero_when_they_agree():
    from pglab.go.training.value_floor import floor_terms, noise_floor

    assert floor_terms(np.array([[1, -1], [1, 1], [-1, -1]])).tolist() == [2.0, 0.0, 0.0]
    with pytest.raises(ValueError, match="at least 2 continuations"):
        floor_terms(np.array([[1], [-1]]))
    fl = noise_floor(np.array([[1, -1], [1, 1]]))
    assert fl["value"] == 1.0 and fl["n"] == 2 and fl["continuations"] == 2 and fl["lo"] < 1.0 < fl["hi"]


def test_continuations_start_from_the_recorded_position():
    from pglab.go.training.value_floor import ContinuationEnv, continuations

    torch.manual_seed(0)
    net = tiny_net()
    s = one_per_game(net, net, 6, N, KOMI, 6, seed=3)
    env = ContinuationEnv(s.moves[:2], N, KOMI)
    td = env.reset()
    assert td["ply"][:, 0].tolist() == s.ply[:2].tolist() and td["to_play"][:, 0].tolist() == s.to_play[:2].tolist()
    z = continuations(net, s.moves[:2], 3, N, KOMI, seed=1)
    assert z.shape == (2, 3) and set(np.unique(z)) <= {-1, 1}
    assert np.array_equal(z, continuations(net, s.moves[:2], 3, N, KOMI, seed=1))  # seeded


# ------------------------------------------------------------------- stages
def write_params(directory: Path) -> Path:
    raw = yaml.safe_load((ROOT / "params.yaml").read_text())
    params = deep_merge(raw, yaml.safe_load((ROOT / "experiments" / "profiles" / "tiny.yaml").read_text()))
    params["profile"] = "default"
    path = save_params(directory, params)
    assert params["go_expert_data"]["board_size"] == N
    # p_sigma of the tiny profile's size (untrained: these tests check the machinery, not the play)
    torch.manual_seed(0)
    sl = PolicyNet(
        board_size=N,
        in_planes=num_planes(4),
        filters=params["go_sl"]["sl"]["filters"],
        layers=params["go_sl"]["sl"]["layers"],
    )
    save_checkpoint(directory / "data" / "go" / "sl" / "sl_policy.pt", sl, meta={"stage": "test"})
    return path


@pytest.fixture(scope="module")
def stages(tmp_path_factory):
    d = tmp_path_factory.mktemp("go_rl")
    write_params(d)
    assert run_driver("go_rl", d) == 0
    assert run_driver("go_value", d) == 0
    return d


@pytest.mark.slow  # runs the go_rl and go_value stages (a module fixture)
def test_rl_stage_writes_a_loadable_policy_and_winrates_with_cis(stages):
    m = metrics(stages, "go_rl")
    head = m["headline"]
    assert head["rl_vs_sl_ci_low"] <= head["rl_vs_sl_winrate"] <= head["rl_vs_sl_ci_high"]
    # iteration 0 plays p_rho = p_sigma against p_sigma: the headline's initial win rate is that evaluation's
    assert m["results"]["evaluations"][0]["iteration"] == 0
    assert head["initial_vs_sl_winrate"] == m["results"]["evaluations"][0]["winrate"]
    assert head["paper"]["rl_vs_sl_winrate"] == 0.80  # Silver et al. 2016, "Reinforcement learning of policy networks"
    p = load_params(stages / "params.yaml")["go_rl"]
    assert head["iterations"] == p["iterations"] and head["pool_size"] == 1 + p["iterations"] // p["snapshot_every"]
    evals = m["results"]["evaluations"]
    assert [e["iteration"] for e in evals] == sorted(
        {0, *range(p["eval_every"], p["iterations"] + 1, p["eval_every"]), p["iterations"]}
    )
    rho = load_model(stages / "data" / "go" / "rl" / "rl_policy.pt", "policy")
    sigma = load_model(stages / "data" / "go" / "sl" / "sl_policy.pt", "policy")
    assert rho.config == sigma.config
    assert any(not torch.equal(a, b) for a, b in zip(rho.state_dict().values(), sigma.state_dict().values()))
    assert m["run"]["selfplay_games_per_second"] > 0
    rows = (stages / "plots" / "go_rl" / "winrate.csv").read_text().splitlines()
    assert rows[0].startswith("iteration,winrate,ci_low,ci_high") and len(rows) == 1 + len(evals)


@pytest.mark.slow  # runs the go_rl and go_value stages (a module fixture)
def test_value_stage_writes_both_datasets_and_the_value_net(stages):
    head = metrics(stages, "go_value")["headline"]
    for name in ("one_per_game", "all_positions"):
        for split in ("train", "test"):
            v = head[f"value_mse_{split}_{name}"]
            v = v["value"] if isinstance(v, dict) else v  # the one-per-game test MSE carries its CI
            lo, hi = head["value_mse_ci"][name][split]
            # (no range check: a tanh output's squared error against z = +-1 lies in [0, 4] for any net)
            if name == "one_per_game" or lo is not None:  # a clustered CI needs >= 2 games (JSON null otherwise)
                assert lo <= v <= hi
    assert head["games_all_positions"] < head["games_one_per_game"]
    for key in (
        "value_mse_floor",
        "value_mse_test_one_per_game",
        "value_mse_constant",
        "value_mse_excess_over_floor",
        "value_mse_gain_over_constant",
    ):
        iv = head[key]
        assert set(iv) == {"value", "lo", "hi", "n"} and iv["lo"] <= iv["value"] <= iv["hi"], key
    p = load_params(stages / "params.yaml")["go_value"]
    assert (
        head["value_mse_floor"]["n"] == p["floor"]["positions"]
        and head["floor_continuations"] == p["floor"]["continuations"]
    )
    gain, net, const = (
        head[k]["value"] for k in ("value_mse_gain_over_constant", "value_mse_test_one_per_game", "value_mse_constant")
    )
    assert gain == pytest.approx(net - const)  # paired on the same test positions
    curve = (stages / "plots" / "go_value" / "mse_vs_games.csv").read_text().splitlines()
    assert curve[0] == "games,mse,lo,hi" and len(curve) >= 1 + 4
    games = [int(r.split(",")[0]) for r in curve[1:]]
    train_games = metrics(stages, "go_value")["results"]["datasets"]["one_per_game"]["positions_train"]
    assert games == sorted(set(games)) and games[-1] == train_games  # nested subsets, then all of them
    ck = load_checkpoint(stages / "data" / "go" / "value" / "value_net.pt", "value")
    assert ck["meta"]["perspective"] == "player to move" and ck["meta"]["dataset"] == "one_per_game"
    assert isinstance(load_model(stages / "data" / "go" / "value" / "value_net.pt"), ValueNet)
    rows = (stages / "plots" / "go_value" / "mse.csv").read_text().splitlines()
    epochs = load_params(stages / "params.yaml")["go_value"]["train"]["epochs"]
    assert rows[0].startswith("dataset,epoch,train_mse,test_mse") and len(rows) == 1 + 2 * epochs


@pytest.mark.slow  # runs the go_rl and go_value stages (a module fixture)
def test_value_stage_logs_a_child_run_per_dataset(stages):
    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=f"sqlite:///{stages / 'mlflow.db'}")
    exp = client.get_experiment_by_name("go_value")
    runs = client.search_runs([exp.experiment_id], filter_string="tags.`pglab.role` = 'child'")
    assert {r.info.run_name for r in runs} == {"one_per_game", "all_positions"}
    for r in runs:
        assert {"go/value_mse_train", "go/value_mse_test"} <= set(r.data.metrics)
    rl = client.get_experiment_by_name("go_rl")
    parent = client.search_runs([rl.experiment_id])[0]
    assert (
        len(client.get_metric_history(parent.info.run_id, "go/loss"))
        == load_params(stages / "params.yaml")["go_rl"]["iterations"]
    )


# slow: an integration test (two go_rl runs, the first interrupted); make test runs it
@pytest.mark.slow
def test_interrupted_rl_run_resumes_to_the_same_metrics(stages, tmp_path, monkeypatch):
    write_params(tmp_path)
    calls = {"n": 0}
    real_apply = SelfPlayTraining.apply_update

    def killed_after_two(self, update):
        if calls["n"] == 2:
            raise KeyboardInterrupt("simulated kill")  # update/0002 is stored, not yet applied
        calls["n"] += 1
        return real_apply(self, update)

    monkeypatch.setattr(SelfPlayTraining, "apply_update", killed_after_two)
    with pytest.raises(KeyboardInterrupt, match="simulated kill"):
        run_driver("go_rl", tmp_path)
    units = tmp_path / "data" / "go" / "rl" / "units"
    assert any(p.name.startswith("update_0002") for p in units.iterdir())
    assert not (tmp_path / "metrics" / "go_rl").exists()
    monkeypatch.setattr(SelfPlayTraining, "apply_update", real_apply)
    assert run_driver("go_rl", tmp_path) == 0
    resumed, clean = metrics(tmp_path, "go_rl"), metrics(stages, "go_rl")
    assert resumed["run"]["resumed"] and resumed["run"]["resumed_at_iteration"] == 3
    assert resumed["run"]["units"]["computed_by_kind"]["update"] == 1  # only update/0003 was left
    assert resumed["headline"] == clean["headline"] and resumed["results"] == clean["results"]
    # a finished run drops the per-iteration chain and keeps the final evaluation
    assert units.is_dir() and all(p.name.startswith("eval_final_") for p in units.iterdir())


def test_bad_rl_param_fails_naming_the_key(tmp_path, capsys):
    path = write_params(tmp_path)
    params = yaml.safe_load(path.read_text())
    params["go_rl"]["games"] = 7
    path.write_text(yaml.safe_dump(params, sort_keys=False))
    with pytest.raises(ParamsError, match="go_rl.games"):
        load_params(path)
    assert run_driver("go_rl", tmp_path) == 2
    assert "go_rl.games" in capsys.readouterr().err
    assert not (tmp_path / "metrics").exists()


@pytest.mark.slow  # runs the go_rl and go_value stages (a module fixture)
def test_report_section_renders_from_tracked_outputs(stages):
    from pglab.report.build import load_tracked
    from pglab.report.go_rl_section import go_rl_section

    section = go_rl_section(load_tracked(stages, ["go_rl", "go_value"]))
    assert section is not None and len(section.figures) == 3 and len(section.tables[0].rows) == 3 + 5
    # Silver et al. 2016: p_rho won more than 80% of its games against p_sigma ("Reinforcement learning of
    # policy networks"); v_theta reached an MSE of 0.226 on its training set, 0.234 on its test set, one
    # position per game ("Reinforcement learning of value networks")
    assert "80%" in section.figures[0].caption and "0.226" in section.figures[1].caption
    head = metrics(stages, "go_rl")["headline"]
    assert f"{head['rl_vs_sl_winrate']:.1%}" in section.intro
    # the ablation: one row per variant the stage measured, v_theta's own paired difference a dash
    ablation = metrics(stages, "go_value")["results"]["ablation"]
    assert [row["variant"] for row in ablation] == ["v_theta", "no_ownership", "symmetric", "half_games", "constant"]
    table = section.tables[1]
    assert len(table.rows) == len(ablation) and table.rows[0][2] == "—"
    assert table.rows[1][1] == f"{ablation[1]['mse_test']['value']:.3f} [{ablation[1]['mse_test']['lo']:.3f}, " + (
        f"{ablation[1]['mse_test']['hi']:.3f}]"
    )


# ------------------------------------------------- executors and planned work
def _run_both_stages(directory: Path, monkeypatch, backend: str, workers: str) -> dict:
    import pglab.go.training.rl_units as rl_stage

    path = write_params(directory)
    params = yaml.safe_load(path.read_text())
    params["go_value"]["batch"] = 25  # 4 one-per-game chunks of the tiny 100 games
    path.write_text(yaml.safe_dump(params, sort_keys=False))
    monkeypatch.setattr(rl_stage, "GAMES_PER_CHUNK", 2)  # several chunks per iteration (planned in this process)
    monkeypatch.setenv("PGLAB_EXECUTOR", backend)
    monkeypatch.setenv("PGLAB_WORKERS", workers)
    assert run_driver("go_rl", directory) == 0
    assert run_driver("go_value", directory) == 0
    return {stage: metrics(directory, stage) for stage in ("go_rl", "go_value")}


@pytest.mark.slow
def test_serial_and_two_processes_give_the_same_metrics(tmp_path, monkeypatch):
    serial = _run_both_stages(tmp_path / "serial", monkeypatch, "serial", "1")
    pooled = _run_both_stages(tmp_path / "processes", monkeypatch, "processes", "2")
    for stage in ("go_rl", "go_value"):
        assert serial[stage]["run"]["executor"] == "serial" and pooled[stage]["run"]["executor"] == "processes"
        assert serial[stage]["headline"] == pooled[stage]["headline"], stage
        assert serial[stage]["results"] == pooled[stage]["results"], stage
    units = serial["go_rl"]["run"]["units"]["computed_by_kind"]
    assert units["selfplay"] == 4 * 3 and units["update"] == 4  # 6 games a iteration in chunks of 2
    assert serial["go_value"]["run"]["units"]["computed_by_kind"]["one_per_game"] == 4
    # a rerun of go_value with the same params and checkpoints recomputes nothing
    assert run_driver("go_value", tmp_path / "processes") == 0
    again = metrics(tmp_path / "processes", "go_value")
    assert again["run"]["units"]["computed"] == 0 and again["headline"] == pooled["go_value"]["headline"]


def test_work_counts_the_units_the_stages_plan(tmp_path):
    from pglab.go.training import rl_units as rl_stage
    from pglab.go.training import value_units as value_stage

    write_params(tmp_path)
    params = load_params(tmp_path / "params.yaml")
    rl = rl_stage.work(params)
    cfg = rl_stage.rl_config(params["go_rl"], params["seed"])
    training = SelfPlayTraining(tiny_net(), cfg, N, KOMI, tmp_path / "sl.pt", params["go_rl"]["final_eval_games"])
    from pglab.executor import Executor

    share = Executor(1).share
    first_wave = training.iteration_units(share)
    training.final_units(share)
    assert rl.units_by_kind["update"] == cfg.iterations and rl.waves == cfg.iterations + 1
    assert rl.serial_kinds == ("update",)
    assert rl.units_by_kind["selfplay"] == cfg.iterations * sum(u.key.startswith("selfplay/") for u in first_wave)
    evals = len(rl_stage.evaluation_iterations(cfg))  # 0, every eval_every, the end
    per_eval = sum(u.key.startswith("eval/0000/") for u in first_wave)
    assert rl.units_by_kind["eval"] == evals * per_eval + len(training.final_keys)

    value = value_stage.work(params)
    section = params["go_value"]
    units = value_stage.generation_units(section, params["seed"], N, KOMI, tmp_path / "sl.pt", tmp_path / "rl.pt")
    kinds = {k: sum(u.key.startswith(k + "/") for u in units) for k in ("one_per_game", "all_positions")}
    assert {k: value.units_by_kind[k] for k in kinds} == kinds
    # the fits: both datasets and the smaller curve sizes; the floor: positions x continuations in chunks of ~batch
    assert value.units_by_kind["fit"] == 2 + len(section["curve"]) + int(section["net"]["ownership_head"])
    assert value.units_by_kind["floor"] == -(
        -section["floor"]["positions"] // (section["batch"] // section["floor"]["continuations"])
    )
    assert len({u.args[-1] for u in units}) == len(units)  # every chunk has its own seed


@pytest.mark.slow  # runs the go_rl and go_value stages (a module fixture)
def test_value_run_killed_in_the_second_fit_keeps_the_games_and_the_first_fit(stages, tmp_path, monkeypatch):
    import shutil

    import pglab.go.training.value_units as value_stage

    write_params(tmp_path)
    shutil.copytree(stages / "data" / "go" / "rl", tmp_path / "data" / "go" / "rl")
    monkeypatch.setenv("PGLAB_EXECUTOR", "serial")  # the fit runs in this process, where it is patched
    real_fit, fits = value_stage.fit_value, {"n": 0}

    def killed_in_second_fit(*args, **kwargs):
        fits["n"] += 1
        if fits["n"] == 2:
            raise KeyboardInterrupt("simulated kill")
        return real_fit(*args, **kwargs)

    monkeypatch.setattr(value_stage, "fit_value", killed_in_second_fit)
    with pytest.raises(KeyboardInterrupt, match="simulated kill"):
        run_driver("go_value", tmp_path)
    monkeypatch.setattr(value_stage, "fit_value", real_fit)
    assert run_driver("go_value", tmp_path) == 0
    m = metrics(tmp_path, "go_value")
    section = load_params(tmp_path / "params.yaml")["go_value"]
    fits = 2 + len(section["curve"]) + int(section["net"]["ownership_head"])  # the ablation's refit
    # no game or continuation replayed, the first fit kept
    assert m["run"]["units"]["computed_by_kind"] == {"fit": fits - 1}
    clean = metrics(stages, "go_value")
    assert m["headline"] == clean["headline"] and m["results"] == clean["results"]


def test_bad_value_floor_param_fails_naming_the_key(tmp_path):
    path = write_params(tmp_path)
    params = yaml.safe_load(path.read_text())
    params["go_value"]["floor"]["continuations"] = 1  # f_hat = (1 - v_hat^2) M / (M - 1) needs M >= 2
    path.write_text(yaml.safe_dump(params, sort_keys=False))
    with pytest.raises(ParamsError, match="go_value.floor.continuations"):
        load_params(path)


def test_copy_trunk_gives_the_value_net_p_sigma_s_features_and_refuses_another_shape():
    from pglab.go.models.networks import copy_trunk

    torch.manual_seed(3)  # more filters than input planes: the inner layers' inputs are the filters
    sigma = PolicyNet(board_size=N, in_planes=num_planes(4), filters=32, layers=3).eval()
    value = ValueNet(board_size=N, in_planes=num_planes(4), filters=32, layers=3, first_kernel=5, colour_plane=True)
    copy_trunk(value, sigma)
    planes = (torch.rand(5, num_planes(4), N, N) < 0.3).float()
    with_colour = torch.cat([planes, torch.ones(5, 1, N, N)], dim=1)  # the colour plane gets zero weights
    with torch.no_grad():
        assert torch.allclose(value.trunk(with_colour), sigma.trunk(planes), atol=1e-6)
    wider = ValueNet(board_size=N, in_planes=num_planes(4), filters=48, layers=3, first_kernel=5)
    with pytest.raises(ValueError, match="trunk shapes differ"):
        copy_trunk(wider, sigma)
    with pytest.raises(ValueError, match="layers and input planes"):
        copy_trunk(ValueNet(board_size=N, in_planes=num_planes(4), filters=32, layers=4, first_kernel=5), sigma)
    with pytest.raises(ValueError, match="trunk shapes differ"):
        copy_trunk(ValueNet(board_size=N, in_planes=num_planes(4), filters=32, layers=3, first_kernel=3), sigma)


def test_a_fit_from_p_sigma_starts_from_its_convolutions(tmp_path):
    from pglab.go.training.value_units import fit_value_net

    sigma = tiny_net(4)
    path = save_checkpoint(tmp_path / "sl.pt", sigma, meta={"stage": "test"})
    positions = one_per_game(tiny_net(0), sigma, 24, N, KOMI, u_max=8, seed=1)
    train, test = positions.split_by_game(0.25, 0)
    net = {"filters": 8, "layers": 3, "first_kernel": 5, "hidden": 4, "colour_plane": True, "bottleneck_relu": False}
    schedule = {"epochs": 1, "batch_size": 8, "lr": 1e-12, "weight_decay": 0.0, "symmetries": True}
    fitted = fit_value_net(train, test, net, schedule, 0, N, trunk_from=str(path))
    scratch = fit_value_net(train, test, net, schedule, 0, N)
    first = torch.from_numpy(fitted["state_dict"]["trunk.convs.0.weight"])
    assert torch.allclose(first[:, :-1], sigma.trunk.convs[0].weight, atol=1e-6)  # a step of 1e-12 moves nothing
    assert torch.all(first[:, -1].abs() < 1e-9)  # the colour plane starts unused (Adam moved it by ~1e-12)
    assert not np.allclose(fitted["test_v"], scratch["test_v"])


def test_trunk_from_sigma_with_another_shape_fails_naming_the_key_before_any_game(tmp_path, capsys):
    path = write_params(tmp_path)
    params = yaml.safe_load(path.read_text())
    params["go_value"]["trunk_from_sigma"] = True
    params["go_value"]["net"]["filters"] = params["go_sl"]["sl"]["filters"] + 1
    path.write_text(yaml.safe_dump(params, sort_keys=False))
    rl = tmp_path / "data" / "go" / "rl" / "rl_policy.pt"
    rl.parent.mkdir(parents=True)
    rl.write_bytes((tmp_path / "data" / "go" / "sl" / "sl_policy.pt").read_bytes())
    assert run_driver("go_value", tmp_path) != 0
    assert "go_value.net.filters" in capsys.readouterr().err
    assert not (tmp_path / "data" / "go" / "value" / "units").exists()
