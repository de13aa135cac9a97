"""PUCT Monte-Carlo tree search over pyspiel Go states (Silver et al. 2016, Methods "Search algorithm").

Each edge (s, a) stores a prior P(s, a), a visit count N(s, a) and a total
value W(s, a); Q(s, a) = W / N (0 before the first visit). A simulation
descends from the root by

    a_t = argmax_a  Q(s_t, a) + c_puct P(s_t, a) √(Σ_b N(s_t, b)) / (1 + N(s_t, a))     (PUCT)

until it leaves the tree, expands the new leaf s_L with the priors of the
``prior`` (p_sigma), evaluates it with the ``evaluator`` (V(s_L) = (1 - λ)
v_θ + λ z_L, see ``evaluators``) and backs V up: every edge on the path gets
the value from the view of the player who chose it (two players, zero sum:
+V for the leaf's player to move, -V for the other). Terminal states are
scored exactly (Tromp-Taylor). The move played is the most visited.

Batching: with ``batch_size`` K > 1 a search collects K leaves before one
network call, steering the descents apart with a virtual loss (each pending
edge counts as ``virtual_loss`` extra visits that were all lost); the loss is
removed on backup. K = 1 is the sequential search. Two descents that reach
the same new leaf share its evaluation (both back it up).

Own-eye fills are never searched (AlphaGo's "sensible" rule); pass is
always a candidate, so a finished position can end by two passes.

The tree lives in flat arrays and its positions on the compiled board
(``search.tree``, ``rules.fast_board``: pyspiel's rules, checked against
pyspiel in the tests): the K descents of a batch, the expansion of the new
leaves and the backups are compiled calls; Python only calls the networks
and the playouts once per batch. ``search`` returns a ``NodeView`` of the
root (``actions``, ``P``, ``N``, ``W``, ``children`` as in a tree of nodes).
"""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING, Annotated, Any

import numpy as np
import pyspiel
from pydantic import Field

import pglab.go.rules.fast_board as fb
from pglab.fields import Bool, Float, Int, ParamsModel
from pglab.go.rules.board import game_board_size, game_komi
from pglab.go.search import tree as T

if TYPE_CHECKING:  # the evaluators import torch: MCTSConfig validates without it (the GTP engine's start)
    from pglab.go.search.evaluators import Evaluator, Prior


class MCTSConfig(ParamsModel):
    """The search's settings (``go_eval.mcts`` in params.yaml)."""

    simulations: Annotated[int, Int(ge=1)] = Field(200, description="simulations per move (one leaf evaluation each)")
    c_puct: Annotated[float, Float(ge=0.0)] = Field(5.0, description="exploration constant of PUCT (AlphaGo: 5)")
    batch_size: Annotated[int, Int(ge=1)] = Field(8, description="leaves per network call (1 = sequential search)")
    virtual_loss: Annotated[float, Float(ge=0.0)] = Field(
        1.0, description="visits counted as lost for an edge while its leaf awaits evaluation"
    )
    max_seconds: Annotated[float, Float(ge=0.0)] = Field(
        0.0, description="wall-clock cap per move (0 = none; a cap makes games depend on the machine)"
    )
    reuse_tree: Annotated[bool, Bool()] = Field(
        True, description="keep the subtree of the moves actually played for the next search"
    )
    expand_threshold: Annotated[int, Int(ge=0)] = Field(
        0,
        description="AlphaGo's n_thr: a new leaf gets v_theta and a playout but its p_sigma priors (its children) "
        "only once it has been visited more than this many times; each visit until then is a new playout with the "
        "cached v_theta (0 = every new leaf is expanded at once; needs a MixEvaluator when > 0)",
    )


class NodeView:
    """A node of the flat tree seen as an object: its edges as array views over its candidate actions."""

    __slots__ = ("mcts", "index")

    def __init__(self, mcts: MCTS, index: int):
        self.mcts, self.index = mcts, index

    def _edges(self, field: int) -> np.ndarray:
        t = self.mcts.tree
        return t.edges[field][t.edge_slice(self.index)]

    @property
    def terminal(self) -> bool:
        return bool(self.mcts.tree.nodes[T.TERMINAL][self.index])

    @property
    def expanded(self) -> bool:
        return bool(self.mcts.tree.nodes[T.EXPANDED][self.index])

    @property
    def player(self) -> int:
        """pyspiel's player to move (0 Black, 1 White), -1 at the end of the game."""
        return -1 if self.terminal else int(self.mcts.tree.nodes[T.PLAYER][self.index]) - 1

    @property
    def returns(self) -> list[float] | None:
        """pyspiel's ``returns()`` of a finished game (Black, White), else None."""
        if not self.terminal:
            return None
        z = float(self.mcts.tree.nodes[T.VALUE_BLACK][self.index])
        return [z, -z]

    @property
    def value(self) -> float | None:
        """The leaf evaluation from the player to move's view (None before it)."""
        if not self.expanded:
            return None
        leaf_value = float(self.mcts.tree.nodes[T.VALUE_BLACK][self.index])
        return leaf_value if self.player == 0 else -leaf_value

    @property
    def actions(self) -> np.ndarray:
        return self._edges(T.ACTION)

    @property
    def P(self) -> np.ndarray:
        return self._edges(T.PRIOR)

    @property
    def N(self) -> np.ndarray:
        return self._edges(T.VISITS)

    @property
    def W(self) -> np.ndarray:
        return self._edges(T.VALUE)

    @property
    def children(self) -> list[NodeView | None]:
        return [None if child < 0 else self.mcts.view(int(child)) for child in self._edges(T.CHILD)]


