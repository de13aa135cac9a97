"""Networks, checkpoints and the 8 symmetries used for augmentation."""

import pytest
import torch

from pglab.go.models.checkpoint import load_checkpoint, load_model, save_checkpoint
from pglab.go.models.features import encode, num_planes
from pglab.go.models.networks import PolicyNet, ValueNet
from pglab.go.models.rollout_numpy import RolloutPolicy
from pglab.go.rules.board import BLACK, board_from_ascii
from pglab.go.training.sl import apply_symmetry, augment, symmetry_permutations


def test_policy_and_value_shapes():
    net = PolicyNet(board_size=7, in_planes=num_planes(), filters=8, layers=3)
    x = torch.zeros(2, num_planes(), 7, 7)
    assert net(x).shape == (2, 50)
    v = ValueNet(board_size=7, in_planes=num_planes(), filters=8, layers=3, hidden=16)(x)
    assert v.shape == (2,) and torch.all(v.abs() <= 1)
    with pytest.raises(ValueError, match="layers"):
        PolicyNet(layers=1)


def test_symmetry_permutations_move_the_stone_with_the_planes():
    n = 5
    board = board_from_ascii("""
        .....
        ...X.
        .....
        .....
        .....""")
    action = 3 * n + 3  # D4
    x = torch.from_numpy(encode(board, BLACK)[None]).float()
    perms = symmetry_permutations(n)
    assert sorted(set(perms[:, action].tolist())) == sorted({3 * n + 3, 3 * n + 1, 1 * n + 3, 1 * n + 1})
    for k in range(8):
        y = apply_symmetry(x, k)[0, 0].reshape(-1)  # the 'player' plane
        assert y[perms[k][action]] == 1 and y.sum() == 1
        assert perms[k][n * n] == n * n and sorted(perms[k]) == list(range(n * n + 1))


def test_augment_keeps_examples_consistent():
    n = 5
    gen = torch.Generator().manual_seed(0)
    x = torch.zeros(64, 1, n, n)
    y = torch.randint(0, n * n, (64,), generator=gen)
    x.view(64, -1)[torch.arange(64), y] = 1.0  # the move is marked on the plane
    xa, ya = augment(x, y, gen)
    assert torch.all(xa.view(64, -1)[torch.arange(64), ya] == 1.0)
    assert not torch.equal(xa, x)


def test_checkpoint_round_trip_and_corrupt_file(tmp_path):
    net = PolicyNet(board_size=5, in_planes=num_planes(), filters=4, layers=2)
    path = save_checkpoint(tmp_path / "sl.pt", net, {"accuracy": 0.5})
    back = load_model(path)
    assert isinstance(back, PolicyNet) and load_checkpoint(path)["meta"] == {"accuracy": 0.5}
    x = torch.randn(1, num_planes(), 5, 5)
    assert torch.allclose(back(x), net.eval()(x))
    rollout = RolloutPolicy()
    with torch.no_grad():
        rollout.dense_weights[0] = 2.0
    assert load_model(save_checkpoint(tmp_path / "r.pt", rollout)).dense_weights[0] == 2.0
    with pytest.raises(ValueError, match="expected 'rollout'"):
        load_model(path, "rollout")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="corrupt checkpoint file .*bad.pt"):
        load_model(bad)
    with pytest.raises(ValueError, match="does not exist"):
        load_model(tmp_path / "missing.pt")


def test_batched_selfplay_env_specs_and_rewards():
    from torchrl.envs.utils import check_env_specs

    from pglab.go.training.selfplay_env import GoSelfPlayEnv

    env = GoSelfPlayEnv(num_envs=4, board_size=3, komi=0.5)
    check_env_specs(env)
    td = env.rollout(40, break_when_any_done=False)  # random legal actions from the spec
    done = td["next", "done"].squeeze(-1)
    reward = td["next", "reward"].squeeze(-1)
    assert done.any()
    assert torch.all(reward[~done] == 0) and torch.all(reward[done].abs() <= 1)
    with pytest.raises(ValueError, match="illegal"):
        env.reset()
        td = env.reset()
        td["action"] = torch.full((4,), 4)
        env.step(td)
        env.step(td)


def test_rollout_features_and_playouts():
    import numpy as np

    from pglab.go.models.rollout_numpy import DENSE_FEATURES, pattern_classes, playout_batch, rollout_features_batch
    from pglab.go.rules.board import gtp_to_action, make_game

    board = board_from_ascii("""
        .X.O.
        XO.O.
        .XO..
        .....
        .....""")
    c4, e1 = gtp_to_action("C4", 5), gtp_to_action("E1", 5)
    pat, dense, last_pass = rollout_features_batch(board[None], BLACK, np.array([[c4 + 5, 25]]), tactical=True)
    names = list(DENSE_FEATURES)
    assert dense[0, c4, names.index("capture")] == 1 and dense[0, c4, names.index("last_d1")] == 1
    assert dense[0, e1, names.index("line_1")] == 1 and last_pass[0] == 0
    _, k = pattern_classes()
    assert pat.min() >= 0 and pat.max() < k
    # a pattern and its mirror image share a class
    mirrored = board[:, ::-1].copy()
    pat_m, _, _ = rollout_features_batch(mirrored[None], BLACK)
    assert pat_m[0, 2 * 5 + 4 - 2] == pat[0, 2 * 5 + 2]
    fast = rollout_features_batch(board[None], BLACK)[1]
    assert fast[0, :, :6].sum() == 0  # no tactical features by default
    states = [make_game(5, 0.5).new_initial_state() for _ in range(3)]
    z = playout_batch(RolloutPolicy(), states, np.random.default_rng(0))
    assert all(s.is_terminal() for s in states) and set(z) <= {-1.0, 0.0, 1.0}


