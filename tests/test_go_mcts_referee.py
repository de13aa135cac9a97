"""The compiled-board search against pyspiel as referee: every tree edge is a pyspiel-legal move, every
terminal node has pyspiel's returns, the search's root board is pyspiel's board after every move of whole
games (against itself and a random agent), the final scores agree; known answers; determinism."""

import numpy as np
import pytest
import torch

import pglab.go.rules.fast_board as fb
from pglab.go.models.networks import PolicyNet, ValueNet
from pglab.go.models.rollout_compiled import FastRollout
from pglab.go.models.rollout_numpy import RolloutPolicy
from pglab.go.play.agents import RandomAgent
from pglab.go.play.measure import sample_states
from pglab.go.rules.board import BLACK, board_from_state, gtp_to_action, make_game
from pglab.go.search import tree as T
from pglab.go.search.evaluators import CompiledRolloutEvaluator, UniformPrior
from pglab.go.search.mcts import MCTS, MCTSAgent, MCTSConfig, build_mcts
from tests.test_go_mcts import CAPTURE, KOMI, state_from_board


def compiled_rollouts(board_size, komi, seed=0):
    torch.manual_seed(seed)
    return FastRollout.from_policy(RolloutPolicy(), board_size, komi)


def check_tree_against_pyspiel(mcts: MCTS, state, max_nodes: int = 400) -> int:
    """Walk the tree breadth first, replaying each edge in pyspiel; returns the nodes checked."""
    queue, checked = [(mcts.root, state.clone())], 0
    while queue and checked < max_nodes:
        node, s = queue.pop(0)
        checked += 1
        assert node.terminal == s.is_terminal()
        if node.terminal:
            assert node.returns == pytest.approx(s.returns())
            continue
        assert node.player == s.current_player()
        if not node.expanded:
            continue
        legal = set(s.legal_actions())
        assert set(node.actions.tolist()) <= legal
        # the sensible moves are pyspiel's legal moves minus own-eye fills, plus pass
        assert s.num_distinct_actions() - 1 in node.actions.tolist()
        for a, child in zip(node.actions.tolist(), node.children):
            if child is not None:
                c = s.clone()
                c.apply_action(int(a))
                queue.append((child, c))
    return checked


def root_board(mcts: MCTS) -> np.ndarray:
    c = mcts.root_board[0]
    return np.where(c == 1, 1, np.where(c == 2, -1, 0)).reshape(mcts.n, mcts.n)


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("opponent", ["self", "random"])
def test_games_of_the_search_agree_with_pyspiel_move_by_move(seed, opponent):
    n, komi = 5, 0.5
    fast = compiled_rollouts(n, komi, seed)
    mcts = MCTS(UniformPrior(), CompiledRolloutEvaluator(fast), MCTSConfig(simulations=48, batch_size=8), seed=seed)
    agent = MCTSAgent(mcts)
    other = agent if opponent == "self" else RandomAgent(seed)
    state = make_game(n, komi).new_initial_state()
    board = fb.FastBoard(n, komi)
    moves, checked = 0, 0
    while not state.is_terminal():
        mover = agent if (state.current_player() == 0 or opponent == "self") else other
        a = mover.select_action(state)
        assert a in state.legal_actions()
        if mover is agent and len(state.legal_actions()) > 1:
            assert (root_board(mcts) == board_from_state(state, n)).all()
            checked += check_tree_against_pyspiel(mcts, state)
        stones = int((board_from_state(state, n) != 0).sum())
        captured = board.play(a)
        state.apply_action(a)
        # same captures: the stones on pyspiel's board change as the compiled board says
        placed = 0 if a == n * n else 1
        assert int((board_from_state(state, n) != 0).sum()) == stones + placed - captured
        assert (board.board() == board_from_state(state, n)).all()
        moves += 1
    assert board.is_terminal()
    assert board.outcome() == state.returns()[0]
    assert moves >= 4 and checked > 50


def test_search_with_compiled_rollouts_finds_the_one_move_capture():
    state = state_from_board(CAPTURE, BLACK, KOMI)
    fast = compiled_rollouts(5, KOMI)
    mcts = MCTS(UniformPrior(), CompiledRolloutEvaluator(fast), MCTSConfig(simulations=300, batch_size=16), seed=0)
    root = mcts.search(state)
    best = mcts.best_action(root)
    assert best == gtp_to_action("E3", 5)
    # the capture wins every playout after it (Black owns the board): its Q is the exact +1 for Black
    i = int(np.flatnonzero(root.actions == best)[0])
    assert root.W[i] / root.N[i] > 0.9
    q = root.W / np.maximum(root.N, 1)
    assert q[i] == q.max() and root.N[i] == root.N.max()