class MCTS:
    """PUCT search with a prior and a leaf evaluator; ``search(state)`` returns the root."""

    def __init__(self, prior: Prior, evaluator: Evaluator, config: MCTSConfig | None = None, seed=0):
        self.prior, self.evaluator = prior, evaluator
        self.config = config or MCTSConfig()
        self.rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        self.tree = T.Tree()
        self.root: NodeView | None = None
        self.root_history: list[int] | None = None  # the moves from the empty board to the root
        self._root_state: pyspiel.State | None = None
        self._views: dict[int, NodeView] = {}
        self._board_key: tuple[int, float, int] | None = None
        self.simulations_run = 0  # over the search's life (for simulations / s)
        self.evaluations = 0  # leaves sent to the evaluator
        self.network_calls = 0

    def view(self, index: int) -> NodeView:
        """The (one) NodeView of node ``index``."""
        v = self._views.get(index)
        if v is None:
            v = self._views[index] = NodeView(self, index)
        return v

    # ------------------------------------------------------------ buffers
    def _buffers(self, board_size: int, komi: float) -> None:
        """Compiled boards and per-batch arrays for this board size and batch size."""
        k = max(1, self.config.batch_size)
        key = (board_size, komi, k)
        if key == self._board_key:
            return
        fast = getattr(getattr(self.evaluator, "rollout", self.evaluator), "fast", None)
        if (
            fast is not None
            and hasattr(fast, "playout_boards")
            and (fast.board_size != board_size or fast.komi != komi)
        ):
            raise ValueError(
                f"the compiled rollouts are for {fast.board_size}x{fast.board_size} komi {fast.komi}, "
                f"the game is {board_size}x{board_size} komi {komi}"
            )
        self._board_key = key
        self.n, self.komi, self.k = board_size, komi, k
        p = board_size * board_size
        self.g = fb.geometry(board_size)
        self.root_board, self.scratch = fb.new_arrays(board_size), fb.new_arrays(board_size)
        self.leaves = fb.new_stack(board_size, k)
        depth = self.g[6] + 2
        self.leaf_node = np.zeros(k, np.int64)
        self.leaf_kind = np.zeros(k, np.int8)
        self.leaf_hist = np.full((k, T.HISTORY), -1, np.int64)
        self.path_node = np.zeros((k, depth), np.int64)
        self.path_edge = np.zeros((k, depth), np.int64)
        self.path_len = np.zeros(k, np.int64)
        self.path_leaf = np.zeros(k, np.int64)
        self.in_boards = np.zeros((k, p), np.int8)
        self.in_to_play = np.zeros(k, np.int8)
        self.in_legal = np.zeros((k, p + 1), bool)
        self.in_sensible = np.zeros((k, p + 1), bool)
        self.root_history = None

    # --------------------------------------------------------------- leaves
    def _leaf_moves(self, count: int, root_only: bool) -> list[list[int]]:
        """The moves from the root to each of the ``count`` new leaves (for pyspiel states on demand)."""
        if root_only:
            return [[]]
        actions = self.tree.edges[T.ACTION]
        by_leaf: dict[int, list[int]] = {}
        for j in range(self._k_batch):
            by_leaf.setdefault(int(self.path_leaf[j]), actions[self.path_edge[j, : self.path_len[j]]].tolist())
        return [by_leaf[int(self.leaf_node[i])] for i in range(count)]

    def _evaluate(self, count: int, root_only: bool = False) -> None:
        """Expand and evaluate the ``count`` new leaves (boards in ``self.leaves``) in one batch."""
        T.leaf_inputs(self.leaves, count, self.g, self.in_boards, self.in_to_play, self.in_legal, self.in_sensible)
        root_state = self._root_state

        def make_states():
            if root_state is None:
                raise RuntimeError("no root: call search(state) first")
            out = []
            for path in self._leaf_moves(count, root_only):
                s = root_state.clone()
                for a in path:
                    s.apply_action(int(a))
                out.append(s)
            return out

        kind = self.leaf_kind[:count]
        expand = (kind == T.NEW_EXPAND) | (kind == T.REVISIT_EXPAND)
        fresh = (kind == T.NEW_EXPAND) | (kind == T.NEW_LEAF)

        from pglab.go.search.evaluators import Positions

        def positions(rows):
            """Positions of the leaves ``rows`` (all: with their compiled boards, for the playouts)."""
            every = rows is None
            rows = np.arange(count) if every else np.flatnonzero(rows)
            return Positions.from_arrays(
                self.n,
                self.in_boards[rows].reshape(len(rows), self.n, self.n),
                self.in_to_play[rows],
                self.in_legal[rows],
                self.in_sensible[rows],
                self.leaf_hist[rows],
                leaves=self.leaves if every else None,
                make_states=(lambda: [s for i, s in enumerate(make_states()) if i in set(rows.tolist())]),
            )

        n_actions = self.n * self.n + 1
        priors = np.zeros((count, n_actions))
        vnet = np.zeros(count)
        mix = getattr(self.evaluator, "lam", None) is not None and hasattr(self.evaluator, "rollout")
        if self.config.expand_threshold > 0 and not mix:
            raise ValueError("expand_threshold > 0 needs a MixEvaluator (the cached v_θ and new playouts)")
        if expand.all() and fresh.all():
            pos = positions(None)
            priors[:] = self.prior(pos)
            values = np.asarray(self.evaluator(pos, self.rng), dtype=np.float64)
        else:
            # AlphaGo's deferred expansion: priors where expanded, v_θ where new, a playout everywhere
            mix_evaluator: Any = self.evaluator  # a MixEvaluator (duck-typed as ``mix`` above): value, rollout and lam
            lam = mix_evaluator.lam
            if expand.any():
                priors[expand] = self.prior(positions(expand))
            cached = self.tree.nodes[T.VCACHE][self.leaf_node[:count]]
            vnet = np.where(fresh, 0.0, cached)
            if lam < 1 and fresh.any():
                vnet[fresh] = mix_evaluator.value(positions(fresh), self.rng)
            values = (1 - lam) * vnet
            if lam > 0:
                values = values + lam * np.asarray(mix_evaluator.rollout(positions(None), self.rng), dtype=np.float64)
        self.tree.reserve(0, count * n_actions)
        T.expand_leaves(
            self.tree.nodes,
            self.tree.edges,
            self.tree.used,
            self.leaf_node,
            count,
            np.ascontiguousarray(priors),
            self.in_sensible,
            np.ascontiguousarray(values),
            expand,
            np.ascontiguousarray(vnet),
        )
        self.evaluations += count
        self.network_calls += 1

    # --------------------------------------------------------------- search
    def _reuse(self, history: list[int]) -> int | None:
        """The node of the stored tree at ``history`` if it extends the last root's (expanded, not terminal)."""
        old = self.root_history
        if not self.config.reuse_tree or old is None or not self.tree.nodes[T.EXPANDED][0]:
            return None
        if len(history) < len(old) or history[: len(old)] != old:
            return None
        node = 0
        for a in history[len(old) :]:
            if not self.tree.nodes[T.EXPANDED][node]:
                return None
            s = self.tree.edge_slice(node)
            hit = np.flatnonzero(self.tree.edges[T.ACTION][s] == a)
            if not len(hit):
                return None
            node = int(self.tree.edges[T.CHILD][s.start + hit[0]])
            if node < 0:
                return None
        nodes = self.tree.nodes
        return node if nodes[T.EXPANDED][node] and not nodes[T.TERMINAL][node] else None

    def _set_root(self, state: pyspiel.State) -> None:
        history = [int(a) for a in state.history()]
        node = self._reuse(history)
        if node is None:
            self.tree.new_root(1 if state.current_player() == 0 else 2)
            self._views = {}
        elif node != 0:
            remap = self.tree.reroot(node)
            views, self._views = self._views, {}
            for old, value in views.items():
                if remap[old] >= 0:
                    value.index = int(remap[old])
                    self._views[value.index] = value
        fb.replay(self.root_board, self.g, np.asarray(history, dtype=np.int64))
        self.root_history = history
        self._root_state = state.clone()
        self.root_recent = np.asarray(history[::-1][: T.HISTORY], dtype=np.int64)

    def search(self, state: pyspiel.State) -> NodeView:
        """Run ``simulations`` simulations from ``state`` (not modified); returns the root."""
        if state.is_terminal():
            raise ValueError("cannot search from a terminal state")
        cfg = self.config
        self._buffers(game_board_size(state.get_game()), game_komi(state.get_game()))
        self._set_root(state)
        tree = self.tree
        if not tree.nodes[T.EXPANDED][0]:
            fb.store_row(self.root_board, self.leaves, 0)
            self.leaf_node[0] = 0
            self.leaf_kind[0] = T.NEW_EXPAND
            self.leaf_hist[0, :] = -1
            self.leaf_hist[0, : len(self.root_recent)] = self.root_recent
            self._evaluate(1, root_only=True)
        deadline = time.perf_counter() + cfg.max_seconds if cfg.max_seconds > 0 else math.inf
        c_puct, virtual_loss = float(cfg.c_puct), float(cfg.virtual_loss)
        done = 0
        while done < cfg.simulations and (done == 0 or time.perf_counter() < deadline):
            k = min(self.k, cfg.simulations - done)
            self._k_batch = k
            tree.reserve(k, 0)
            count = T.descend_batch(
                tree.nodes,
                tree.edges,
                tree.used,
                self.root_board,
                self.scratch,
                self.g,
                self.komi,
                k,
                c_puct,
                virtual_loss,
                self.leaves,
                self.leaf_node,
                self.leaf_hist,
                self.root_recent,
                self.path_node,
                self.path_edge,
                self.path_len,
                self.path_leaf,
                int(cfg.expand_threshold),
                self.leaf_kind,
            )
            if count:
                self._evaluate(count)
            T.backup_paths(
                tree.nodes, tree.edges, self.path_node, self.path_edge, self.path_len, self.path_leaf, k, virtual_loss
            )
            done += k
        self.simulations_run += done
        self.root = self.view(0)
        return self.root

    def best_action(self, root: NodeView) -> int:
        """The most visited root action (ties: the higher Q, then the higher prior)."""
        n, total_value = root.N, root.W
        q = np.divide(total_value, n, out=np.zeros_like(total_value), where=n > 0)
        order = np.lexsort((root.P, q, n))
        return int(root.actions[order[-1]])

    def reset(self) -> None:
        self.root = None
        self.root_history = None
        self._views = {}


