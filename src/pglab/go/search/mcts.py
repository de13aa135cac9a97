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
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import pyspiel

from pglab.go.search.evaluators import Evaluator, Positions, Prior


@dataclass
class MCTSConfig:
    simulations: int = 200
    """simulations per move (one leaf evaluation each)"""
    c_puct: float = 5.0
    """exploration constant of PUCT (AlphaGo: 5)"""
    batch_size: int = 8
    """leaves per network call (1 = sequential search)"""
    virtual_loss: float = 1.0
    """visits counted as lost for an edge while its leaf awaits evaluation"""
    max_seconds: float = 0.0
    """wall-clock cap per move (0 = none; a cap makes games depend on the machine)"""
    reuse_tree: bool = True
    """keep the subtree of the moves actually played for the next search"""

    def __post_init__(self):
        if self.simulations < 1 or self.batch_size < 1:
            raise ValueError(f"simulations and batch_size must be >= 1, got {self.simulations}, {self.batch_size}")
        if self.c_puct < 0 or self.virtual_loss < 0 or self.max_seconds < 0:
            raise ValueError("c_puct, virtual_loss and max_seconds must be >= 0")


class Node:
    """A state in the tree; its edges are arrays over its candidate actions."""

    __slots__ = ("state", "player", "terminal", "returns", "actions", "P", "N", "W", "children", "value")

    def __init__(self, state: pyspiel.State):
        self.state = state
        self.terminal = state.is_terminal()
        self.player = -1 if self.terminal else state.current_player()
        self.returns = state.returns() if self.terminal else None
        self.actions = None   # set on expansion
        self.P = self.N = self.W = None
        self.children: list[Node | None] = []
        self.value = None     # the leaf evaluation, from self.player's view

    @property
    def expanded(self) -> bool:
        return self.actions is not None

    def expand(self, prior: np.ndarray, sensible: np.ndarray) -> None:
        self.actions = np.flatnonzero(sensible)
        p = prior[self.actions].astype(np.float64)
        total = p.sum()
        self.P = p / total if total > 0 else np.full(len(p), 1.0 / len(p))
        self.N = np.zeros(len(self.actions))
        self.W = np.zeros(len(self.actions))
        self.children = [None] * len(self.actions)

    def select(self, c_puct: float) -> int:
        """Index of argmax Q + u (the first visit follows the prior: √max(1, ΣN))."""
        n = self.N
        q = np.divide(self.W, n, out=np.zeros_like(self.W), where=n > 0)
        u = c_puct * self.P * (math.sqrt(max(1.0, n.sum())) / (1.0 + n))
        return int(np.argmax(q + u))

    def value_for(self, player: int, leaf: "Node") -> float:
        """The leaf's value from ``player``'s view."""
        if leaf.terminal:
            return float(leaf.returns[player])
        return leaf.value if player == leaf.player else -leaf.value