def test_search_is_a_pure_function_of_seed_and_position():
    torch.manual_seed(0)
    prior = PolicyNet(board_size=9, filters=8, layers=3).eval()
    value = ValueNet(board_size=9, filters=8, layers=3, hidden=16).eval()
    fast = compiled_rollouts(9, 7.5)
    state = sample_states(1, 9, 7.5, seed=3, max_moves=40)[0]

    def run(seed):
        m = build_mcts(prior, value, fast, 0.5, MCTSConfig(simulations=64, batch_size=16), seed=seed)
        root = m.search(state)
        return m.best_action(root), root.N.copy(), root.W.copy()

    a1, n1, w1 = run(7)
    a2, n2, w2 = run(7)
    assert a1 == a2 and (n1 == n2).all() and (w1 == w2).all()
    _, n3, w3 = run(8)
    assert not ((n1 == n3).all() and np.allclose(w1, w3))  # the seed drives the playouts


def test_tree_grows_and_compacts_without_losing_statistics():
    state = make_game(5, 0.5).new_initial_state()
    fast = compiled_rollouts(5, 0.5)
    mcts = MCTS(UniformPrior(), CompiledRolloutEvaluator(fast), MCTSConfig(simulations=3000, batch_size=16), seed=0)
    mcts.tree = T.Tree(node_capacity=8, edge_capacity=16)  # forces growth many times
    root = mcts.search(state)
    assert root.N.sum() == 3000
    a = mcts.best_action(root)
    child = root.children[int(np.flatnonzero(root.actions == a)[0])]
    visits = child.N.sum()
    state.apply_action(a)
    mcts.config.simulations = 16
    assert mcts.search(state) is child and child.N.sum() == visits + 16
    assert mcts.tree.used[0] <= visits + 17


def test_deferred_expansion_agrees_with_pyspiel_and_caches_the_value_net():
    """AlphaGo's expansion threshold: leaves are revisited with new playouts before they get children."""
    torch.manual_seed(0)
    prior = PolicyNet(board_size=5, filters=8, layers=3).eval()
    value = ValueNet(board_size=5, filters=8, layers=3, hidden=16).eval()
    fast = compiled_rollouts(5, 0.5)
    calls = []
    mcts = build_mcts(prior, value, fast, 0.5, MCTSConfig(simulations=200, batch_size=8, expand_threshold=2), seed=0)
    inner = mcts.evaluator.value
    mcts.evaluator.value = lambda pos, rng: calls.append(len(pos)) or inner(pos, rng)
    state = make_game(5, 0.5).new_initial_state()
    state.apply_action(12)
    root = mcts.search(state)
    assert root.N.sum() == 200
    # v_θ runs once per node (the root's included), not once per simulation
    used = mcts.tree.used[0]
    assert sum(calls) == used - int((mcts.tree.nodes[T.TERMINAL][:used] != 0).sum())
    assert sum(calls) < 200
    # a node has children only after more than 2 visits as a leaf
    n_used = mcts.tree.used[0]
    expanded = mcts.tree.nodes[T.EXPANDED][:n_used] != 0
    assert (mcts.tree.nodes[T.VISITED][:n_used][expanded][1:] > 2).all()
    check_tree_against_pyspiel(mcts, state)
    with pytest.raises(ValueError, match="expand_threshold"):
        MCTSConfig(expand_threshold=-1)


def test_playouts_from_compiled_boards_equal_playouts_from_pyspiel_states():
    fast = compiled_rollouts(9, 7.5, seed=1)
    states = sample_states(5, 9, 7.5, seed=2, max_moves=50)
    stack = fb.new_stack(9, 8)
    for i, s in enumerate(states):
        board = fb.FastBoard.from_moves(s.history(), 9, 7.5)
        fb.store_row(board.b, stack, i)
        copy = fb.FastBoard(9, 7.5)
        fb.load_row(stack, i, copy.b)
        assert (copy.board() == board_from_state(s, 9)).all() and copy.to_play() == board.to_play()
    np.testing.assert_array_equal(fast.playout_boards(stack, len(states), 11), fast.playout_many(states, 11))


def test_compiled_rollouts_for_another_komi_are_rejected():
    mcts = MCTS(UniformPrior(), CompiledRolloutEvaluator(compiled_rollouts(5, 7.5)), MCTSConfig(simulations=4))
    with pytest.raises(ValueError, match="komi"):
        mcts.search(make_game(5, 0.5).new_initial_state())
