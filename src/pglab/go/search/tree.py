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
FIRST, COUNT, PLAYER, TERMINAL, EXPANDED, VB, NSUM, SLOT, VISITED, VCACHE = range(10)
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
    f = first[nd]
    s = math.sqrt(max(1.0, nsum[nd]))
    best = -np.inf
    arg = f
    for e in range(f, f + count[nd]):
        n = visits[e]
        q = value[e] / n if n > 0 else 0.0
        v = q + c_puct * prior[e] * (s / (1.0 + n))
        if v > best:
            best = v
            arg = e
    return arg


@njit(cache=True)
def _backup(nodes, edges, path_node, path_edge, depth, vb, vl) -> None:
    player, nsum = nodes[PLAYER], nodes[NSUM]
    visits, value = edges[VISITS], edges[VALUE]
    for d in range(depth):
        nd = path_node[d]
        e = path_edge[d]
        visits[e] += 1.0 - vl
        value[e] += vl + (vb if player[nd] == 1 else -vb)
        nsum[nd] += 1.0 - vl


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
    first, count, player, terminal, expanded, vb, nsum, slot, visited, vcache = nodes
    action, prior, visits, value, child = edges
    hist_len = leaf_hist.shape[1]
    nleaves = 0
    for j in range(k):
        fb.copy_board(root_board, scratch)
        nd = 0
        depth = 0
        while True:
            e = _select(first, count, nsum, prior, visits, value, nd, c_puct)
            path_node[j, depth] = nd
            path_edge[j, depth] = e
            depth += 1
            visits[e] += vl
            value[e] -= vl
            nsum[nd] += vl
            fb.play(scratch, g, action[e])
            ch = child[e]
            revisit = ch >= 0 and terminal[ch] == 0 and expanded[ch] == 0 and slot[ch] < 0
            if ch < 0 or revisit:
                if revisit:
                    visited[ch] += 1
                    kind = REVISIT_EXPAND if visited[ch] > threshold else REVISIT
                else:
                    ch = used[0]
                    used[0] += 1
                    child[e] = ch
                    first[ch] = 0
                    count[ch] = 0
                    expanded[ch] = 0
                    nsum[ch] = 0.0
                    visited[ch] = 1
                    vcache[ch] = 0.0
                    player[ch] = scratch[8][fb.TO_PLAY]
                    kind = NEW_EXPAND if threshold == 0 else NEW_LEAF
                if not revisit and fb.is_terminal(scratch, g):
                    terminal[ch] = 1
                    vb[ch] = fb.outcome(scratch, g, komi)
                    slot[ch] = -1
                else:
                    terminal[ch] = 0
                    vb[ch] = 0.0
                    slot[ch] = nleaves
                    fb.store_row(scratch, leaves, nleaves)
                    leaf_node[nleaves] = ch
                    leaf_kind[nleaves] = kind
                    # the leaf's most recent moves: the path backwards, then the root's
                    h = 0
                    for d in range(depth - 1, -1, -1):
                        if h < hist_len:
                            leaf_hist[nleaves, h] = action[path_edge[j, d]]
                            h += 1
                    for i in range(root_recent.shape[0]):
                        if h < hist_len:
                            leaf_hist[nleaves, h] = root_recent[i]
                            h += 1
                    while h < hist_len:
                        leaf_hist[nleaves, h] = -1
                        h += 1
                    nleaves += 1
                break
            if terminal[ch] != 0 or expanded[ch] == 0:
                break
            nd = ch
        path_len[j] = depth
        path_leaf[j] = ch
        if terminal[ch] != 0:
            _backup(nodes, edges, path_node[j], path_edge[j], depth, vb[ch], vl)
    return nleaves


@njit(cache=True)
def leaf_inputs(leaves, count, g, boards, to_play, legal, sensible) -> None:
    """For the first ``count`` leaf boards: int8 boards (BLACK 1, WHITE -1), colour to move, legal and
    sensible masks (``fast_board.legal_mask`` / ``sensible_mask``)."""
    p = boards.shape[1]
    for i in range(count):
        color = leaves[0][i]
        for q in range(p):
            c = color[q]
            boards[i, q] = 1 if c == 1 else (-1 if c == 2 else 0)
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
    first, ncount, player, terminal, expanded, vb, nsum, slot, visited, vcache = nodes
    action, prior, visits, value, child = edges
    m = priors.shape[1]
    for i in range(count):
        nd = leaf_node[i]
        slot[nd] = -1
        vcache[nd] = vnet[i]
        vb[nd] = values[i] if player[nd] == 1 else -values[i]
        if not expand[i]:
            continue
        f = used[1]
        c = 0
        total = 0.0
        for a in range(m):
            if sensible[i, a]:
                action[f + c] = a
                prior[f + c] = priors[i, a]
                total += priors[i, a]
                visits[f + c] = 0.0
                value[f + c] = 0.0
                child[f + c] = -1
                c += 1
        for e in range(f, f + c):
            prior[e] = prior[e] / total if total > 0 else 1.0 / c
        first[nd] = f
        ncount[nd] = c
        used[1] += c
        expanded[nd] = 1


@njit(cache=True)
def backup_paths(nodes, edges, path_node, path_edge, path_len, path_leaf, k, vl) -> None:
    """Back up every descent of the batch that ended on a (now evaluated) non-terminal leaf."""
    terminal, vb = nodes[TERMINAL], nodes[VB]
    for j in range(k):
        leaf = path_leaf[j]
        if terminal[leaf] == 0:
            _backup(nodes, edges, path_node[j], path_edge[j], path_len[j], vb[leaf], vl)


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
    head, tail, ne = 0, 1, 0
    while head < tail:
        old = queue[head]
        new = remap[old]
        head += 1
        new_nodes_[FIRST][new] = ne
        new_nodes_[COUNT][new] = nodes[COUNT][old]
        new_nodes_[PLAYER][new] = nodes[PLAYER][old]
        new_nodes_[TERMINAL][new] = nodes[TERMINAL][old]
        new_nodes_[EXPANDED][new] = nodes[EXPANDED][old]
        new_nodes_[VB][new] = nodes[VB][old]
        new_nodes_[NSUM][new] = nodes[NSUM][old]
        new_nodes_[SLOT][new] = -1
        new_nodes_[VISITED][new] = nodes[VISITED][old]
        new_nodes_[VCACHE][new] = nodes[VCACHE][old]
        f0 = nodes[FIRST][old]
        for i in range(nodes[COUNT][old]):
            e, d = f0 + i, ne + i
            new_edges_[ACTION][d] = edges[ACTION][e]
            new_edges_[PRIOR][d] = edges[PRIOR][e]
            new_edges_[VISITS][d] = edges[VISITS][e]
            new_edges_[VALUE][d] = edges[VALUE][e]
            ch = edges[CHILD][e]
            if ch >= 0:
                remap[ch] = tail
                queue[tail] = ch
                tail += 1
                new_edges_[CHILD][d] = remap[ch]
            else:
                new_edges_[CHILD][d] = -1
        ne += nodes[COUNT][old]
    used[0] = tail
    used[1] = ne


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
        n[PLAYER][0], n[VB][0], n[NSUM][0], n[SLOT][0], n[VISITED][0] = player, 0.0, 0.0, -1, 1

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
        f = int(self.nodes[FIRST][node])
        return slice(f, f + int(self.nodes[COUNT][node]))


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
