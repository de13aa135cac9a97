"""Input planes on hand-made ASCII positions, checked against hand-counted numbers,
and the tactical arrays against brute force through OpenSpiel."""

import numpy as np
import pytest

from pglab.go.models.features import encode, encode_batch, num_planes, plane_names, tactics
from pglab.go.rules.board import BLACK, WHITE, board_from_ascii, board_from_state, gtp_to_action, make_game, to_play

POSITION = """
    .X.O.
    XO.O.
    .XO..
    .....
    ....."""


def plane(x, name, bins=4):
    return x[plane_names(bins).index(name)]


def at(arr, vertex, n=5):
    a = gtp_to_action(vertex, n)
    return arr.reshape(-1)[a]


def test_plane_names_match_count():
    for bins in (1, 3, 4, 8):
        assert len(plane_names(bins)) == num_planes(bins)


def test_hand_counted_liberties_captures_self_atari():
    board = board_from_ascii(POSITION)
    x = encode(board, BLACK)
    # White B4 is surrounded by A4, B5, B3: one liberty (C4)
    assert at(plane(x, "liberties_1"), "B4") == 1
    assert at(plane(x, "liberties_2"), "B5") == 1  # B5: A5, C5
    assert at(plane(x, "liberties_4+"), "D5") == 1  # D5-D4: C5, E5, C4, E4, D3
    # Black C4 captures B4 (one stone) and then has 2 liberties (C5, B4)
    assert at(plane(x, "capture_size_1"), "C4") == 1
    assert plane(x, "capture_size_1").sum() == 1
    assert at(plane(x, "liberties_after_2"), "C4") == 1
    # Black E5 is a self-atari of one stone; A5 joins B5 and A4 (3 stones, 2 liberties)
    assert at(plane(x, "self_atari_size_1"), "E5") == 1
    assert at(plane(x, "liberties_after_2"), "A5") == 1
    assert at(plane(x, "self_atari_size_1"), "A5") == 0
    # stones and colour planes are from the mover's view
    assert at(plane(x, "player"), "B5") == 1 and at(plane(x, "opponent"), "B4") == 1
    xw = encode(board, WHITE)
    assert at(plane(xw, "player"), "B4") == 1
    assert plane(x, "ones").all()


def test_suicide_is_not_sensible_and_eye_is_not_filled():
    board = board_from_ascii("""
        .X...
        X....
        .....
        ...O.
        ....X""")
    t = tactics(board, WHITE)
    assert at(t.legal, "A5") == 0 and at(t.libs_after, "A5") == 0  # suicide for White
    x = encode(board, BLACK)
    assert at(plane(x, "sensible"), "A5") == 0  # Black's own eye
    assert at(plane(x, "sensible"), "C3") == 1
    assert at(tactics(board, BLACK).eye, "A5") == 1


def test_capture_of_two_stones_frees_liberties():
    board = board_from_ascii("""
        OO.X.
        XXO..
        .....
        .....
        .....""")
    t = tactics(board, BLACK)
    # Black C5 captures A5-B5 and joins D5: liberties E5, D4 and the freed B5 (A5 is not adjacent)
    assert at(t.capture_size, "C5") == 2
    assert at(t.libs_after, "C5") == 3
    assert at(t.merged_size, "C5") == 2


def test_atari_features():
    board = board_from_ascii("""
        .OX..
        .....
        .....
        .....
        .....""")
    t = tactics(board, BLACK)
    assert at(t.makes_atari, "B4") == 1  # White B5 keeps only A5
    assert at(t.makes_atari, "A5") == 0  # ... but A5 would be a self-atari
    tw = tactics(board, WHITE)
    assert at(tw.saves_atari, "B4") == 0  # B5 has 2 liberties: not in atari
    board[4, 0] = BLACK  # Black A5: now White B5 is in atari
    assert at(tactics(board, WHITE).saves_atari, "B4") == 1


