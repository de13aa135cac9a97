"""The search tree in flat arrays, with selection, expansion and backup compiled (numba).

The PUCT tree of ``mcts`` (Silver et al. 2016, Methods "Search algorithm")
without a Python object or a pyspiel state per node:

* nodes are rows of ``first``, ``count`` (their edges are the slice
  first .. first + count of the edge arrays), ``player`` (1 Black, 2 White to
  move), ``terminal``, ``expanded``, ``vb`` (the leaf value **for Black**:
  the evaluation, or the exact Tromp-Taylor outcome of a finished game) and
  ``nsum`` = Σ_b N(s, b);
* edges are rows of ``action``, ``P``, ``N``, ``W`` and ``child`` (-1 until
  the descent first leaves the tree through the edge);
* positions are ``fast_board`` boards: a descent copies the root's board
  into a scratch board and plays the path's moves on it (a few µs), so no
  node stores a board; a new leaf's board is stored in a row of the leaf
  stack (``fast_board.new_stack``) for its features and its playout.

A batch of K descents with virtual loss (each pending edge counts
``vl`` extra visits, all lost) is one compiled call; a descent that ends on
a finished game is backed up at once with the exact value, the others wait
for the batch's evaluation and are backed up with

    N(s, a) += 1 - vl,   W(s, a) += vl + V_L · (+1 if the player of s is Black else -1).

The root is always node 0: moving the root to a subtree (tree reuse)
compacts that subtree into fresh arrays.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

import pglab.go.rules.fast_board as fb

# node fields, edge fields: positions in the tuples ``Tree.nodes`` / ``Tree.edges``
FIRST, COUNT, PLAYER, TERMINAL, EXPANDED, VALUE_BLACK, NSUM, SLOT, VISITED, VCACHE = range(10)
ACTION, PRIOR, VISITS, VALUE, CHILD = range(5)
# the kinds of leaf a descent ends on: a new node expanded at once, a new node left as a leaf (priors
# deferred: AlphaGo's expansion threshold), a leaf visited again, a leaf visited again and now expanded
NEW_EXPAND, NEW_LEAF, REVISIT, REVISIT_EXPAND = range(4)
HISTORY = 8
"""most recent moves kept per leaf (for the networks' "turns since" planes)"""


def new_nodes(capacity: int) -> tuple:
    return (
        np.zeros(capacity, np.int64),
        np.zeros(capacity, np.int64),
        np.zeros(capacity, np.int8),
        np.zeros(capacity, np.int8),
        np.zeros(capacity, np.int8),
        np.zeros(capacity),
        np.zeros(capacity),
        np.full(capacity, -1, np.int64),
        np.zeros(capacity, np.int64),
        np.zeros(capacity),
    )


def new_edges(capacity: int) -> tuple:
    return (
        np.zeros(capacity, np.int64),
        np.zeros(capacity),
        np.zeros(capacity),
        np.zeros(capacity),
        np.full(capacity, -1, np.int64),
    )


@njit(cache=True, inline="always")
def _select(first, count, nsum, prior, visits, value, nd, c_puct) -> int:
    """The edge argmax_a Q + c P √max(1, ΣN) / (1 + N) of node nd (the first of equal scores)."""
    first_edge = first[nd]
    s = math.sqrt(max(1.0, nsum[nd]))
    best = -np.inf
    arg = first_edge
    for edge in range(first_edge, first_edge + count[nd]):
        n = visits[edge]
        q = value[edge] / n if n > 0 else 0.0
        v = q + c_puct * prior[edge] * (s / (1.0 + n))
        if v > best:
            best = v
            arg = edge
    return arg


@njit(cache=True)
def _backup(nodes, edges, path_node, path_edge, depth, vb, vl) -> None:
    player, nsum = nodes[PLAYER], nodes[NSUM]
    visits, value = edges[VISITS], edges[VALUE]
    for step in range(depth):
        node = path_node[step]
        edge = path_edge[step]
        visits[edge] += 1.0 - vl
        value[edge] += vl + (vb if player[node] == 1 else -vb)
        nsum[node] += 1.0 - vl


@njit(cache=True)
def descend_batch(
    nodes,
    edges,
    used,
    root_board,
    scratch,
    g,
    komi,
    k,
    c_puct,
    vl,
    leaves,
    leaf_node,
    leaf_hist,
    root_recent,
    path_node,
    path_edge,
    path_len,
    path_leaf,
    threshold,
    leaf_kind,
) -> int:
    """K descents from node 0 with virtual loss; returns the number of new leaves (their boards in ``leaves``).

    ``used`` = [nodes used, edges used]; the caller guarantees room for K new nodes.
    Paths that end on a finished game are backed up here; the others end on a
    leaf awaiting evaluation (``path_leaf``), shared when two descents reach it.
    With ``threshold`` m > 0 a new leaf is evaluated but not expanded; a descent
    that ends on it again gets a new playout (``leaf_kind`` REVISIT) and expands
    it once it has been visited more than m times (REVISIT_EXPAND).
    """
    first, count, player, terminal, expanded, value_black, nsum, slot, visited, vcache = nodes
    action, prior, visits, value, child = edges
    hist_len = leaf_hist.shape[1]
    nleaves = 0
    for j in range(k):
        fb.copy_board(root_board, scratch)
        node = 0
        depth = 0
        while True:
            edge = _select(first, count, nsum, prior, visits, value, node, c_puct)
            path_node[j, depth] = node
            path_edge[j, depth] = edge
            depth += 1
            visits[edge] += vl
            value[edge] -= vl
            nsum[node] += vl
            fb.play(scratch, g, action[edge])
            child_node = child[edge]
            revisit = (
                child_node >= 0 and terminal[child_node] == 0 and expanded[child_node] == 0 and slot[child_node] < 0
            )
            if child_node < 0 or revisit:
                if revisit:
                    visited[child_node] += 1
                    kind = REVISIT_EXPAND if visited[child_node] > threshold else REVISIT
                else:
                    child_node = used[0]
                    used[0] += 1
                    child[edge] = child_node
                    first[child_node] = 0
                    count[child_node] = 0
                    expanded[child_node] = 0
                    nsum[child_node] = 0.0
                    visited[child_node] = 1
                    vcache[child_node] = 0.0
                    player[child_node] = scratch[8][fb.TO_PLAY]
                    kind = NEW_EXPAND if threshold == 0 else NEW_LEAF
                if not revisit and fb.is_terminal(scratch, g):
                    terminal[child_node] = 1
                    value_black[child_node] = fb.outcome(scratch, g, komi)
                    slot[child_node] = -1
                else:
                    terminal[child_node] = 0
                    value_black[child_node] = 0.0
                    slot[child_node] = nleaves
                    fb.store_row(scratch, leaves, nleaves)
                    leaf_node[nleaves] = child_node
                    leaf_kind[nleaves] = kind
                    # the leaf's most recent moves: the path backwards, then the root's
                    hist_pos = 0
                    for step in range(depth - 1, -1, -1):
                        if hist_pos < hist_len:
                            leaf_hist[nleaves, hist_pos] = action[path_edge[j, step]]
                            hist_pos += 1
                    for i in range(root_recent.shape[0]):
                        if hist_pos < hist_len:
                            leaf_hist[nleaves, hist_pos] = root_recent[i]
                            hist_pos += 1
                    while hist_pos < hist_len:
                        leaf_hist[nleaves, hist_pos] = -1
                        hist_pos += 1
                    nleaves += 1
                break
            if terminal[child_node] != 0 or expanded[child_node] == 0:
                break
            node = child_node
        path_len[j] = depth
        path_leaf[j] = child_node
        if terminal[child_node] != 0:
            _backup(nodes, edges, path_node[j], path_edge[j], depth, value_black[child_node], vl)
    return nleaves


@njit(cache=True)
def leaf_inputs(leaves, count, g, boards, to_play, legal, sensible) -> None:
    """For the first ``count`` leaf boards: int8 boards (BLACK 1, WHITE -1), colour to move, legal and
    sensible masks (``fast_board.legal_mask`` / ``sensible_mask``)."""
    p = boards.shape[1]
    for i in range(count):
        color = leaves[0][i]
        for q in range(p):
            point_colour = color[q]
            boards[i, q] = 1 if point_colour == 1 else (-1 if point_colour == 2 else 0)
        b = (
            leaves[0][i],
            leaves[1][i],
            leaves[2][i],
            leaves[3][i],
            leaves[4][i],
            leaves[5][i],
            leaves[6][i],
            leaves[7][i],
            leaves[8][i],
            leaves[9][i],
            leaves[10][i],
        )
        to_play[i] = 1 if b[8][fb.TO_PLAY] == 1 else -1
        fb.legal_mask(b, g, legal[i])
        fb.sensible_mask(b, g, sensible[i])


@njit(cache=True)
def expand_leaves(nodes, edges, used, leaf_node, count, priors, sensible, values, expand, vnet) -> None:
    """Give each leaf its value and, where ``expand``, its edges (the sensible moves, priors renormalised).

    ``values`` are from the leaf's player to move; ``vb`` stores them for
    Black; ``vnet`` (the value network's part, for later visits) is cached.
    """
    first, ncount, player, terminal, expanded, value_black, nsum, slot, visited, vcache = nodes
    action, prior, visits, value, child = edges
    n_moves = priors.shape[1]
    for i in range(count):
        node = leaf_node[i]
        slot[node] = -1
        vcache[node] = vnet[i]
        value_black[node] = values[i] if player[node] == 1 else -values[i]
        if not expand[i]:
            continue
        first_edge = used[1]
        n_edges = 0
        total = 0.0
        for a in range(n_moves):
            if sensible[i, a]:
                action[first_edge + n_edges] = a
                prior[first_edge + n_edges] = priors[i, a]
                total += priors[i, a]
                visits[first_edge + n_edges] = 0.0
                value[first_edge + n_edges] = 0.0
                child[first_edge + n_edges] = -1
                n_edges += 1
        for edge in range(first_edge, first_edge + n_edges):
            prior[edge] = prior[edge] / total if total > 0 else 1.0 / n_edges
        first[node] = first_edge
        ncount[node] = n_edges
        used[1] += n_edges
        expanded[node] = 1


@njit(cache=True)
def backup_paths(nodes, edges, path_node, path_edge, path_len, path_leaf, k, vl) -> None:
    """Back up every descent of the batch that ended on a (now evaluated) non-terminal leaf."""
    terminal, value_black = nodes[TERMINAL], nodes[VALUE_BLACK]
    for j in range(k):
        leaf = path_leaf[j]
        if terminal[leaf] == 0:
            _backup(nodes, edges, path_node[j], path_edge[j], path_len[j], value_black[leaf], vl)


@njit(cache=True)
def compact(nodes, edges, root, new_nodes_, new_edges_, used, remap) -> None:
    """Copy the subtree of ``root`` into fresh arrays with ``root`` as node 0 (breadth first).

    ``remap[old] = new`` index (or -1) for the caller's node handles; ``used`` gets the new sizes.
    """
    for i in range(remap.shape[0]):
        remap[i] = -1
    queue = np.empty(used[0], np.int64)
    queue[0] = root
    remap[root] = 0
    head, tail, next_edge = 0, 1, 0
    while head < tail:
        old = queue[head]
        new = remap[old]
        head += 1
        new_nodes_[FIRST][new] = next_edge
        new_nodes_[COUNT][new] = nodes[COUNT][old]
        new_nodes_[PLAYER][new] = nodes[PLAYER][old]
        new_nodes_[TERMINAL][new] = nodes[TERMINAL][old]
        new_nodes_[EXPANDED][new] = nodes[EXPANDED][old]
        new_nodes_[VALUE_BLACK][new] = nodes[VALUE_BLACK][old]
        new_nodes_[NSUM][new] = nodes[NSUM][old]
        new_nodes_[SLOT][new] = -1
        new_nodes_[VISITED][new] = nodes[VISITED][old]
        new_nodes_[VCACHE][new] = nodes[VCACHE][old]
        old_first = nodes[FIRST][old]
        for i in range(nodes[COUNT][old]):
            old_edge, new_edge = old_first + i, next_edge + i
            new_edges_[ACTION][new_edge] = edges[ACTION][old_edge]
            new_edges_[PRIOR][new_edge] = edges[PRIOR][old_edge]
            new_edges_[VISITS][new_edge] = edges[VISITS][old_edge]
            new_edges_[VALUE][new_edge] = edges[VALUE][old_edge]
            child_node = edges[CHILD][old_edge]
            if child_node >= 0:
                remap[child_node] = tail
                queue[tail] = child_node
                tail += 1
                new_edges_[CHILD][new_edge] = remap[child_node]
            else:
                new_edges_[CHILD][new_edge] = -1
        next_edge += nodes[COUNT][old]
    used[0] = tail
    used[1] = next_edge


class Tree:
    """The arrays of one search tree, grown by doubling; node 0 is the root."""

    def __init__(self, node_capacity: int = 1024, edge_capacity: int = 1024 * 82):
        self.nodes, self.edges = new_nodes(node_capacity), new_edges(edge_capacity)
        self.used = np.zeros(2, np.int64)

    def clear(self) -> None:
        self.used[:] = 0

    def new_root(self, player: int) -> None:
        """A tree of one unexpanded, non-terminal node (``player`` 1 Black / 2 White to move)."""
        self.used[:] = (1, 0)
        n = self.nodes
        n[FIRST][0] = n[COUNT][0] = n[TERMINAL][0] = n[EXPANDED][0] = 0
        n[PLAYER][0], n[VALUE_BLACK][0], n[NSUM][0], n[SLOT][0], n[VISITED][0] = player, 0.0, 0.0, -1, 1

    def reserve(self, nodes: int, edges: int) -> None:
        """Room for ``nodes`` more nodes and ``edges`` more edges."""
        need_n, need_e = self.used[0] + nodes, self.used[1] + edges
        if need_n > len(self.nodes[0]):
            self.nodes = _grow(self.nodes, need_n)
        if need_e > len(self.edges[0]):
            self.edges = _grow(self.edges, need_e)

    def reroot(self, node: int) -> np.ndarray:
        """Make ``node`` the root (its subtree kept, the rest dropped); returns old -> new indices."""
        remap = np.full(len(self.nodes[0]), -1, np.int64)
        nodes, edges = new_nodes(len(self.nodes[0])), new_edges(len(self.edges[0]))
        compact(self.nodes, self.edges, node, nodes, edges, self.used, remap)
        self.nodes, self.edges = nodes, edges
        return remap

    def edge_slice(self, node: int) -> slice:
        first_edge = int(self.nodes[FIRST][node])
        return slice(first_edge, first_edge + int(self.nodes[COUNT][node]))


def _grow(arrays: tuple, need: int) -> tuple:
    size = len(arrays[0])
    while size < need:
        size *= 2
    out = []
    for array in arrays:
        b = np.full(size, -1 if array.dtype == np.int64 and array is arrays[-1] else 0, array.dtype)
        b[: len(array)] = array
        out.append(b)
    return tuple(out)
