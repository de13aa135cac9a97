"""v_theta's ownership target (KataGo, Wu 2019), its excess over the floor from continuations, the ablation."""

import numpy as np
import pytest
import torch

from pglab.go.models.features import num_planes
from pglab.go.models.networks import PolicyNet, ValueNet
from pglab.go.rules.board import BLACK, WHITE, area_ownership, area_score, board_from_ascii, make_game
from pglab.go.training.value_data import all_positions, one_per_game
from pglab.go.training.value_fit import ValueConfig, augment_with_owners, fit_value, predict
from pglab.go.training.value_floor import floor_terms
from pglab.go.training.value_units import ablation_rows, excess_terms

N, KOMI = 7, 5.5


def tiny_policy(seed: int) -> PolicyNet:
    torch.manual_seed(seed)
    return PolicyNet(board_size=N, in_planes=num_planes(4), filters=8, layers=3).eval()


# ----------------------------------------------------------------- ownership
def test_area_ownership_gives_stones_their_colour_and_regions_their_one_neighbour():
    board = board_from_ascii(
        """
        .X.O.
        XX.OO
        ...O.
        XXXO.
        .X.O.
        """
    )
    owner = area_ownership(board)
    assert owner.dtype == np.int8 and owner.shape == (5, 5)
    assert np.all(owner[board == BLACK] == BLACK) and np.all(owner[board == WHITE] == WHITE)
    # the corner behind X's wall is Black's, the right edge behind O's White's, the open middle touches both
    assert owner[4, 0] == BLACK and owner[0, 0] == BLACK and owner[4, 4] == WHITE and owner[2, 2] == 0
    assert float(owner.sum()) - 7.5 == area_score(board, 7.5)


def test_area_ownership_sums_to_the_area_score_of_random_finished_games():
    from pglab.go.rules.board import board_from_state

    game, rng, finished = make_game(N, KOMI), np.random.default_rng(1), 0
    for _ in range(30):
        state = game.new_initial_state()
        while not state.is_terminal():
            state.apply_action(int(rng.choice(state.legal_actions())))
        board = board_from_state(state, N)
        score = float(area_ownership(board).sum()) - KOMI
        assert score == area_score(board, KOMI)
        # OpenSpiel's result is the same Tromp-Taylor score: its sign is Black's return
        assert np.sign(score) == np.sign(state.returns()[0])
        finished += 1
    assert finished == 30


@pytest.mark.parametrize("scheme", ["one_per_game", "all_positions"])
def test_each_positions_owners_decide_its_outcome_for_the_player_to_move(scheme):
    """z = sign(sum of the owners from the mover's view - komi for the mover): owners in the mover's view,
    of the game's final board. Flipping the view or taking another game's board breaks it."""
    rho, sigma = tiny_policy(0), tiny_policy(1)
    play = one_per_game if scheme == "one_per_game" else all_positions
    positions = play(rho, sigma, 12, N, KOMI, u_max=10, seed=4)
    assert positions.ownership is not None and positions.ownership.shape == (len(positions), N, N)
    assert set(np.unique(positions.ownership)) <= {-1, 0, 1}
    mover_score = positions.ownership.sum((1, 2)).astype(np.float64) - KOMI * positions.to_play
    assert np.array_equal(np.sign(mover_score), positions.z)
    # a view error is caught: the opponent's view gives the opposite outcome
    assert not np.array_equal(np.sign(-positions.ownership.sum((1, 2)) - KOMI * positions.to_play), positions.z)
    # the owners follow their positions through subset and split
    train, test = positions.split_by_game(0.3, seed=0)
    assert len(train.ownership) == len(train) and len(test.ownership) == len(test)


# --------------------------------------------------------------- the network
def test_the_ownership_head_leaves_v_as_forward_gives_it_and_round_trips_a_checkpoint(tmp_path):
    from pglab.go.models.checkpoint import load_model, save_checkpoint

    torch.manual_seed(0)
    net = ValueNet(board_size=N, in_planes=num_planes(4), filters=8, layers=3, hidden=8, ownership_head=True).eval()
    x = torch.rand(5, num_planes(4), N, N)
    v, owners = net.heads(x)
    assert torch.equal(v, net(x)) and owners.shape == (5, N, N) and bool((owners.abs() <= 1).all())
    assert ValueNet(board_size=N, in_planes=num_planes(4), filters=8, layers=3, hidden=8).heads(x)[1] is None
    again = load_model(save_checkpoint(tmp_path / "v.pt", net, meta={}), "value")
    assert again.ownership_head and torch.equal(again(x), net(x)) and torch.equal(again.heads(x)[1], owners)


def test_the_owners_turn_with_the_board():
    """Targets that are a plane of the input stay that plane under every drawn symmetry."""
    x = torch.rand(64, 3, N, N)
    owners = x[:, 1:2].clone()
    turned, turned_owners = augment_with_owners(x, owners, torch.Generator().manual_seed(0))
    assert torch.equal(turned[:, 1], turned_owners)
    assert not torch.equal(turned, x)  # the symmetries were applied