def test_training_is_reproducible_and_validates_inputs():
    import numpy as np

    from pglab.go.training.sl import SLConfig, train_sl

    torch.set_num_threads(1)
    rng = np.random.default_rng(0)
    x = rng.integers(0, 2, size=(96, num_planes(), 5, 5), dtype=np.uint8)
    y = rng.integers(0, 26, size=96)
    cfg = SLConfig(filters=4, layers=2, epochs=2, batch_size=32, seed=3)
    runs = [train_sl(x[:64], y[:64], x[64:], y[64:], cfg)[1] for _ in range(2)]
    for a, b in zip(*runs):
        assert {k: v for k, v in a.items() if k != "seconds"} == {k: v for k, v in b.items() if k != "seconds"}
    with pytest.raises(ValueError, match="non-empty"):
        train_sl(x[:0], y[:0], x[64:], y[64:], cfg)


def test_clustered_accuracy_covers_the_mean_where_per_position_intervals_do_not():
    """Games of correlated positions (a per-game hit rate p_g ~ Beta(4, 4), mean 1/2): the game-clustered
    95% interval covers 1/2 in about 95% of 400 replicates (binomial SE 1.1 points; the normal interval with
    50 clusters runs a point or two under), an interval that treats positions as independent far less often."""
    import numpy as np

    from pglab.go.play.match import wilson_interval
    from pglab.go.training.sl import clustered_accuracy

    rng = np.random.default_rng(7)
    covered = {"clustered": 0, "positions": 0}
    replicates, games, per_game = 400, 50, 40
    for _ in range(replicates):
        p_game = rng.beta(4, 4, size=games)
        correct = rng.random((games, per_game)) < p_game[:, None]
        game_id = np.repeat(np.arange(games), per_game)
        ci = clustered_accuracy(correct.ravel(), game_id)
        assert ci["n"] == games * per_game and ci["games"] == games and ci["lo"] <= ci["value"] <= ci["hi"]
        covered["clustered"] += ci["lo"] <= 0.5 <= ci["hi"]
        lo, hi = wilson_interval(float(correct.sum()), correct.size)
        covered["positions"] += lo <= 0.5 <= hi
    se = (0.95 * 0.05 / replicates) ** 0.5
    assert 0.95 - 2.0 * se - 0.02 <= covered["clustered"] / replicates <= 0.95 + 3.0 * se
    assert covered["positions"] / replicates < 0.80
    with pytest.raises(ValueError, match="one game id per position"):
        clustered_accuracy(np.ones(3, dtype=bool), np.zeros(2))


def test_value_net_colour_plane_round_trips_and_old_checkpoints_load_without_it(tmp_path):
    torch.manual_seed(0)
    net = ValueNet(board_size=5, in_planes=num_planes(), filters=4, layers=2, hidden=8, colour_plane=True)
    assert net.config["colour_plane"] and net.trunk.convs[0].in_channels == num_planes() + 1
    x = torch.rand(3, num_planes() + 1, 5, 5)
    loaded = load_model(save_checkpoint(tmp_path / "v.pt", net), "value")
    assert loaded.colour_plane and torch.equal(loaded(x), net(x))
    # a checkpoint written before the flag existed: no colour_plane in its config
    old = ValueNet(board_size=5, in_planes=num_planes(), filters=4, layers=2, hidden=8)
    path = save_checkpoint(tmp_path / "old.pt", old)
    payload = torch.load(path, weights_only=True)
    payload["config"].pop("colour_plane")
    payload["config"].pop("bottleneck_relu")
    from pglab.go.models.checkpoint import payload_digest

    payload["sha256"] = payload_digest(payload)
    torch.save(payload, path)
    again = load_model(path, "value")
    assert again.colour_plane is False and again.trunk.convs[0].in_channels == num_planes()
    assert again.bottleneck_relu is True  # the old forward: ReLU after the 1 x 1 conv
    x_old = torch.rand(3, num_planes(), 5, 5)
    assert torch.equal(again(x_old), old(x_old))


def test_value_evaluator_feeds_the_colour_plane():
    import numpy as np

    from pglab.go.models.features import encode_batch
    from pglab.go.rules.board import make_game
    from pglab.go.search.evaluators import Positions, ValueNetEvaluator

    torch.manual_seed(0)
    net = ValueNet(board_size=5, in_planes=num_planes(), filters=4, layers=2, hidden=8, colour_plane=True).eval()
    black = make_game(5).new_initial_state()
    white = black.clone()
    white.apply_action(12)
    pos = Positions([black, white])
    hist = np.array([[-1] * 4, [12, -1, -1, -1]])
    x = torch.from_numpy(encode_batch(pos.boards, pos.to_play, hist, pos.legal, 4, colour=True)).float()
    assert x[0, -1].eq(1).all() and x[1, -1].eq(0).all()
    with torch.no_grad():
        expected = net(x).double().numpy()
    np.testing.assert_allclose(ValueNetEvaluator(net)(pos, np.random.default_rng(0)), expected, rtol=1e-6)