class MCTSAgent:
    """An ``Agent`` that plays the most visited move of an MCTS search."""

    def __init__(self, mcts: MCTS, name: str = "mcts"):
        self.mcts, self.name = mcts, name

    def reset(self) -> None:
        self.mcts.reset()

    def select_action(self, state: pyspiel.State) -> int:
        legal = state.legal_actions()
        if len(legal) == 1:
            return int(legal[0])
        return self.mcts.best_action(self.mcts.search(state))


def build_mcts(
    prior_net=None,
    value_net=None,
    rollout_policy=None,
    lam: float = 0.5,
    config: MCTSConfig | None = None,
    seed=0,
    random_rollouts: bool = False,
    playout=None,
    playout_many=None,
) -> MCTS:
    """The search of AlphaGo's variants from models (None = leave that component out).

    ``prior_net`` None gives uniform priors (AlphaGo's "no policy network"
    variants); the rollouts use ``playout`` / ``playout_many`` if given, else
    ``rollout_policy`` (a ``FastRollout``: compiled playouts straight from the
    tree's boards; a numpy ``RolloutPolicy``: its batched numpy playouts), else
    uniformly random ones with ``random_rollouts``. A ``playout_many`` that is
    a ``FastRollout``'s method runs from the tree's compiled boards as well.
    """
    from pglab.go.models.rollout_compiled import FastRollout
    from pglab.go.search.evaluators import (
        CompiledRolloutEvaluator,
        MixEvaluator,
        PolicyPrior,
        RolloutEvaluator,
        UniformPrior,
        ValueNetEvaluator,
    )

    prior = PolicyPrior(prior_net, optimize=True) if prior_net is not None else UniformPrior()
    value = ValueNetEvaluator(value_net, optimize=True) if value_net is not None else None
    rollout: Evaluator | None = None
    if lam > 0:
        fast = getattr(playout_many, "__self__", None)
        if isinstance(fast, FastRollout) and playout_many == fast.playout_many:
            rollout = CompiledRolloutEvaluator(fast)
        elif playout_many is not None or playout is not None:
            rollout = RolloutEvaluator(playout_many=playout_many, playout=playout)
        elif isinstance(rollout_policy, FastRollout):
            rollout = CompiledRolloutEvaluator(rollout_policy)
        elif rollout_policy is not None:
            rollout = RolloutEvaluator.policy(rollout_policy)
        elif random_rollouts:
            rollout = RolloutEvaluator.random()
    if rollout is None and config is not None and config.expand_threshold > 0:
        # Without playouts a revisit of an unexpanded leaf backs up the same cached v_theta again: the
        # threshold would only spend simulations, so a search without rollouts expands every new leaf.
        config = config.model_copy(update={"expand_threshold": 0})
    return MCTS(prior, MixEvaluator(value, rollout, lam), config, seed)
