"""``features.encode_batch`` compiled (numba): the same uint8 planes, for the small batches of the search.

The numpy encoder labels groups and ORs bitsets over whole batches, which
costs a few ms per call whatever the batch size: at the 16 leaves per
network call of ``search.mcts`` that was a fifth of a move's time. This one
walks each board once (a flood fill per group, then every empty point's at
most 4 neighbouring groups) with the same definitions as
``features.tactics_batch`` and ``features.eyes_batch``:

    merged(p)   = {p} + own groups adjacent to p
    captured(p) = opponent groups adjacent to p with one liberty
    libs_after  = |(empty nbrs(p) | libs(own groups) | (captured & nbrs(merged))) - {p}|

and fills the planes of ``features.encode_batch`` in its order
(``features.plane_names``). The tests check the two encoders give equal
arrays on random and played positions, with and without ko masks, history
and the colour plane.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from pglab.go.models.features import _tables, num_planes
from pglab.go.rules.board import BLACK, WHITE


@njit(cache=True)
def _popcount(x: np.uint64) -> int:
    count = 0
    while x:
        x &= x - np.uint64(1)
        count += 1
    return count


@njit(cache=True)
def _encode(boards, to_play, history, legal, use_legal, bins, colour, nb, diag, edge, planes) -> None:
    """Fill ``planes`` (B, C, P), zeroed, from int8 ``boards`` (B, P); see the module docstring."""
    nbatch, p = boards.shape
    words = (p + 63) // 64
    gid = np.empty(p, np.int64)
    stack = np.empty(p, np.int64)
    g_color = np.empty(p, np.int8)
    g_size = np.empty(p, np.int64)
    g_libs = np.empty(p, np.int64)
    g_lib_bits = np.empty((p, words), np.uint64)
    g_stone_bits = np.empty((p, words), np.uint64)
    g_dil_bits = np.empty((p, words), np.uint64)
    union = np.empty(words, np.uint64)
    dil = np.empty(words, np.uint64)
    caps = np.empty(words, np.uint64)
    near = np.empty(4, np.int64)
    one = np.uint64(1)
    for b in range(nbatch):
        board = boards[b]
        player = to_play[b]
        # groups: flood fill, then liberties, stones and the dilation (all neighbours) as bitsets
        gid[:] = -1
        n_groups = 0
        for q in range(p):
            if board[q] == 0 or gid[q] >= 0:
                continue
            point_colour = board[q]
            g_color[n_groups], g_size[n_groups] = point_colour, 0
            g_lib_bits[n_groups, :] = 0
            g_stone_bits[n_groups, :] = 0
            g_dil_bits[n_groups, :] = 0
            gid[q] = n_groups
            stack[0] = q
            top = 1
            while top > 0:
                top -= 1
                s = stack[top]
                g_size[n_groups] += 1
                g_stone_bits[n_groups, s // 64] |= one << np.uint64(s % 64)
                for j in range(4):
                    t = nb[s, j]
                    if t == p:
                        continue
                    g_dil_bits[n_groups, t // 64] |= one << np.uint64(t % 64)
                    if board[t] == 0:
                        g_lib_bits[n_groups, t // 64] |= one << np.uint64(t % 64)
                    elif board[t] == point_colour and gid[t] < 0:
                        gid[t] = n_groups
                        stack[top] = t
                        top += 1
            libs = 0
            for word in range(words):
                libs += _popcount(g_lib_bits[n_groups, word])
            g_libs[n_groups] = libs
            n_groups += 1
        out = planes[b]
        for q in range(p):
            point_colour = board[q]
            if point_colour == player:
                out[0, q] = 1
            elif point_colour == -player:
                out[1, q] = 1
            else:
                out[2, q] = 1
            out[3, q] = 1
            if colour:
                out[4 + 5 * bins + 1, q] = 1 if player == 1 else 0
            if point_colour != 0:
                v = min(g_libs[gid[q]], bins)  # liberties of the stone's group (0 on an impossible board)
                if v > 0:
                    out[4 + bins + v - 1, q] = 1
                continue
            # an empty point: the distinct groups next to it
            count = 0
            for j in range(4):
                t = nb[q, j]
                if t == p or board[t] == 0:
                    continue
                k = gid[t]
                seen = False
                for i in range(count):
                    if near[i] == k:
                        seen = True
                if not seen:
                    near[count] = k
                    count += 1
            for word in range(words):
                union[word] = 0
                dil[word] = 0
                caps[word] = 0
            for j in range(4):
                t = nb[q, j]
                if t == p:
                    continue
                dil[t // 64] |= one << np.uint64(t % 64)
                if board[t] == 0:
                    union[t // 64] |= one << np.uint64(t % 64)
            capture_size, merged_size = 0, 1
            for i in range(count):
                k = near[i]
                if g_color[k] == player:
                    merged_size += g_size[k]
                    for word in range(words):
                        union[word] |= g_lib_bits[k, word]
                        dil[word] |= g_dil_bits[k, word]
                elif g_libs[k] == 1:
                    capture_size += g_size[k]
                    for word in range(words):
                        caps[word] |= g_stone_bits[k, word]
            libs_after = 0
            for word in range(words):
                bits = union[word] | (caps[word] & dil[word])
                if word == q // 64:
                    bits &= ~(one << np.uint64(q % 64))
                libs_after += _popcount(bits)
            is_legal = libs_after > 0 and (not use_legal or legal[b, q])
            if not is_legal:
                continue
            i = 4 + 2 * bins
            if capture_size > 0:
                out[i + min(capture_size, bins) - 1, q] = 1
            i += bins
            if libs_after == 1:
                out[i + min(merged_size, bins) - 1, q] = 1
            i += bins
            out[i + min(libs_after, bins) - 1, q] = 1
            i += bins
            # an own eye: every neighbour own (off the board counts as own), few opponent diagonals
            eye = True
            for j in range(4):
                t = nb[q, j]
                if t != p and board[t] != player:
                    eye = False
            if eye:
                opp = 0
                for j in range(4):
                    t = diag[q, j]
                    if t != p and board[t] == -player:
                        opp += 1
                eye = opp < (1 if edge[q] else 2)
            if not eye:
                out[i, q] = 1
        # turns since: the last ``bins`` moves that still have a stone
        for k in range(min(bins, history.shape[1])):
            a = history[b, k]
            if 0 <= a < p and board[a] != 0:
                out[4 + k, a] = 1


def encode_batch(
    boards: np.ndarray,
    to_play,
    history: np.ndarray | None = None,
    legal: np.ndarray | None = None,
    bins: int = 4,
    colour: bool = False,
) -> np.ndarray:
    """``features.encode_batch``, compiled: uint8 (B, C, N, N), C = ``features.num_planes(bins, colour)``."""
    if bins < 1:
        raise ValueError(f"bins must be >= 1, got {bins}")
    boards = np.asarray(boards, dtype=np.int8)
    if boards.ndim != 3 or boards.shape[1] != boards.shape[2]:
        raise ValueError(f"boards must have shape (B, N, N), got {boards.shape}")
    nbatch, n = boards.shape[0], boards.shape[1]
    p = n * n
    to_play = np.ascontiguousarray(np.broadcast_to(np.asarray(to_play, dtype=np.int8), (nbatch,)))
    if not np.all((to_play == BLACK) | (to_play == WHITE)):
        raise ValueError("to_play must be BLACK (1) or WHITE (-1) for every position")
    if history is None:
        history = np.zeros((nbatch, 0), np.int64)
    history = np.ascontiguousarray(np.asarray(history, dtype=np.int64).reshape(nbatch, -1))
    use_legal = legal is not None
    legal = np.ascontiguousarray(np.asarray(legal, dtype=bool)[:, :p]) if use_legal else np.ones((nbatch, p), bool)
    neighbours, diag, edge, _, _ = _tables(n)
    planes = np.zeros((nbatch, num_planes(bins, colour), p), dtype=np.uint8)
    _encode(boards.reshape(nbatch, p), to_play, history, legal, use_legal, bins, colour, neighbours, diag, edge, planes)
    return planes.reshape(nbatch, -1, n, n)