def test_turns_since_planes():
    board = board_from_ascii(POSITION)
    history = [gtp_to_action(v, 5) for v in ("C3", "B3", "D4")]
    x = encode(board, BLACK, history)
    assert at(plane(x, "turns_since_1"), "C3") == 1
    assert at(plane(x, "turns_since_2"), "B3") == 1
    assert at(plane(x, "turns_since_3"), "D4") == 1
    assert plane(x, "turns_since_4").sum() == 0


def test_batch_equals_single_and_planes_are_symmetric():
    board = board_from_ascii(POSITION)
    single = encode(board, BLACK, [12, 7])
    batch = encode_batch(np.stack([board, board]), np.array([BLACK, BLACK]), np.array([[12, 7], [12, 7]]))
    assert np.array_equal(batch[0], single) and np.array_equal(batch[1], single)
    rot = np.rot90(board).copy()
    assert np.array_equal(encode(rot, BLACK), np.rot90(encode(board, BLACK), axes=(1, 2)))


def _brute_libs_after(state, action, n):
    """Liberties of the mover's group at ``action`` after playing it, by flood fill."""
    color = to_play(state)
    s = state.clone()
    s.apply_action(action)
    b = board_from_state(s, n)
    r0, c0 = divmod(action, n)
    seen, stack, libs = {(r0, c0)}, [(r0, c0)], set()
    while stack:
        r, c = stack.pop()
        for rr, cc in ((r + 1, c), (r - 1, c), (r, c + 1), (r, c - 1)):
            if 0 <= rr < n and 0 <= cc < n:
                if b[rr, cc] == 0:
                    libs.add((rr, cc))
                elif b[rr, cc] == color and (rr, cc) not in seen:
                    seen.add((rr, cc))
                    stack.append((rr, cc))
    captured = int(np.sum(board_from_state(state, n) == -color) - np.sum(b == -color))
    return len(libs), captured, len(seen)


@pytest.mark.parametrize("n", [5, 7])
def test_tactics_match_brute_force_on_random_positions(n):
    rng = np.random.default_rng(n)
    game = make_game(n, 0.5)
    checked = 0
    for _ in range(12):
        state = game.new_initial_state()
        for _ in range(int(rng.integers(5, 3 * n * n // 2))):
            if state.is_terminal():
                break
            state.apply_action(int(rng.choice(state.legal_actions())))
        if state.is_terminal():
            continue
        t = tactics(board_from_state(state, n), to_play(state))
        legal = set(state.legal_actions()) - {n * n}
        assert legal <= set(np.flatnonzero(t.legal))  # ko is the only difference
        assert len(set(np.flatnonzero(t.legal)) - legal) <= 1
        for a in legal:
            libs, captured, size = _brute_libs_after(state, a, n)
            assert t.libs_after[a] == libs and t.capture_size[a] == captured and t.merged_size[a] == size
            checked += 1
    assert checked > 50


def test_colour_plane_is_appended_only_when_asked():
    board = board_from_ascii(POSITION)
    boards = np.stack([board, board])
    colours = np.array([BLACK, WHITE])
    plain = encode_batch(boards, colours, np.array([[12, 7], [12, 7]]))
    with_colour = encode_batch(boards, colours, np.array([[12, 7], [12, 7]]), colour=True)
    assert plain.shape[1] == num_planes(4) and with_colour.shape[1] == num_planes(4, colour=True) == num_planes(4) + 1
    assert np.array_equal(with_colour[:, :-1], plain)  # every other plane as before
    assert plane_names(4, colour=True)[-1] == "black_to_play" and plane_names(4, colour=True)[:-1] == plane_names(4)
    assert np.all(with_colour[0, -1] == 1) and np.all(with_colour[1, -1] == 0)  # 1 where Black is to play
    assert np.array_equal(encode_batch(boards, colours, np.array([[12, 7], [12, 7]]), colour=False), plain)
