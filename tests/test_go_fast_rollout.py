"""The compiled board and p_pi playouts against pyspiel's Go and the numpy RolloutPolicy."""

import numpy as np
import pytest
import torch

from pglab.go.models.rollout_compiled import FastRollout
from pglab.go.models.rollout_numpy import RolloutPolicy
from pglab.go.play.agents import legal_mask
from pglab.go.play.measure import sample_states
from pglab.go.rules.board import area_score, board_from_state, make_game, to_play
from pglab.go.rules.fast_board import FastBoard


def random_policy(seed: int = 0) -> RolloutPolicy:
    """A p_pi with random weights (strongly non-uniform, so every feature matters)."""
    torch.manual_seed(seed)
    policy = RolloutPolicy()
    with torch.no_grad():
        policy.pattern_weights.normal_(0.0, 1.0)
        policy.dense_weights.normal_(0.0, 1.0)
        policy.pass_weights.normal_(0.0, 1.0)
    policy.refresh()
    return policy


def replay_side_by_side(state, moves, n, komi):
    """Replay ``moves`` from ``state`` in pyspiel and on a FastBoard, comparing every step."""
    fast = FastBoard.from_moves(state.history(), n, komi)
    state = state.clone()
    captures = 0
    for k, a in enumerate(moves):
        assert np.array_equal(np.asarray(state.legal_actions_mask(), bool), fast.legal_actions_mask()), k
        before = int((board_from_state(state, n) != 0).sum())
        state.apply_action(a)
        captured = fast.play(a)
        captures += captured
        assert np.array_equal(board_from_state(state, n), fast.board()), k
        assert int((board_from_state(state, n) != 0).sum()) == before + (a < n * n) - captured
        assert fast.is_terminal() == state.is_terminal(), k
    return state, fast, captures


@pytest.mark.parametrize("n,komi", [(9, 7.5), (5, 0.5)])
def test_uniform_random_games_follow_pyspiel_rules(n, komi):
    """Captures, simple ko, suicide, superko and the end of the game as pyspiel, on random play with passes."""
    game = make_game(n, komi)
    rng = np.random.default_rng(1)
    total_captures = superkos = 0
    for _ in range(60 if n == 9 else 150):
        state = game.new_initial_state()
        moves = []
        while not state.is_terminal():
            legal = state.legal_actions()
            # rare passes so that games are long (kos, big captures) yet sometimes end by two passes
            a = int(rng.choice(legal[:-1])) if len(legal) > 1 and rng.random() > 0.03 else legal[-1]
            moves.append(a)
            state.apply_action(a)
        final, fast, captures = replay_side_by_side(game.new_initial_state(), moves, n, komi)
        total_captures += captures
        superkos += fast.superko()
        assert fast.outcome() == np.sign(final.returns()[0])
        if not fast.superko():
            assert fast.score() == pytest.approx(area_score(board_from_state(final, n), komi))
    assert total_captures > 0
    if n == 5:
        assert superkos > 0  # small boards repeat positions: the superko rule was exercised


def test_p_pi_playouts_replay_in_pyspiel():
    """Moves of compiled p_pi playouts are legal in pyspiel, boards and outcomes agree."""
    n, komi = 9, 7.5
    fast = FastRollout.from_policy(random_policy(1), n, komi)
    starts = [make_game(n, komi).new_initial_state()] + sample_states(15, n, komi, seed=3)
    for i, start in enumerate(starts):
        value, moves = fast.playout_moves(start, seed=i)
        final, board, _ = replay_side_by_side(start, moves, n, komi)
        assert final.is_terminal()
        assert value == np.sign(final.returns()[0]) == board.outcome()
        # p_pi never fills its own eye and passes only when nothing else is sensible
        replay = start.clone()
        for a in moves:
            sensible = legal_mask(replay, sensible=True)
            assert sensible[a], a
            replay.apply_action(a)


