"""p_pi playouts in compiled code: AlphaGo's fast rollout policy on the incremental board.

Silver et al. 2016 (Methods, "Rollout policy"): a linear softmax over local
features, 2 µs per move, so that a leaf of the search can be evaluated by
playing the game to the end, z = ±1. Here the features and weights are those
of ``rollout.RolloutPolicy`` (non-tactical: 3x3 pattern classes, Manhattan
distance 1..4 to the last move and 1..2 to the move before, first / second
line), read from a trained policy or its checkpoint:

    logit(a) = w_pattern[cls(code_a, to play)] + w_line[a]
               + w_last[d(a, last move)] + w_prev[d(a, move before)]

with the pattern weights folded into two 4^8 tables (Black / White to play)
indexed by the board's incrementally kept raw 3x3 codes. Moves are sampled
from softmax(logit / T) over legal points that do not fill an own eye; pass
only when no such point is left (``rollout.playout_batch``'s rule). The
random numbers come from a splitmix64 stream seeded per call, so a seed
gives the same playout on every machine.

API (used by the MCTS of phase 3):
    FastRollout.from_policy(policy, board_size, komi) / .from_checkpoint(path, komi=...)
    .playout(state, seed) -> +1 / -1 / 0 for Black;  .playout_many(states, seed) -> array
    .playout_boards(stack, count, seed) -> array (from compiled boards, ``fast_board.new_stack``)
"""

from __future__ import annotations

import numpy as np
import pyspiel
from numba import njit

import pglab.go.rules.fast_board as fb
from pglab.go.rules.board import game_board_size, game_komi, make_game

_MASK64 = (1 << 64) - 1


