"""The compiled encoder gives exactly the numpy encoder's planes (``features.encode_batch``)."""

import numpy as np
import pytest

from pglab.go.models import features, features_compiled
from pglab.go.play.measure import sample_states
from pglab.go.rules.board import BLACK, board_from_state, game_board_size


@pytest.mark.parametrize("n", [5, 9])
@pytest.mark.parametrize("density", [0.3, 0.7, 0.95])
def test_equal_planes_on_random_boards(n, density):
    # random stones make every configuration the encoders must agree on: groups without liberties,
    # ataris, captures of several groups, suicides, eyes on the edge and in the corner
    rng = np.random.default_rng(int(density * 100) + n)
    count = 200
    boards = rng.choice(np.array([0, 1, -1], np.int8), size=(count, n, n), p=[1 - density, density / 2, density / 2])
    to_play = rng.choice(np.array([1, -1], np.int8), size=count)
    history = rng.integers(-1, n * n + 1, size=(count, 6))
    legal = rng.random((count, n * n + 1)) < 0.9
    for bins in (1, 4):
        for colour in (False, True):
            for hist, mask in ((None, None), (history, legal)):
                want = features.encode_batch(boards, to_play, hist, mask, bins, colour)
                got = features_compiled.encode_batch(boards, to_play, hist, mask, bins, colour)
                assert got.dtype == want.dtype == np.uint8
                np.testing.assert_array_equal(got, want)


def test_equal_planes_on_played_positions():
    states = sample_states(60, 9, 7.5, seed=3, max_moves=80)
    boards = np.stack([board_from_state(s, 9) for s in states])
    to_play = np.array([BLACK if s.current_player() == 0 else -BLACK for s in states], np.int8)
    legal = np.stack([np.asarray(s.legal_actions_mask(), bool) for s in states])
    history = np.full((len(states), 4), -1, np.int64)
    for i, s in enumerate(states):
        h = s.history()[::-1][:4]
        history[i, : len(h)] = h
    assert game_board_size(states[0].get_game()) == 9
    want = features.encode_batch(boards, to_play, history, legal, 4, True)
    np.testing.assert_array_equal(features_compiled.encode_batch(boards, to_play, history, legal, 4, True), want)
    # one colour for the whole batch, broadcast like the numpy encoder's
    np.testing.assert_array_equal(
        features_compiled.encode_batch(boards, BLACK, history, legal),
        features.encode_batch(boards, BLACK, history, legal),
    )


def test_bad_input_is_refused_like_the_numpy_encoder():
    boards = np.zeros((2, 5, 5), np.int8)
    with pytest.raises(ValueError, match="to_play"):
        features_compiled.encode_batch(boards, np.array([1, 0]))
    with pytest.raises(ValueError, match="shape"):
        features_compiled.encode_batch(np.zeros((2, 5, 4), np.int8), 1)
    with pytest.raises(ValueError, match="bins"):
        features_compiled.encode_batch(boards, 1, bins=0)