def test_fast_logits_equal_rollout_policy():
    n, komi = 9, 7.5
    policy = random_policy(2)
    fast = FastRollout.from_policy(policy, n, komi)
    p = n * n
    for state in sample_states(60, n, komi, seed=5):
        z, legal = fast.logits(state)
        board = board_from_state(state, n)
        expected = policy.logits(board, to_play(state), state.history()[-1:-3:-1])
        mask = legal_mask(state, sensible=True)
        assert np.array_equal(legal, mask)
        np.testing.assert_allclose(z[:p][mask[:p]], expected[:p][mask[:p]], rtol=0, atol=1e-9)
        np.testing.assert_allclose(z[p], expected[p], atol=1e-9)
        ref = np.where(mask, expected, -np.inf)
        ref = np.exp(ref - ref.max())
        np.testing.assert_allclose(fast.probabilities(state), ref / ref.sum(), atol=1e-5)


def test_first_move_frequencies_match_probabilities():
    """The sampler draws from p_pi: frequency of each likely move within 4 standard errors."""
    n, komi = 9, 7.5
    fast = FastRollout.from_policy(random_policy(3), n, komi)
    state = sample_states(1, n, komi, seed=11)[0]
    prob = fast.probabilities(state)
    draws = 3000
    first = np.array([fast.playout_moves(state, seed)[1][0] for seed in range(draws)])
    freq = np.bincount(first, minlength=n * n + 1) / draws
    top = np.argsort(prob)[-5:]
    se = np.sqrt(prob[top] * (1 - prob[top]) / draws)
    assert np.all(np.abs(freq[top] - prob[top]) < 4 * se), (freq[top], prob[top])
    assert freq[prob == 0].sum() == 0


def test_playouts_are_seeded_and_leave_the_state_alone():
    n, komi = 9, 7.5
    fast = FastRollout.from_policy(random_policy(4), n, komi)
    states = sample_states(30, n, komi, seed=7)
    histories = [s.history() for s in states]
    a = fast.playout_many(states, seed=123)
    b = fast.playout_many(states, seed=123)
    c = fast.playout_many(states, seed=124)
    assert np.array_equal(a, b)
    assert not np.array_equal(fast.playout_moves(states[0], 1)[1], fast.playout_moves(states[0], 2)[1])
    assert set(np.unique(np.concatenate([a, c]))) <= {-1.0, 0.0, 1.0}
    assert [s.history() for s in states] == histories
    assert fast.playout(states[0], 5) == fast.playout(states[0], 5)


def test_from_checkpoint_and_bad_inputs(tmp_path):
    from pglab.go.models.checkpoint import save_checkpoint

    policy = random_policy(5)
    path = save_checkpoint(tmp_path / "rollout.pt", policy)
    fast = FastRollout.from_checkpoint(path, komi=7.5)
    state = sample_states(1, 9, 7.5, seed=2)[0]
    np.testing.assert_allclose(fast.logits(state)[0], FastRollout.from_policy(policy).logits(state)[0])
    with pytest.raises(ValueError, match="komi"):
        fast.playout(make_game(9, 5.5).new_initial_state(), 0)
    with pytest.raises(ValueError, match="tactical"):
        FastRollout.from_policy(RolloutPolicy(tactical=True))
    board = FastBoard(9, 7.5)
    board.play(40)
    with pytest.raises(ValueError, match="illegal"):
        board.play(40)


def test_rollout_agent_fast_path_plays_the_numpy_moves():
    """Same logits and mask, same random stream: the compiled agent picks the numpy agent's moves."""
    from pglab.go.play.agents import RolloutAgent

    policy = random_policy(6)
    states = sample_states(40, 9, 7.5, seed=8)
    fast, slow = RolloutAgent(policy, seed=3), RolloutAgent(policy, seed=3, fast=False)
    assert fast.fast and not slow.fast
    assert [fast.select_action(s) for s in states] == [slow.select_action(s) for s in states]
    assert not RolloutAgent(RolloutPolicy(tactical=True)).fast