@njit(cache=True, inline="always")
def _uniform(rs) -> float:
    """splitmix64: the next double in [0, 1) from the state rs[0]."""
    rs[0] += np.uint64(0x9E3779B97F4A7C15)
    z = rs[0]
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    z = z ^ (z >> np.uint64(31))
    return (z >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@njit(cache=True)
def _fill_logits(
    color, head, npl, lsum, lsum2, code, info, chg, nb4, diag, edge, wpat, wline, wlast, wprev, wpass, pw, out, legal
) -> int:
    p = color.shape[0]
    # pw[c - 1, q] caches wpat[c - 1, code[q]]: the 4^8 tables are too big for the
    # cache, so only the points whose pattern changed are looked up again.
    nchg = chg[0]
    if nchg >= chg.shape[0] - 1:
        for q in range(p):
            pw[0, q] = wpat[0, code[q]]
            pw[1, q] = wpat[1, code[q]]
    else:
        for i in range(1, nchg + 1):
            q = chg[i]
            pw[0, q] = wpat[0, code[q]]
            pw[1, q] = wpat[1, code[q]]
    chg[0] = 0
    to_play = info[fb.TO_PLAY]
    ko_point = info[fb.KO_POINT]
    last = info[fb.LAST]
    prev = info[fb.PREV]
    last_index = last if (last >= 0 and last < p) else p
    pi = prev if (prev >= 0 and prev < p) else p
    n = 0
    for q in range(p):
        out[q] = pw[to_play - 1, q] + wline[q] + wlast[last_index, q] + wprev[pi, q]
        # legality and own-eye tests written out: a compiled call per point costs
        # more (reference counts of its array arguments) than the test itself
        candidate = color[q] == 0 and q != ko_point
        if candidate:
            free = False
            eye = True
            for j in range(4):
                nbr = nb4[q, j]
                if nbr >= 0:
                    if color[nbr] == 0:
                        free = True
                        eye = False
                    elif color[nbr] != to_play:
                        eye = False
            if not free:
                for j in range(4):
                    nbr = nb4[q, j]
                    if nbr < 0:
                        continue
                    group_head = head[nbr]
                    k = npl[group_head]
                    atari = k > 0 and lsum[group_head] * lsum[group_head] == lsum2[group_head] * k
                    if (color[nbr] == to_play and not atari) or (color[nbr] != to_play and atari):
                        free = True
                        break
            candidate = free
            if candidate and eye:
                opp = 0
                for j in range(4):
                    diag_point = diag[q, j]
                    if diag_point >= 0 and color[diag_point] == 3 - to_play:
                        opp += 1
                candidate = opp >= (1 if edge[q] else 2)
        legal[q] = candidate
        if candidate:
            n += 1
    out[p] = wpass[0] + (wpass[1] if last == p else 0.0)
    legal[p] = n == 0
    return n


@njit(cache=True)
def _logits(b, g, w, out, legal) -> int:
    """Logits (P + 1) and the sensible-legal mask of the colour to move; returns #candidates.

    ``w`` = (patterns (2, 4^8), line (P,), last (P + 1, P), prev (P + 1, P), passes (2,)).
    legal[P] (pass) is set only when no point is a candidate, as ``agents.legal_mask``.
    """
    pattern_cache = np.empty((2, b[0].shape[0]))
    b[10][0] = b[10].shape[0]  # a fresh cache: read every weight
    return _fill_logits(
        b[0],
        b[1],
        b[4],
        b[5],
        b[6],
        b[7],
        b[8],
        b[10],
        g[0],
        g[2],
        g[3],
        w[0],
        w[1],
        w[2],
        w[3],
        w[4],
        pattern_cache,
        out,
        legal,
    )


@njit(cache=True)
def _run_arrays(
    color,
    head,
    nxt,
    nst,
    npl,
    lsum,
    lsum2,
    code,
    info,
    hashes,
    chg,
    nb4,
    nb8,
    diag,
    edge,
    pow4,
    zobrist,
    max_len,
    wpat,
    wline,
    wlast,
    wprev,
    wpass,
    komi,
    inv_t,
    rs,
    record,
) -> tuple:
    p = color.shape[0]
    z = np.empty(p + 1)
    legal = np.empty(p + 1, np.bool_)
    cand = np.empty(p, np.int64)
    cum = np.empty(p)
    pattern_cache = np.empty((2, p))
    chg[0] = chg.shape[0]
    moves = 0
    while not fb._is_terminal(info, p, max_len):
        n = _fill_logits(
            color,
            head,
            npl,
            lsum,
            lsum2,
            code,
            info,
            chg,
            nb4,
            diag,
            edge,
            wpat,
            wline,
            wlast,
            wprev,
            wpass,
            pattern_cache,
            z,
            legal,
        )
        action = p
        if n > 0:
            k = 0
            max_logit = -np.inf
            for q in range(p):
                if legal[q]:
                    cand[k] = q
                    v = z[q] * inv_t
                    z[q] = v
                    if v > max_logit:
                        max_logit = v
                    k += 1
            total = 0.0
            for i in range(n):
                total += np.exp(z[cand[i]] - max_logit)
                cum[i] = total
            u = _uniform(rs) * total
            action = cand[n - 1]
            for i in range(n):
                if cum[i] > u:
                    action = cand[i]
                    break
        if record.shape[0] > moves:
            record[moves] = action
        fb._play(color, head, nxt, nst, npl, lsum, lsum2, code, info, hashes, chg, nb4, nb8, pow4, zobrist, action)
        moves += 1
    if info[fb.SUPERKO] != 0:
        return 0.0, moves
    s = fb._area_score(color, nb4, komi)
    return (1.0 if s > 0 else (-1.0 if s < 0 else 0.0)), moves


@njit(cache=True)
def _run(b, g, w, komi, inv_t, rs, record) -> tuple:
    """Play p_pi from the current position to the end; (outcome for Black, moves played)."""
    return _run_arrays(
        b[0],
        b[1],
        b[2],
        b[3],
        b[4],
        b[5],
        b[6],
        b[7],
        b[8],
        b[9],
        b[10],
        g[0],
        g[1],
        g[2],
        g[3],
        g[4],
        g[5],
        g[6],
        w[0],
        w[1],
        w[2],
        w[3],
        w[4],
        komi,
        inv_t,
        rs,
        record,
    )


@njit(cache=True)
def _playout_many(b, g, w, komi, inv_t, rs, histories, offsets, out, counts) -> None:
    record = np.empty(0, np.int64)
    for i in range(out.shape[0]):
        fb.replay(b, g, histories[offsets[i] : offsets[i + 1]])
        out[i], counts[i] = _run(b, g, w, komi, inv_t, rs, record)


@njit(cache=True)
def _playout_stack(stack, count, b, g, w, komi, inv_t, rs, out, moves) -> None:
    record = np.empty(0, np.int64)
    for i in range(count):
        fb.load_row(stack, i, b)
        out[i], moves[i] = _run(b, g, w, komi, inv_t, rs, record)


def _seed_state(seed: int) -> np.ndarray:
    return np.array([int(seed) & _MASK64], dtype=np.uint64)


def weight_tables(policy, board_size: int) -> tuple:
    """The compiled policy's tables from a ``RolloutPolicy`` (see the module docstring)."""
    from pglab.go.models.rollout_numpy import DENSE_FEATURES, _geometry, pattern_classes

    if policy.tactical:
        raise ValueError("FastRollout supports the non-tactical RolloutPolicy only (tactical=False)")
    pattern_weights = policy.pattern_weights.detach().cpu().numpy().astype(np.float64)
    dense_weights = policy.dense_weights.detach().cpu().numpy().astype(np.float64)
    wpass = policy.pass_weights.detach().cpu().numpy().astype(np.float64)
    cls, _ = pattern_classes()
    digits = (np.arange(4**8)[:, None] // 4 ** np.arange(8)[None, :]) % 4
    swapped = np.where(digits == 1, 2, np.where(digits == 2, 1, digits))
    swap = (swapped * 4 ** np.arange(8)[None, :]).sum(1)
    wpat = np.stack([pattern_weights[cls], pattern_weights[cls[swap]]])  # [0]: Black to play, [1]: White
    _, line, dist = _geometry(board_size)
    col = {name: i for i, name in enumerate(DENSE_FEATURES)}
    wline = np.where(line == 0, dense_weights[col["line_1"]], 0.0) + np.where(
        line == 1, dense_weights[col["line_2"]], 0.0
    )
    p = board_size * board_size
    wlast = np.zeros((p + 1, p))
    wprev = np.zeros((p + 1, p))
    for distance in range(1, 5):
        wlast[:p][dist == distance] = dense_weights[col[f"last_d{distance}"]]
    for distance in range(1, 3):
        wprev[:p][dist == distance] = dense_weights[col[f"prev_d{distance}"]]
    return (np.ascontiguousarray(wpat), wline.astype(np.float64), wlast, wprev, wpass)


class FastRollout:
    """p_pi on the compiled board: playouts from pyspiel states, and p_pi's logits.

    One instance owns one scratch board: use one instance per thread. A
    pyspiel state is loaded by replaying its history (≈ 0.6 µs per move), so
    a playout from a position k moves deep costs k replayed moves extra.
    """

    def __init__(self, tables: tuple, board_size: int, komi: float, temperature: float = 1.0):
        if temperature <= 0:
            raise ValueError(f"temperature must be positive, got {temperature}")
        self.board_size = int(board_size)
        self.komi = float(komi)
        self.temperature = float(temperature)
        self.w = tables
        self.g = fb.geometry(self.board_size)
        self.b = fb.new_arrays(self.board_size)
        self.moves_played = 0
        """moves played by the playouts so far (for µs-per-move timings)"""

    @classmethod
    def from_policy(cls, policy, board_size: int = 9, komi: float = 7.5, temperature: float = 1.0) -> FastRollout:
        return cls(weight_tables(policy, board_size), board_size, komi, temperature)

    @classmethod
    def from_checkpoint(cls, path, komi: float = 7.5, board_size: int = 9, temperature: float = 1.0) -> FastRollout:
        from pglab.go.models.checkpoint import load_model

        return cls.from_policy(load_model(path, "rollout"), board_size, komi, temperature)

    def _check(self, state: pyspiel.State) -> None:
        game = state.get_game()
        if game_board_size(game) != self.board_size or game_komi(game) != self.komi:
            raise ValueError(
                f"state is {game_board_size(game)}x{game_board_size(game)} komi {game_komi(game)}, "
                f"FastRollout is {self.board_size}x{self.board_size} komi {self.komi}"
            )

    def _load(self, state: pyspiel.State) -> None:
        fb.replay(self.b, self.g, np.asarray(state.history(), dtype=np.int64))

    def playout(self, state: pyspiel.State, seed: int) -> float:
        """Outcome for Black (+1 / -1 / 0, Tromp-Taylor with komi) of one p_pi playout; ``state`` is not modified."""
        return float(self.playout_many([state], seed)[0])

    def playout_many(self, states, seed: int) -> np.ndarray:
        """Outcomes for Black of one playout from each state, from one random stream seeded by ``seed``."""
        states = list(states)
        for s in states:
            self._check(s)
        hist = [np.asarray(state.history(), dtype=np.int64) for state in states]
        offsets = np.zeros(len(states) + 1, dtype=np.int64)
        offsets[1:] = np.cumsum([len(game_history) for game_history in hist])
        flat = np.concatenate(hist) if hist else np.zeros(0, np.int64)
        out = np.zeros(len(states))
        counts = np.zeros(len(states), dtype=np.int64)
        _playout_many(
            self.b, self.g, self.w, self.komi, 1.0 / self.temperature, _seed_state(seed), flat, offsets, out, counts
        )
        self.moves_played += int(counts.sum())
        return out

    def playout_boards(self, stack: tuple, count: int, seed: int) -> np.ndarray:
        """Outcomes for Black of one playout from each of the first ``count`` boards of ``stack``.

        ``stack`` is ``fast_board.new_stack(board_size, K)`` (the search's leaf boards): no pyspiel
        state and no replay; the boards are not modified. One random stream seeded by ``seed``.
        """
        if stack[0].shape[1] != self.board_size**2:
            raise ValueError(f"boards are not {self.board_size}x{self.board_size}")
        out = np.zeros(count)
        moves = np.zeros(count, dtype=np.int64)
        _playout_stack(
            stack, count, self.b, self.g, self.w, self.komi, 1.0 / self.temperature, _seed_state(seed), out, moves
        )
        self.moves_played += int(moves.sum())
        return out

    def playout_moves(self, state: pyspiel.State, seed: int) -> tuple[float, list[int]]:
        """(outcome, the actions played after ``state``): for checking against pyspiel."""
        self._check(state)
        self._load(state)
        record = np.zeros(self.g[6] + 2, dtype=np.int64)
        value, moves = _run(self.b, self.g, self.w, self.komi, 1.0 / self.temperature, _seed_state(seed), record)
        return float(value), [int(a) for a in record[:moves]]

    def logits(self, state: pyspiel.State) -> tuple[np.ndarray, np.ndarray]:
        """(logits (P + 1,), sensible-legal mask (P + 1,)) of the player to move.

        The logits equal ``RolloutPolicy.logits(board, to_play, last two moves)``;
        the mask is ``agents.legal_mask(state, sensible=True)``.
        """
        self._check(state)
        self._load(state)
        p = self.board_size**2
        z = np.empty(p + 1)
        legal = np.empty(p + 1, dtype=bool)
        _logits(self.b, self.g, self.w, z, legal)
        return z, legal

    def probabilities(self, state: pyspiel.State) -> np.ndarray:
        """p_pi(a | s) at temperature T over the sensible legal moves (what a playout samples from)."""
        z, legal = self.logits(state)
        z = np.where(legal, z / self.temperature, -np.inf)
        exp_logits = np.exp(z - z.max())
        return exp_logits / exp_logits.sum()


def playouts_per_second(
    fast: FastRollout, board_size: int = 9, komi: float = 7.5, n: int = 200, seed: int = 0
) -> tuple[float, float]:
    """(playouts/s, µs per move) of ``n`` playouts from the empty board (a benchmark helper)."""
    import time

    game = make_game(board_size, komi)
    states = [game.new_initial_state() for _ in range(n)]
    fast.playout_many(states[:1], seed)  # compile / warm up
    before = fast.moves_played
    start = time.perf_counter()
    fast.playout_many(states, seed)
    elapsed = time.perf_counter() - start
    return n / elapsed, elapsed / max(1, fast.moves_played - before) * 1e6
