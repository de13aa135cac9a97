"""An incremental Go board in compiled code (numba), with OpenSpiel's rules exactly.

The fast rollout policy p_pi of AlphaGo (Silver et al. 2016, Methods) runs in
~2 µs per move because its board is incremental: a move touches only the
strings next to it and the 3x3 patterns around the changed points. This board
does the same:

* strings are circular linked lists with a head (``head``, ``nxt``); each
  head keeps its stone count and *pseudo-liberties* (one per stone/empty
  adjacency) with their sum and sum of squares, so "in atari" is
  (sum l)^2 == n * sum l^2 (all pseudo-liberties are the same point), as in
  OpenSpiel's ``go_board.cc``;
* the rules are pyspiel's Go: suicide is illegal; simple ko: a single stone
  captured by a stone played into an "enemy eye" (no own or empty neighbour)
  forbids the immediate recapture; positional superko (a non-pass move that
  repeats a board seen before) ends the game as a draw; the game ends after
  two passes or ``max_game_length`` actions (2 N^2) and is scored by
  Tromp-Taylor area with komi;
* ``code[p]`` is the raw 3x3 pattern code of point p over absolute colours
  (digit j = colour of the j-th neighbour of ``rollout._OFFSETS8``: 0 empty,
  1 black, 2 white, 3 off-board); changing a point's colour updates the
  codes of its 8 neighbours in O(8).

The kernels work on a tuple of arrays (``new_arrays``); ``FastBoard`` is the
small Python wrapper used by tests and by ``models.rollout_compiled``.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numba import njit

from pglab.go.rules.board import BLACK, WHITE, check_board_size

_OFFSETS8 = ((1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1))
_OFFSETS4 = ((1, 0), (-1, 0), (0, 1), (0, -1))
# info slots of the per-game int64 array
KO_POINT, TO_PLAY, MOVES, LAST, PREV, SUPERKO, HASH, NHASH = range(8)
_INFO = 8


@lru_cache(maxsize=32)
def geometry(board_size: int) -> tuple:
    """(nb4 (P, 4), nb8 (P, 8), diag (P, 4), edge (P,), pow4 (8,), zobrist (P, 3), max_len)."""
    n = check_board_size(board_size)
    p = n * n
    nb4 = np.full((p, 4), -1, dtype=np.int64)
    nb8 = np.full((p, 8), -1, dtype=np.int64)
    diag = np.full((p, 4), -1, dtype=np.int64)
    for r in range(n):
        for col in range(n):
            for j, (row_step, col_step) in enumerate(_OFFSETS4):
                if 0 <= r + row_step < n and 0 <= col + col_step < n:
                    nb4[r * n + col, j] = (r + row_step) * n + col + col_step
            for j, (row_step, col_step) in enumerate(_OFFSETS8):
                if 0 <= r + row_step < n and 0 <= col + col_step < n:
                    nb8[r * n + col, j] = (r + row_step) * n + col + col_step
            for j, (row_step, col_step) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
                if 0 <= r + row_step < n and 0 <= col + col_step < n:
                    diag[r * n + col, j] = (r + row_step) * n + col + col_step
    edge = (nb4 < 0).any(1)
    pow4 = 4 ** np.arange(8, dtype=np.int64)
    # a fixed seed: hashes only need to be equal for equal boards within one game
    zobrist = np.random.default_rng(2765481).integers(1, 2**63 - 1, size=(p, 3), dtype=np.int64)
    return nb4, nb8, diag, edge, pow4, zobrist, 2 * p


def new_arrays(board_size: int) -> tuple:
    """Empty per-game arrays: (color, head, nxt, nst, npl, lsum, lsum2, code, info, hashes, chg).

    ``chg`` lists the points whose 3x3 code changed since a consumer last
    cleared it (chg[0] = count; a count >= len(chg) - 1 means "too many:
    recompute all"), so the rollout policy re-reads only those weights.
    """
    p = board_size * board_size
    _, _, _, _, _, _, max_len = geometry(board_size)
    arrays = (
        np.zeros(p, np.int8),
        np.zeros(p, np.int64),
        np.zeros(p, np.int64),
        np.zeros(p, np.int64),
        np.zeros(p, np.int64),
        np.zeros(p, np.int64),
        np.zeros(p, np.int64),
        np.zeros(p, np.int64),
        np.zeros(_INFO, np.int64),
        np.zeros(max_len + 2, np.int64),
        np.zeros(8 * p + 2, np.int64),
    )
    reset(arrays, geometry(board_size))
    return arrays


@njit(cache=True)
def reset(b, g) -> None:
    """The empty board, Black to play."""
    color, head, nxt, nst, npl, lsum, lsum2, code, info, hashes, chg = b
    nb4, nb8, diag, edge, pow4, zobrist, max_len = g
    p = color.shape[0]
    for i in range(p):
        color[i] = 0
        head[i] = i
        nxt[i] = i
        nst[i] = 0
        npl[i] = 0
        lsum[i] = 0
        lsum2[i] = 0
        point_code = 0
        for j in range(8):
            if nb8[i, j] < 0:
                point_code += 3 * pow4[j]
        code[i] = point_code
    info[KO_POINT] = -1
    info[TO_PLAY] = 1
    info[MOVES] = 0
    info[LAST] = -1
    info[PREV] = -1
    info[SUPERKO] = 0
    info[HASH] = 0
    info[NHASH] = 1
    hashes[0] = 0
    chg[0] = chg.shape[0]  # everything changed


# Hot kernels take the arrays one by one: a tuple of arrays passed to a compiled
# call costs a reference-count update per array (~80x the work of a legality check).
@njit(cache=True, inline="always")
def _set_color(color, code, info, chg, nb8, pow4, zobrist, q, new) -> None:
    old = color[q]
    if old != 0:
        info[HASH] ^= zobrist[q, old]
    if new != 0:
        info[HASH] ^= zobrist[q, new]
    color[q] = new
    delta = new - old
    for j in range(8):
        r = nb8[q, j]
        if r >= 0:
            # q is r's neighbour in the opposite direction, digit (j + 4) % 8
            code[r] += delta * pow4[(j + 4) % 8]
            k = chg[0]
            if k < chg.shape[0] - 1:
                chg[k + 1] = r
                chg[0] = k + 1
            else:
                chg[0] = chg.shape[0]


@njit(cache=True, inline="always")
def _in_atari(npl, lsum, lsum2, h) -> bool:
    """The string with head h has exactly one liberty (all pseudo-liberties equal)."""
    n = npl[h]
    return n > 0 and lsum[h] * lsum[h] == lsum2[h] * n


@njit(cache=True, inline="always")
def _is_legal(color, head, npl, lsum, lsum2, nb4, ko, q, c) -> bool:
    if color[q] != 0 or q == ko:
        return False
    for j in range(4):
        n = nb4[q, j]
        if n >= 0 and color[n] == 0:
            return True
    for j in range(4):
        n = nb4[q, j]
        if n < 0:
            continue
        atari = _in_atari(npl, lsum, lsum2, head[n])
        if color[n] == c and not atari:
            return True
        if color[n] == 3 - c and atari:
            return True
    return False


@njit(cache=True, inline="always")
def _is_eye(color, nb4, diag, edge, q, c) -> bool:
    if color[q] != 0:
        return False
    for j in range(4):
        n = nb4[q, j]
        if n >= 0 and color[n] != c:
            return False
    opp = 0
    for j in range(4):
        diag_point = diag[q, j]
        if diag_point >= 0 and color[diag_point] == 3 - c:
            opp += 1
    return opp < (1 if edge[q] else 2)


@njit(cache=True)
def is_legal(b, g, q, c) -> bool:
    """Point q (not pass) is legal for colour c (1 black, 2 white): empty, not the ko point, not suicide."""
    return _is_legal(b[0], b[1], b[4], b[5], b[6], g[0], b[8][KO_POINT], q, c)


@njit(cache=True)
def is_eye(b, g, q, c) -> bool:
    """q is an own eye of c: empty, every neighbour c, few opponent diagonals (``features.eyes_batch``)."""
    return _is_eye(b[0], g[0], g[2], g[3], q, c)


@njit(cache=True)
def _play(color, head, nxt, nst, npl, lsum, lsum2, code, info, hashes, chg, nb4, nb8, pow4, zobrist, action) -> int:
    p = color.shape[0]
    to_play = info[TO_PLAY]
    opponent = 3 - to_play
    captured = 0
    if action == p:
        info[KO_POINT] = -1
    else:
        q = action
        in_enemy_eye = True
        largest = -1
        size = 0
        for j in range(4):
            n = nb4[q, j]
            if n < 0:
                continue
            if color[n] == to_play or color[n] == 0:
                in_enemy_eye = False
            if color[n] == to_play and nst[head[n]] > size:
                size = nst[head[n]]
                largest = head[n]
        _set_color(color, code, info, chg, nb8, pow4, zobrist, q, to_play)
        if largest < 0:
            head[q] = q
            nxt[q] = q
            nst[q] = 1
            npl[q] = 0
            lsum[q] = 0
            lsum2[q] = 0
            largest = q
        else:
            for j in range(4):
                n = nb4[q, j]
                if n < 0 or color[n] != to_play or head[n] == largest:
                    continue
                group = head[n]
                nst[largest] += nst[group]
                npl[largest] += npl[group]
                lsum[largest] += lsum[group]
                lsum2[largest] += lsum2[group]
                cur = n
                while True:
                    head[cur] = largest
                    cur = nxt[cur]
                    if cur == n:
                        break
                t = nxt[largest]
                nxt[largest] = nxt[n]
                nxt[n] = t
            nxt[q] = nxt[largest]
            nxt[largest] = q
            head[q] = largest
            nst[largest] += 1
        # pseudo-liberties: + each empty neighbour of q, - q for each stone next to it
        for j in range(4):
            n = nb4[q, j]
            if n >= 0 and color[n] == 0:
                npl[largest] += 1
                lsum[largest] += n + 1
                lsum2[largest] += (n + 1) * (n + 1)
        for j in range(4):
            n = nb4[q, j]
            if n >= 0 and color[n] != 0:
                group = head[n]
                npl[group] -= 1
                lsum[group] -= q + 1
                lsum2[group] -= (q + 1) * (q + 1)
        cap_point = -1
        for j in range(4):
            n = nb4[q, j]
            if n < 0 or color[n] != opponent or npl[head[n]] != 0:
                continue
            group = head[n]
            captured += nst[group]
            cap_point = group
            cur = n
            while True:
                next_stone = nxt[cur]
                _set_color(color, code, info, chg, nb8, pow4, zobrist, cur, 0)
                head[cur] = cur
                nxt[cur] = cur
                for k in range(4):
                    nbr = nb4[cur, k]
                    if nbr >= 0 and color[nbr] != 0 and head[nbr] != group:
                        nbr_group = head[nbr]
                        npl[nbr_group] += 1
                        lsum[nbr_group] += cur + 1
                        lsum2[nbr_group] += (cur + 1) * (cur + 1)
                cur = next_stone
                if cur == n:
                    break
        info[KO_POINT] = cap_point if (in_enemy_eye and captured == 1) else -1
    info[TO_PLAY] = opponent
    info[MOVES] += 1
    info[PREV] = info[LAST]
    info[LAST] = action
    hsh = info[HASH]
    if action != p:
        for i in range(info[NHASH]):
            if hashes[i] == hsh:
                info[SUPERKO] = 1
                break
    hashes[info[NHASH]] = hsh
    info[NHASH] += 1
    return captured


@njit(cache=True)
def play(b, g, action) -> int:
    """Play ``action`` (pass = P) for the colour to move; returns the number of stones captured.

    The caller guarantees legality (``is_legal``); after the move the colour to
    move flips and a repeated board marks positional superko.
    """
    return _play(b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7], b[8], b[9], b[10], g[0], g[1], g[4], g[5], action)


@njit(cache=True, inline="always")
def _is_terminal(info, p, max_len) -> bool:
    if info[MOVES] < 2:
        return False
    return info[MOVES] >= max_len or info[SUPERKO] != 0 or (info[LAST] == p and info[PREV] == p)


@njit(cache=True)
def is_terminal(b, g) -> bool:
    return _is_terminal(b[8], b[0].shape[0], g[6])


@njit(cache=True)
def area_score(b, g, komi) -> float:
    """Tromp-Taylor area score, Black minus White minus komi."""
    return _area_score(b[0], g[0], komi)


@njit(cache=True)
def _area_score(color, nb4, komi) -> float:
    p = color.shape[0]
    seen = np.zeros(p, np.bool_)
    stack = np.empty(p, np.int64)
    delta = 0
    for i in range(p):
        if color[i] == 1:
            delta += 1
        elif color[i] == 2:
            delta -= 1
        elif not seen[i]:
            top = 0
            stack[0] = i
            seen[i] = True
            size = 0
            black = False
            white = False
            while top >= 0:
                q = stack[top]
                top -= 1
                size += 1
                for j in range(4):
                    n = nb4[q, j]
                    if n < 0:
                        continue
                    if color[n] == 1:
                        black = True
                    elif color[n] == 2:
                        white = True
                    elif not seen[n]:
                        seen[n] = True
                        top += 1
                        stack[top] = n
            if black and not white:
                delta += size
            elif white and not black:
                delta -= size
    return delta - komi


@njit(cache=True)
def outcome(b, g, komi) -> float:
    """+1 / -1 / 0 for Black of a finished game (superko is a draw, as in pyspiel)."""
    if b[8][SUPERKO] != 0:
        return 0.0
    s = area_score(b, g, komi)
    return 1.0 if s > 0 else (-1.0 if s < 0 else 0.0)


@njit(cache=True)
def replay(b, g, moves) -> None:
    """Reset and play ``moves`` from the empty board."""
    reset(b, g)
    color, head, nxt, nst, npl, lsum, lsum2, code, info, hashes, chg = b
    nb4, nb8, diag, edge, pow4, zobrist, max_len = g
    for i in range(moves.shape[0]):
        _play(color, head, nxt, nst, npl, lsum, lsum2, code, info, hashes, chg, nb4, nb8, pow4, zobrist, moves[i])


@njit(cache=True)
def legal_mask(b, g, out) -> None:
    """out (P + 1,) bool: pyspiel's ``legal_actions_mask`` (pass always legal unless terminal)."""
    color, head, nxt, nst, npl, lsum, lsum2, code, info, hashes, chg = b
    p = color.shape[0]
    term = _is_terminal(info, p, g[6])
    to_play = info[TO_PLAY]
    for q in range(p):
        out[q] = (not term) and _is_legal(color, head, npl, lsum, lsum2, g[0], info[KO_POINT], q, to_play)
    out[p] = not term


class FastBoard:
    """One game on the compiled board (Python-level access for tests and tools)."""

    def __init__(self, board_size: int = 9, komi: float = 7.5):
        self.board_size = check_board_size(board_size)
        self.komi = float(komi)
        self.g = geometry(self.board_size)
        self.b = new_arrays(self.board_size)

    @classmethod
    def from_moves(cls, moves, board_size: int = 9, komi: float = 7.5) -> FastBoard:
        fast_board = cls(board_size, komi)
        replay(fast_board.b, fast_board.g, np.asarray(list(moves), dtype=np.int64))
        return fast_board

    def play(self, action: int) -> int:
        """Play a legal action; returns the stones captured."""
        p = self.board_size**2
        if (
            not 0 <= action <= p
            or self.is_terminal()
            or (action < p and not is_legal(self.b, self.g, int(action), int(self.b[8][TO_PLAY])))
        ):
            raise ValueError(f"action {action} is illegal here")
        return int(play(self.b, self.g, int(action)))

    def legal_actions_mask(self) -> np.ndarray:
        out = np.zeros(self.board_size**2 + 1, dtype=bool)
        legal_mask(self.b, self.g, out)
        return out

    def to_play(self) -> int:
        return BLACK if self.b[8][TO_PLAY] == 1 else WHITE

    def board(self) -> np.ndarray:
        """int8 (N, N) with BLACK = 1, WHITE = -1 (``board.board_from_state``'s convention)."""
        colors = self.b[0]
        out = np.where(colors == 1, BLACK, np.where(colors == 2, WHITE, 0)).astype(np.int8)
        return out.reshape(self.board_size, self.board_size)

    def is_terminal(self) -> bool:
        return bool(is_terminal(self.b, self.g))

    def superko(self) -> bool:
        return bool(self.b[8][SUPERKO])

    def score(self) -> float:
        return float(area_score(self.b, self.g, self.komi))

    def outcome(self) -> float:
        return float(outcome(self.b, self.g, self.komi))


# ------------------------------------------------------------ copies (for the tree search)
def new_stack(board_size: int, k: int) -> tuple:
    """K boards in one tuple of (K, ...) arrays (row i of each array is board i), all empty."""
    one = new_arrays(board_size)
    return tuple(np.repeat(a[None], k, axis=0) for a in one)


@njit(cache=True, inline="always")
def _copy_arrays(s0, s1, s2, s3, s4, s5, s6, s7, s8, s9, d0, d1, d2, d3, d4, d5, d6, d7, d8, d9, d10) -> None:
    # the position hashes are copied up to their count; the 3x3-code change list is
    # marked "everything changed", so a consumer re-reads every point's weights
    d0[:] = s0
    d1[:] = s1
    d2[:] = s2
    d3[:] = s3
    d4[:] = s4
    d5[:] = s5
    d6[:] = s6
    d7[:] = s7
    d8[:] = s8
    d9[: s8[NHASH]] = s9[: s8[NHASH]]
    d10[0] = d10.shape[0]


@njit(cache=True)
def copy_board(src, dst) -> None:
    """dst := src (two tuples from ``new_arrays`` of one board size)."""
    _copy_arrays(
        src[0],
        src[1],
        src[2],
        src[3],
        src[4],
        src[5],
        src[6],
        src[7],
        src[8],
        src[9],
        dst[0],
        dst[1],
        dst[2],
        dst[3],
        dst[4],
        dst[5],
        dst[6],
        dst[7],
        dst[8],
        dst[9],
        dst[10],
    )


@njit(cache=True)
def store_row(src, stack, i) -> None:
    """Board i of ``stack`` (``new_stack``) := the board ``src``."""
    _copy_arrays(
        src[0],
        src[1],
        src[2],
        src[3],
        src[4],
        src[5],
        src[6],
        src[7],
        src[8],
        src[9],
        stack[0][i],
        stack[1][i],
        stack[2][i],
        stack[3][i],
        stack[4][i],
        stack[5][i],
        stack[6][i],
        stack[7][i],
        stack[8][i],
        stack[9][i],
        stack[10][i],
    )


@njit(cache=True)
def load_row(stack, i, dst) -> None:
    """The board ``dst`` := board i of ``stack``."""
    _copy_arrays(
        stack[0][i],
        stack[1][i],
        stack[2][i],
        stack[3][i],
        stack[4][i],
        stack[5][i],
        stack[6][i],
        stack[7][i],
        stack[8][i],
        stack[9][i],
        dst[0],
        dst[1],
        dst[2],
        dst[3],
        dst[4],
        dst[5],
        dst[6],
        dst[7],
        dst[8],
        dst[9],
        dst[10],
    )


@njit(cache=True)
def sensible_mask(b, g, out) -> None:
    """out (P + 1,) bool: legal points that do not fill an own eye (``is_eye``), and pass (unless terminal).

    The search's candidate moves (AlphaGo's "sensible" rule; pass always offered).
    """
    color, head, nxt, nst, npl, lsum, lsum2, code, info, hashes, chg = b
    p = color.shape[0]
    term = _is_terminal(info, p, g[6])
    to_play = info[TO_PLAY]
    for q in range(p):
        out[q] = (
            (not term)
            and _is_legal(color, head, npl, lsum, lsum2, g[0], info[KO_POINT], q, to_play)
            and not _is_eye(color, g[0], g[2], g[3], q, to_play)
        )
    out[p] = not term
