"""AlphaGo-style input planes (Silver et al. 2016, Extended Data Table 2), sized for 9x9.

Every quantity is computed for all N*N points at once (no per-stone Python
loops), with sets of points as bitsets. For a candidate move p by the player
to move:
    merged(p)  = {p} + own groups adjacent to p
    captured(p)= opponent groups adjacent to p with one liberty
    libs_after = liberties of merged(p) once captured(p) is removed.

Planes (``bins`` = B, default 4, the last bin meaning ">= B"):
    player / opponent / empty stones, ones,
    turns since (B planes: the stone was played 1, 2, ..., B turns ago),
    liberties of the group of each stone (B),
    capture size (B), self-atari size (B), liberties after the move (B),
    sensibleness: legal (no ko check unless ``legal`` is given) and not
    filling one's own eye;
    optionally (``colour=True``, the value net's input) one constant plane,
    1 everywhere when Black is to play and 0 when White is: every other plane
    is relative to the mover, but with komi (7.5) the position's value is not
    colour-symmetric. AlphaGo's value net had such a plane ("player color",
    Extended Data Table 2). The policy planes leave it out (the default).
AlphaGo's ladder planes are left out (ladders are short on 9x9).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy import ndimage

from pglab.go.rules.board import BLACK, EMPTY, WHITE

_FOUR = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], dtype=bool)
_STACKED = np.zeros((3, 3, 3), dtype=bool)
_STACKED[1] = _FOUR  # label groups within each board of a stack, never across boards


COLOUR_PLANE = "black_to_play"


def plane_names(bins: int = 4, colour: bool = False) -> list[str]:
    def binned(prefix):
        return [f"{prefix}_{k}" for k in range(1, bins)] + [f"{prefix}_{bins}+"]

    return (
        ["player", "opponent", "empty", "ones"]
        + [f"turns_since_{k}" for k in range(1, bins + 1)]
        + binned("liberties")
        + binned("capture_size")
        + binned("self_atari_size")
        + binned("liberties_after")
        + ["sensible"]
        + ([COLOUR_PLANE] if colour else [])
    )


def num_planes(bins: int = 4, colour: bool = False) -> int:
    return 4 + 5 * bins + 1 + int(colour)


def colour_planes(to_play, board_size: int) -> np.ndarray:
    """uint8 (B, 1, N, N): 1 everywhere where Black (``BLACK``) is to play, 0 where White is."""
    to_play = np.atleast_1d(np.asarray(to_play, dtype=np.int8))
    if not np.all((to_play == BLACK) | (to_play == WHITE)):
        raise ValueError("to_play must be BLACK (1) or WHITE (-1) for every position")
    black = (to_play == BLACK).astype(np.uint8)
    return np.broadcast_to(black[:, None, None, None], (len(black), 1, board_size, board_size)).copy()


@lru_cache(maxsize=32)
def _tables(board_size: int):
    """Neighbour and diagonal indices (P, 4; off-board = P), edge mask, one-bit masks (P + 1, W)."""
    n = board_size
    p = n * n
    words = (p + 63) // 64
    neighbours = np.full((p, 4), p, dtype=np.int64)
    diag = np.full((p, 4), p, dtype=np.int64)
    for r in range(n):
        for col in range(n):
            for j, (row_step, col_step) in enumerate(((1, 0), (-1, 0), (0, 1), (0, -1))):
                nbr_row, nbr_col = r + row_step, col + col_step
                if 0 <= nbr_row < n and 0 <= nbr_col < n:
                    neighbours[r * n + col, j] = nbr_row * n + nbr_col
            for j, (row_step, col_step) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
                nbr_row, nbr_col = r + row_step, col + col_step
                if 0 <= nbr_row < n and 0 <= nbr_col < n:
                    diag[r * n + col, j] = nbr_row * n + nbr_col
    edge = (neighbours == p).any(1)
    bits = np.zeros((p + 1, words), dtype=np.uint64)
    for i in range(p):
        bits[i, i // 64] = np.uint64(1) << np.uint64(i % 64)
    neighbour_bits = np.bitwise_or.reduce(bits[neighbours], axis=1)  # (P, W): all neighbours of p
    return neighbours, diag, edge, bits, neighbour_bits


@dataclass
class Tactics:
    """Tactical facts for the player to move, arrays (B, P) over positions and points."""

    group_libs: np.ndarray  # liberties of the group on each stone (0 on empty points)
    capture_size: np.ndarray  # opponent stones captured by playing here
    libs_after: np.ndarray  # liberties of the own group after playing here
    merged_size: np.ndarray  # size of the own group after playing here
    legal: np.ndarray  # empty and not suicide (ko not checked)
    eye: np.ndarray  # playing here would fill an own eye
    saves_atari: np.ndarray  # joins an own group in atari and gets it >= 2 liberties
    makes_atari: np.ndarray  # leaves an adjacent opponent group with one liberty


def _or4(v: np.ndarray) -> np.ndarray:
    return v[:, :, 0] | v[:, :, 1] | v[:, :, 2] | v[:, :, 3]


def _or_over(values: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """OR of values (B, P, 4, W) over the 4 neighbours where mask (B, P, 4)."""
    return _or4(np.where(mask[..., None], values, np.uint64(0)))


def _check_boards(boards: np.ndarray, to_play) -> tuple[np.ndarray, np.ndarray]:
    boards = np.asarray(boards, dtype=np.int8)
    if boards.ndim != 3 or boards.shape[1] != boards.shape[2]:
        raise ValueError(f"boards must have shape (B, N, N), got {boards.shape}")
    to_play = np.broadcast_to(np.asarray(to_play, dtype=np.int8), boards.shape[:1])
    if not np.all((to_play == BLACK) | (to_play == WHITE)):
        raise ValueError("to_play must be BLACK (1) or WHITE (-1) for every position")
    return boards, to_play


def tactics_batch(boards: np.ndarray, to_play) -> Tactics:
    """Liberties, captures and self-ataris for every point of B positions at once.

    Sets of points are bitsets (uint64 words), so a candidate move p is
    evaluated from the (at most 4) groups next to it:
        libs_after(p) = |(empty nbrs(p) | libs(own groups) | (captured & nbrs(merged))) - {p}|
    """
    boards, to_play = _check_boards(boards, to_play)
    nbatch, n = boards.shape[0], boards.shape[1]
    p = n * n
    neighbours, _, _, bits, nbr_bits = _tables(n)
    flat = boards.reshape(nbatch, p)
    is_empty = flat == EMPTY
    to_play_col = to_play[:, None]

    labels_b, n_black = ndimage.label(boards == BLACK, structure=_STACKED)
    labels_w, n_white = ndimage.label(boards == WHITE, structure=_STACKED)
    gid = np.where(labels_b > 0, labels_b - 1, np.where(labels_w > 0, labels_w - 1 + n_black, -1)).reshape(nbatch, p)
    g = n_black + n_white  # sentinel group index = g
    color = np.concatenate([np.full(n_black, BLACK), np.full(n_white, WHITE), [EMPTY]]).astype(np.int8)
    stone_batch, stone_point = np.nonzero(gid >= 0)
    sid = gid[stone_batch, stone_point]

    empty_ext = np.concatenate([is_empty, np.zeros((nbatch, 1), bool)], axis=1)
    empty_nbr_bits = _or4(np.where(empty_ext[:, neighbours, None], bits[neighbours][None], np.uint64(0)))  # (B, P, W)
    words = bits.shape[1]
    lib_bits = np.zeros((g + 1, words), dtype=np.uint64)
    stone_bits = np.zeros((g + 1, words), dtype=np.uint64)
    dil_bits = np.zeros((g + 1, words), dtype=np.uint64)
    np.bitwise_or.at(lib_bits, sid, empty_nbr_bits[stone_batch, stone_point])
    np.bitwise_or.at(stone_bits, sid, bits[stone_point])
    np.bitwise_or.at(dil_bits, sid, nbr_bits[stone_point])
    libs = np.bitwise_count(lib_bits).sum(1).astype(np.int32)
    sizes = np.bincount(sid, minlength=g + 1).astype(np.int32)

    gid_ext = np.concatenate([gid, np.full((nbatch, 1), -1, gid.dtype)], axis=1)
    nbg = gid_ext[:, neighbours]  # (B, P, 4) neighbouring group ids
    nbg[nbg < 0] = g
    first = np.ones(nbg.shape, dtype=bool)
    for j in range(1, 4):
        for i in range(j):
            first[:, :, j] &= nbg[:, :, j] != nbg[:, :, i]
    near = first & (nbg != g) & is_empty[:, :, None]
    ncolor = color[nbg]
    own = near & (ncolor == to_play_col[:, :, None])
    opp = near & (ncolor == -to_play_col[:, :, None])
    nlibs = libs[nbg]
    nsizes = sizes[nbg]
    cap = opp & (nlibs == 1)

    merged_dil = nbr_bits[:p][None] | _or_over(dil_bits[nbg], own)
    union = empty_nbr_bits | _or_over(lib_bits[nbg], own) | (_or_over(stone_bits[nbg], cap) & merged_dil)
    libs_after = np.bitwise_count(union & ~bits[:p][None]).sum(-1).astype(np.int32) * is_empty
    legal = is_empty & (libs_after > 0)
    group_libs = np.zeros((nbatch, p), dtype=np.int32)
    group_libs[stone_batch, stone_point] = libs[sid]
    return Tactics(
        group_libs=group_libs,
        capture_size=np.where(cap, nsizes, 0).sum(-1).astype(np.int32),
        libs_after=libs_after,
        merged_size=((1 + np.where(own, nsizes, 0).sum(-1)) * is_empty).astype(np.int32),
        legal=legal,
        eye=eyes_batch(boards, to_play),
        saves_atari=legal & (own & (nlibs == 1)).any(-1) & (libs_after >= 2),
        makes_atari=legal & (opp & (nlibs == 2)).any(-1) & (libs_after >= 2),
    )


def eyes_batch(boards: np.ndarray, to_play) -> np.ndarray:
    """(B, P) own-eye points of the player to move (the ``eye`` of ``tactics_batch``, cheaply)."""
    boards, to_play = _check_boards(boards, to_play)
    nbatch, n = boards.shape[0], boards.shape[1]
    neighbours, diag, edge, _, _ = _tables(n)
    flat = boards.reshape(nbatch, n * n)
    to_play_col = to_play[:, None]
    ext = np.concatenate([flat, to_play_col], axis=1)
    four_own = (ext[:, neighbours] == to_play_col[:, :, None]).all(-1)
    ext[:, -1] = EMPTY
    diag_opp = (ext[:, diag] == -to_play_col[:, :, None]).sum(-1)
    return (flat == EMPTY) & four_own & (diag_opp < np.where(edge, 1, 2)[None])


def tactics(board: np.ndarray, to_play: int) -> Tactics:
    """``tactics_batch`` of one (N, N) board; arrays of shape (P,)."""
    board = np.asarray(board, dtype=np.int8)
    if board.ndim != 2:
        raise ValueError(f"board must have shape (N, N), got {board.shape}")
    t = tactics_batch(board[None], to_play)
    return Tactics(**{key: value[0] for key, value in vars(t).items()})


def _one_hot_bins(values: np.ndarray, bins: int, mask: np.ndarray) -> np.ndarray:
    """(B, K, P): plane k-1 is set where mask and min(values, K) == k, k = 1..K."""
    v = np.minimum(values, bins)
    return (v[:, None, :] == np.arange(1, bins + 1)[None, :, None]) & mask[:, None, :]


def encode_batch(
    boards: np.ndarray,
    to_play,
    history: np.ndarray | None = None,
    legal: np.ndarray | None = None,
    bins: int = 4,
    colour: bool = False,
) -> np.ndarray:
    """Input planes of B positions, uint8 (B, C, N, N) with C = num_planes(bins, colour).

    Args:
        boards: int8 (B, N, N), BLACK = 1, WHITE = -1.
        to_play: (B,) colors to move (or one color for all).
        history: (B, H) previous actions, most recent first (-1 or pass ignored).
        legal: optional bool (B, >= N*N) masks from the rules engine (adds the
            ko check); else legality ignores ko.
        bins: K, the number of planes of each binned feature.
        colour: append the colour-to-play plane (``colour_planes``, last).
    """
    if bins < 1:
        raise ValueError(f"bins must be >= 1, got {bins}")
    boards, to_play = _check_boards(boards, to_play)
    nbatch, n = boards.shape[0], boards.shape[1]
    p = n * n
    t = tactics_batch(boards, to_play)
    flat = boards.reshape(nbatch, p)
    to_play_col = to_play[:, None]
    is_legal = t.legal if legal is None else (np.asarray(legal, dtype=bool)[:, :p] & t.legal)
    planes = np.zeros((nbatch, num_planes(bins), p), dtype=np.uint8)
    planes[:, 0] = flat == to_play_col
    planes[:, 1] = flat == -to_play_col
    planes[:, 2] = flat == EMPTY
    planes[:, 3] = 1
    if history is not None:
        history = np.asarray(history, dtype=np.int64).reshape(nbatch, -1)
        for k in range(min(bins, history.shape[1])):
            a = history[:, k]
            rows = np.nonzero((a >= 0) & (a < p))[0]
            rows = rows[flat[rows, a[rows]] != EMPTY]
            planes[rows, 4 + k, a[rows]] = 1
    i = 4 + bins
    planes[:, i : i + bins] = _one_hot_bins(t.group_libs, bins, flat != EMPTY)
    i += bins
    planes[:, i : i + bins] = _one_hot_bins(t.capture_size, bins, is_legal)
    i += bins
    planes[:, i : i + bins] = _one_hot_bins(t.merged_size, bins, is_legal & (t.libs_after == 1))
    i += bins
    planes[:, i : i + bins] = _one_hot_bins(t.libs_after, bins, is_legal)
    i += bins
    planes[:, i] = is_legal & ~t.eye
    planes = planes.reshape(nbatch, -1, n, n)
    if colour:
        planes = np.concatenate([planes, colour_planes(to_play, n)], axis=1)
    return planes


def encode(board: np.ndarray, to_play: int, history=(), legal: np.ndarray | None = None, bins: int = 4) -> np.ndarray:
    """Input planes of one position, uint8 (C, N, N); see ``encode_batch``."""
    board = np.asarray(board, dtype=np.int8)
    if board.ndim != 2:
        raise ValueError(f"board must have shape (N, N), got {board.shape}")
    hist = np.asarray(list(history), dtype=np.int64).reshape(1, -1)
    leg = None if legal is None else np.asarray(legal, dtype=bool)[None]
    return encode_batch(board[None], to_play, hist, leg, bins)[0]