def test_the_ownership_head_learns_the_owners_it_is_given_under_the_symmetries():
    """Targets that are a linear function of the planes (own stones minus the opponent's: who holds each point
    now) are learnt to under half the all-zero guess's error (0.04-0.44 of it over five seeds), under the random
    symmetries of training: the loss reads the targets, turned with their boards. The same fit on targets moved
    to the next position (a broken pairing) cannot get there."""
    rho, sigma = tiny_policy(0), tiny_policy(1)
    positions = one_per_game(rho, sigma, 120, N, KOMI, u_max=10, seed=5)
    held = (positions.planes[:, 0].astype(np.int8) - positions.planes[:, 1].astype(np.int8)).astype(np.int8)
    x = positions.inputs(colour=True)
    config = ValueConfig(epochs=40, batch_size=32, lr=3e-3, seed=0)

    def error_share(targets: np.ndarray) -> float:
        torch.manual_seed(0)
        net = ValueNet(
            board_size=N, in_planes=num_planes(4), filters=8, layers=3, hidden=8, colour_plane=True, ownership_head=True
        )
        list(fit_value(net, x, positions.z, x, positions.z, config, ownership_train=targets))
        with torch.inference_mode():
            _, owners = net.eval().heads(torch.from_numpy(x).float())
        target = torch.from_numpy(held.astype(np.float32))
        return float(((owners - target) ** 2).mean()) / float((target**2).mean())

    assert error_share(held) < 0.5
    assert error_share(np.roll(held, 1, axis=0)) > 0.5
    headed = ValueNet(board_size=N, in_planes=3, ownership_head=True)
    with pytest.raises(ValueError, match="final owners"):
        next(fit_value(headed, x, positions.z, x, positions.z, config))


def test_symmetric_prediction_is_the_mean_over_the_eight_turned_boards():
    from pglab.go.training.sl import apply_symmetry

    torch.manual_seed(0)
    net = ValueNet(board_size=N, in_planes=3, filters=4, layers=2, hidden=4).eval()
    x = np.random.default_rng(0).integers(0, 2, (6, 3, N, N)).astype(np.uint8)
    with torch.inference_mode():
        turned = [net(apply_symmetry(torch.from_numpy(x).float(), k)).numpy() for k in range(8)]
    assert np.allclose(predict(net, x, symmetries=True), np.mean(turned, 0), atol=1e-6)
    assert np.array_equal(predict(net, x), turned[0])


# ------------------------------------------------------- excess and ablation
def _continuations(v_star: np.ndarray, m: int, rng) -> np.ndarray:
    return np.where(rng.random((len(v_star), m)) < (1 + v_star[:, None]) / 2, 1, -1).astype(np.int8)


def test_the_excess_from_continuations_is_unbiased_for_the_squared_distance_to_v_star():
    """E[excess_terms] = E[(v - v*)^2] at any M, and it is tighter than the one-game estimate of the same
    number; dropping its correction term (the broken estimator) is biased high by E[1 - v*^2] / M."""
    rng = np.random.default_rng(0)
    v_star = rng.uniform(-0.8, 0.8, 6000)
    v = np.clip(v_star + rng.normal(0, 0.3, len(v_star)), -1, 1)
    target = float(np.mean((v - v_star) ** 2))
    for m in (2, 4, 16):
        z = _continuations(v_star, m, rng)
        terms = excess_terms(v, z)
        se = terms.std(ddof=1) / np.sqrt(len(terms))
        assert abs(terms.mean() - target) < 4 * se, m
        broken = (v - z.mean(1)) ** 2
        assert broken.mean() - target > 4 * broken.std(ddof=1) / np.sqrt(len(broken)), m
    one_game = (_continuations(v_star, 1, rng)[:, 0] - v) ** 2 - floor_terms(z)
    assert abs(one_game.mean() - target) < 4 * one_game.std(ddof=1) / np.sqrt(len(one_game))
    assert terms.std() < 0.5 * one_game.std()  # M = 16 continuations against one game


def test_the_ablation_rows_are_paired_on_one_test_set():
    from pglab.go.training.value_data import ValueSet

    rng = np.random.default_rng(0)
    positions, floor_rows = 60, 20
    test = ValueSet(
        planes=np.zeros((positions, 1, N, N), np.uint8),
        z=rng.choice([-1.0, 1.0], positions).astype(np.float32),
        game=np.arange(positions),
        ply=np.ones(positions, np.int64),
    )
    main_v, other_v = rng.uniform(-0.5, 0.5, positions), rng.uniform(-0.5, 0.5, positions)
    main = {"test_v": main_v, "test_v_symmetric": main_v * 0.9, "train_games": 40, "constant": 0.1}
    fits = {
        "one_per_game": main,
        "ablation/no_ownership": {"test_v": other_v},
        "one_per_game/games=20": {"test_v": other_v * 0.5, "train_games": 20},
        "one_per_game/games=10": {"test_v": other_v * 0.2, "train_games": 10},
    }
    z_floor = rng.choice([-1, 1], (floor_rows, 4))
    rows = {row["variant"]: row for row in ablation_rows(fits, test, z_floor)}
    assert list(rows) == ["v_theta", "no_ownership", "symmetric", "half_games", "constant"]
    assert rows["v_theta"]["minus_v_theta"]["value"] == 0.0
    for name, v in (("no_ownership", other_v), ("half_games", other_v * 0.5), ("constant", np.full(positions, 0.1))):
        paired = np.mean((test.z - v) ** 2 - (test.z - main_v) ** 2)
        assert rows[name]["minus_v_theta"]["value"] == pytest.approx(paired)
        assert rows[name]["excess_over_floor"]["n"] == floor_rows
        assert rows[name]["excess_over_floor"]["value"] == pytest.approx(excess_terms(v, z_floor).mean())
    without_refit = {key: fit for key, fit in fits.items() if key != "ablation/no_ownership"}
    assert "no_ownership" not in {row["variant"] for row in ablation_rows(without_refit, test, z_floor)}