class MCTS:
    """PUCT search with a prior and a leaf evaluator; ``search(state)`` returns the root."""

    def __init__(self, prior: Prior, evaluator: Evaluator, config: MCTSConfig | None = None, seed=0):
        self.prior, self.evaluator = prior, evaluator
        self.config = config or MCTSConfig()
        self.rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        self.root: Node | None = None
        self.simulations_run = 0     # over the search's life (for simulations / s)
        self.evaluations = 0         # leaves sent to the evaluator
        self.network_calls = 0

    # --------------------------------------------------------------- leaves
    def _evaluate(self, nodes: list[Node]) -> None:
        """Expand and evaluate new non-terminal leaves in one batch."""
        pos = Positions([n.state for n in nodes])
        priors = self.prior(pos)
        values = self.evaluator(pos, self.rng)
        sensible = pos.sensible()
        for i, node in enumerate(nodes):
            node.expand(priors[i], sensible[i])
            node.value = float(values[i])
        self.evaluations += len(nodes)
        self.network_calls += 1

    def _descend(self, root: Node) -> tuple[list[tuple[Node, int]], Node]:
        """One descent with virtual loss; returns the path and the leaf (new, pending or terminal)."""
        c, vl = self.config.c_puct, self.config.virtual_loss
        node, path = root, []
        while True:
            i = node.select(c)
            path.append((node, i))
            node.N[i] += vl
            node.W[i] -= vl
            child = node.children[i]
            if child is None:
                state = node.state.clone()
                state.apply_action(int(node.actions[i]))
                child = node.children[i] = Node(state)
                return path, child
            if child.terminal or not child.expanded:
                return path, child
            node = child

    def _backup(self, path: list[tuple[Node, int]], leaf: Node) -> None:
        vl = self.config.virtual_loss
        for node, i in path:
            node.N[i] += 1 - vl
            node.W[i] += vl + node.value_for(node.player, leaf)

    # --------------------------------------------------------------- search
    def _root_for(self, state: pyspiel.State) -> Node:
        """The stored subtree for ``state`` if its history extends the last root's; else a new root."""
        root = self.root
        if self.config.reuse_tree and root is not None and root.expanded:
            old, new = root.state.history(), state.history()
            if len(new) >= len(old) and new[:len(old)] == old:
                node = root
                for a in new[len(old):]:
                    hit = np.flatnonzero(node.actions == a) if node.expanded else []
                    node = node.children[hit[0]] if len(hit) else None
                    if node is None:
                        break
                if node is not None and node.expanded and not node.terminal:
                    return node
        return Node(state.clone())

    def search(self, state: pyspiel.State) -> Node:
        """Run ``simulations`` simulations from ``state`` (not modified); returns the root."""
        if state.is_terminal():
            raise ValueError("cannot search from a terminal state")
        cfg = self.config
        root = self._root_for(state)
        if not root.expanded:
            self._evaluate([root])
        deadline = time.perf_counter() + cfg.max_seconds if cfg.max_seconds > 0 else math.inf
        done = 0
        while done < cfg.simulations and (done == 0 or time.perf_counter() < deadline):
            k = min(cfg.batch_size, cfg.simulations - done)
            pending: list[tuple[list, Node]] = []
            new: dict[int, Node] = {}
            for _ in range(k):
                path, leaf = self._descend(root)
                if leaf.terminal:
                    self._backup(path, leaf)   # exact value: no evaluation, no waiting
                else:
                    pending.append((path, leaf))
                    new[id(leaf)] = leaf
            if new:
                self._evaluate(list(new.values()))
            for path, leaf in pending:
                self._backup(path, leaf)
            done += k
        self.simulations_run += done
        self.root = root
        return root

    def best_action(self, root: Node) -> int:
        """The most visited root action (ties: the higher Q, then the higher prior)."""
        q = np.divide(root.W, root.N, out=np.zeros_like(root.W), where=root.N > 0)
        order = np.lexsort((root.P, q, root.N))
        return int(root.actions[order[-1]])

    def reset(self) -> None:
        self.root = None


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


def build_mcts(prior_net=None, value_net=None, rollout_policy=None, lam: float = 0.5,
               config: MCTSConfig | None = None, seed=0, random_rollouts: bool = False,
               playout=None, playout_many=None) -> MCTS:
    """The search of AlphaGo's variants from models (None = leave that component out).

    ``prior_net`` None gives uniform priors (AlphaGo's "no policy network"
    variants); the rollouts use ``playout`` / ``playout_many`` if given, else
    p_pi's batched numpy playouts, else uniformly random ones with
    ``random_rollouts``.
    """
    from pglab.go.search.evaluators import MixEvaluator, PolicyPrior, RolloutEvaluator, UniformPrior, ValueNetEvaluator

    prior = PolicyPrior(prior_net) if prior_net is not None else UniformPrior()
    value = ValueNetEvaluator(value_net) if value_net is not None else None
    rollout = None
    if lam > 0:
        if playout_many is not None or playout is not None:
            rollout = RolloutEvaluator(playout_many=playout_many, playout=playout)
        elif rollout_policy is not None:
            rollout = RolloutEvaluator.policy(rollout_policy)
        elif random_rollouts:
            rollout = RolloutEvaluator.random()
    return MCTS(prior, MixEvaluator(value, rollout, lam), config, seed)
