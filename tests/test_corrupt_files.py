"""Damaged files are refused with one line naming the file and what to do, never a traceback nor a wrong result.

Each kind of file pglab reads (checkpoints, the expert position tables, SGF
games, params.yaml, the unit store) is truncated to half and has one byte in
its middle flipped; the real loader must raise ``pglab.errors.UserError`` (or
``ParamsError`` for params) on one line that names the file, or, for the unit
store (a cache), warn on one line and recompute.  Sweeps over every byte
check that no flip anywhere gives back different content silently; two stage
drivers run in-process on a damaged input and exit 1 with one ``error:`` line.
"""

from __future__ import annotations

import pickle
import re
import shutil
import struct
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from stage_driver import run_driver, save_params

from pglab.config import ParamsError, load_params
from pglab.errors import UserError
from pglab.executor.serial import SerialExecutor
from pglab.go.models.checkpoint import load_checkpoint, load_model, payload_digest, save_checkpoint
from pglab.go.models.networks import PolicyNet, ValueNet
from pglab.go.models.rollout_numpy import RolloutPolicy
from pglab.go.rules.record import GameRecord
from pglab.go.rules.sgf import read_sgf, write_sgf
from pglab.go.training.positions import PositionTable, load_table, save_table
from pglab.units import MISSING, RunSummary, Unit, UnitStore, fingerprint, run_units

ROOT = Path(__file__).resolve().parents[1]


# ---------------------------------------------------------------- the files and how they are damaged
def truncate(path: Path) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def middle_of_payload(path: Path) -> int:
    """The middle byte of the file, or of its largest member's data for a zip (checkpoints, .npz tables).

    (The middle of a zip may be a local header field no reader uses; the
    sweeps below flip every byte, headers included.)
    """
    if not zipfile.is_zipfile(path):
        return path.stat().st_size // 2
    with zipfile.ZipFile(path) as archive:
        largest = max(archive.infolist(), key=lambda info: info.compress_size)
    with path.open("rb") as f:  # the data follow the 30-byte local header, its name and its extra field
        f.seek(largest.header_offset + 26)
        name_len, extra_len = struct.unpack("<HH", f.read(4))
    return largest.header_offset + 30 + name_len + extra_len + largest.compress_size // 2


def flip_middle(path: Path) -> None:
    """XOR one byte in the middle with 0x80: an ASCII byte becomes invalid UTF-8, a binary one another value."""
    data = bytearray(path.read_bytes())
    data[middle_of_payload(path)] ^= 0x80
    path.write_bytes(bytes(data))


DAMAGE = {"truncated": truncate, "bit_flipped": flip_middle}


def small_table(board_size: int = 5, games: int = 4, per_game: int = 10, seed: int = 0) -> PositionTable:
    """A table of the shapes save_table writes (random content: only the file format matters here)."""
    rng = np.random.default_rng(seed)
    n, points = games * per_game, board_size * board_size
    return PositionTable(
        board_size=board_size,
        komi=5.5,
        boards=rng.integers(-1, 2, (n, board_size, board_size)).astype(np.int8),
        to_play=rng.choice([-1, 1], n).astype(np.int8),
        moves=rng.integers(0, points + 1, n).astype(np.int16),
        game_id=np.repeat(np.arange(games), per_game).astype(np.int32),
        result=rng.choice([-1, 1], n).astype(np.int8),
        history=rng.integers(-1, points, (n, 8)).astype(np.int16),
        legal=rng.random((n, points + 1)) < 0.5,
    )


def same_table(a: PositionTable, b: PositionTable) -> bool:
    return (a.board_size, a.komi) == (b.board_size, b.komi) and all(
        np.array_equal(getattr(a, k), getattr(b, k)) and getattr(a, k).dtype == getattr(b, k).dtype
        for k in ("boards", "to_play", "moves", "game_id", "result", "history", "legal")
    )


def a_record() -> GameRecord:
    return GameRecord(
        board_size=9,
        komi=7.5,
        moves=[40, 30, 0, 81, 80, 12, 14, 81, 81],
        result="B+3.5",
        black="gnugo",
        white="pglab-sl",
        info={"seed": 7, "level": 1},
    )


def write_policy(path: Path) -> Path:
    torch.manual_seed(0)
    return save_checkpoint(path, PolicyNet(board_size=5, filters=4, layers=2), {"stage": "test", "epochs_run": 1})


def write_value(path: Path) -> Path:
    torch.manual_seed(0)
    return save_checkpoint(path, ValueNet(board_size=5, filters=4, layers=2, hidden=8))


def write_rollout(path: Path) -> Path:
    torch.manual_seed(0)
    return save_checkpoint(path, RolloutPolicy(), {"board_size": 5, "history": []})


def write_params(path: Path) -> Path:
    shutil.copy(ROOT / "params.yaml", path)
    return path


def read_params(path: Path):
    return load_params(path, profiles_dir=ROOT / "experiments" / "profiles")


# kind -> (write a good file, the real loader, the words of what to do)
KINDS = {
    "policy_checkpoint": (write_policy, lambda p: load_model(p, "policy"), "go_sl or go_rl"),
    "value_checkpoint": (write_value, lambda p: load_model(p, "value"), "go_value"),
    "rollout_checkpoint": (write_rollout, lambda p: load_model(p, "rollout"), "go_rollout"),
    "position_table": (lambda p: save_table(p, small_table()), load_table, "run go_expert_data again"),
    "sgf": (lambda p: write_sgf(p, a_record()), read_sgf, "regenerate"),
    "params": (write_params, read_params, ""),  # cut at half it is valid YAML: the first missing key is named
}
SUFFIX = {"position_table": ".npz", "sgf": ".sgf", "params": ".yaml"}


def assert_one_line_naming(error: Exception, path: Path, fix_words: str) -> None:
    text = str(error)
    assert "\n" not in text and len(text) < 700, text
    assert str(path) in text, text
    assert fix_words in text, text


@pytest.mark.parametrize("damage", sorted(DAMAGE))
@pytest.mark.parametrize("kind", sorted(KINDS))
def test_a_damaged_file_is_one_line_naming_it(tmp_path, kind, damage):
    write, load, fix_words = KINDS[kind]
    path = tmp_path / f"file{SUFFIX.get(kind, '.pt')}"
    write(path)
    load(path)  # intact: loads
    DAMAGE[damage](path)
    expected = ParamsError if kind == "params" else UserError
    with pytest.raises(expected, match=re.escape(str(path))) as caught:
        load(path)
    assert_one_line_naming(caught.value, path, fix_words)


@pytest.mark.parametrize("kind", ["policy_checkpoint", "position_table", "sgf"])
def test_a_missing_file_is_one_line_naming_it(tmp_path, kind):
    _, load, _ = KINDS[kind]
    path = tmp_path / "nowhere" / "file.bin"
    with pytest.raises(UserError, match=re.escape(str(path))) as caught:
        load(path)
    assert "\n" not in str(caught.value) and str(path) in str(caught.value)


# ---------------------------------------------------------------- no flip anywhere is silently accepted
def sweep(path: Path, load, same, step: int, bits=(0x01, 0x10, 0x80)) -> dict[str, int]:
    """Flip each ``step``-th byte of ``path`` by each of ``bits``: count refusals and identical loads.

    A flip may land where it does not matter (a zip timestamp): then the
    load must give back exactly the original content.
    """
    original = path.read_bytes()
    reference = load(path)
    damaged = path.with_name("damaged" + path.suffix)
    counts = {"refused": 0, "identical": 0}
    for index in range(0, len(original), step):
        for bit in bits:
            data = bytearray(original)
            data[index] ^= bit
            damaged.write_bytes(bytes(data))
            try:
                back = load(damaged)
            except UserError as error:
                assert "\n" not in str(error) and str(damaged) in str(error)
                counts["refused"] += 1
                continue
            assert same(back, reference), f"byte {index} ^ {bit:#x} gave different content silently"
            counts["identical"] += 1
    return counts


def same_model(a, b) -> bool:
    sa, sb = a.state_dict(), b.state_dict()
    return type(a) is type(b) and sa.keys() == sb.keys() and all(torch.equal(sa[k], sb[k]) for k in sa)


@pytest.mark.slow  # loads a checkpoint once per flipped byte
def test_no_flipped_byte_of_a_checkpoint_loads_other_weights(tmp_path):
    # torch.load checks no CRC: without the stored SHA-256 most of these flips would load silently
    path = write_policy(tmp_path / "sl.pt")
    counts = sweep(
        path,
        lambda p: (load_model(p), load_checkpoint(p)["meta"]),
        lambda x, y: same_model(x[0], y[0]) and x[1] == y[1],
        step=17,
    )
    assert counts["refused"] > 0.5 * sum(counts.values())


def test_no_flipped_byte_of_a_position_table_loads_other_positions(tmp_path):
    path = save_table(tmp_path / "t.npz", small_table())
    counts = sweep(path, load_table, same_table, step=3, bits=(0x01, 0x80))
    assert counts["refused"] > 0.5 * sum(counts.values())


def test_no_flipped_byte_of_an_sgf_file_reads_another_game(tmp_path):
    # plain text: a flipped move letter still parses, so the PGSHA digest it carries decides
    path = write_sgf(tmp_path / "g.sgf", a_record())
    counts = sweep(path, read_sgf, lambda a, b: a == b, step=1, bits=(0x01, 0x02, 0x04, 0x08, 0x10, 0x20, 0x40, 0x80))
    assert counts["refused"] > 0.5 * sum(counts.values())


def test_an_edited_sgf_without_its_digest_is_read_as_it_is(tmp_path):
    path = write_sgf(tmp_path / "g.sgf", a_record())
    text = path.read_bytes()
    start = text.index(b"PGSHA[")
    edited = text[:start] + text[text.index(b"]", start) + 1 :]
    path.write_bytes(edited.replace(b"PB[gnugo]", b"PB[someone]"))
    assert read_sgf(path).black == "someone"
    path.write_bytes(text.replace(b"PB[gnugo]", b"PB[someone]"))  # the same edit, digest kept: refused
    with pytest.raises(UserError, match="delete its PGSHA"):
        read_sgf(path)


# ---------------------------------------------------------------- checkpoints that load but are wrong
def test_a_checkpoint_of_another_kind_names_the_kind_needed(tmp_path):
    path = write_value(tmp_path / "v.pt")
    with pytest.raises(UserError, match=r"holds a 'value' model, expected 'policy'.*go_sl or go_rl") as caught:
        load_model(path, "policy")
    assert "\n" not in str(caught.value)


def _save_raw(path: Path, payload) -> Path:
    torch.save(payload, path)
    return path


def test_missing_keys_wrong_shapes_and_foreign_files_are_refused(tmp_path):
    net = PolicyNet(board_size=5, filters=4, layers=2)
    good = {"kind": "policy", "config": dict(net.config), "state_dict": net.state_dict(), "meta": {}}
    bigger = PolicyNet(board_size=5, filters=8, layers=2).state_dict()
    cases = {
        "no_state_dict.pt": ({"kind": "policy", "config": dict(net.config)}, "not a pglab checkpoint"),
        "a_tensor.pt": (torch.zeros(3), "not a pglab checkpoint"),
        "wrong_shapes.pt": ({**good, "state_dict": bigger}, "do not fit a policy network"),
        "missing_weight.pt": (
            {**good, "state_dict": dict(list(net.state_dict().items())[1:])},
            "do not fit a policy network",
        ),
        "bad_config.pt": ({**good, "config": {"no_such_argument": 1}}, "do not fit a policy network"),
        "unknown_kind.pt": ({**good, "kind": "critic"}, "unknown model kind 'critic'"),
    }
    for name, (payload, words) in cases.items():
        path = _save_raw(tmp_path / name, payload)
        with pytest.raises(UserError, match=words) as caught:
            load_model(path)
        assert "\n" not in str(caught.value) and str(path) in str(caught.value)
    # a digest over wrong shapes is still refused by the network, and the digest covers the config
    consistent = {**good, "state_dict": bigger}
    consistent["sha256"] = payload_digest(consistent)
    with pytest.raises(UserError, match="do not fit"):
        load_model(_save_raw(tmp_path / "consistent.pt", consistent))
    (tmp_path / "table.pt").write_bytes(save_table(tmp_path / "t.npz", small_table()).read_bytes())
    with pytest.raises(UserError, match="corrupt checkpoint file"):
        load_model(tmp_path / "table.pt")


def test_a_checkpoint_written_before_the_digest_still_loads(tmp_path):
    net = PolicyNet(board_size=5, filters=4, layers=2)
    path = _save_raw(
        tmp_path / "old.pt",
        {"kind": "policy", "config": dict(net.config), "state_dict": net.state_dict(), "meta": {"stage": "old"}},
    )
    assert same_model(load_model(path), net) and "sha256" not in load_checkpoint(path)


def test_a_binary_or_directory_params_file_is_one_line(tmp_path):
    binary = tmp_path / "params.yaml"
    binary.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(ParamsError, match="not a UTF-8 text file") as caught:
        read_params(binary)
    assert_one_line_naming(caught.value, binary, "restore it")
    with pytest.raises(ParamsError, match="cannot read it"):
        read_params(tmp_path)
    syntax = tmp_path / "syntax.yaml"
    syntax.write_text("seed: 1\nx: [\n  y: }\n")
    with pytest.raises(ParamsError, match=r"not valid YAML at line 3, column 6") as caught:
        read_params(syntax)
    assert "\n" not in str(caught.value)


# ---------------------------------------------------------------- the unit store: a cache, recomputed
def _square(x):
    return {"x": x, "square": float(x * x), "history": [0.1 * i for i in range(50)]}


@pytest.mark.parametrize("damage", sorted(DAMAGE))
def test_a_damaged_stored_unit_is_recomputed_with_one_warning(tmp_path, capsys, damage):
    store = UnitStore(tmp_path / "units")
    unit = Unit("sq/3", _square, (3,))
    expected = run_units([unit], SerialExecutor(), store)["sq/3"]
    path = store.path("sq/3")
    DAMAGE[damage](path)
    capsys.readouterr()
    assert store.load("sq/3", fingerprint(unit)) is MISSING
    warning = capsys.readouterr().err.strip().splitlines()
    assert len(warning) == 1 and warning[0].startswith("warning: recomputing unit 'sq/3'") and str(path) in warning[0]
    summary = RunSummary()
    assert run_units([unit], SerialExecutor(), store, summary=summary)["sq/3"] == expected
    assert summary.computed == 1 and store.load("sq/3", fingerprint(unit)) == expected


def test_no_flipped_byte_of_a_stored_unit_is_reused(tmp_path, capsys):
    # pickle has no checksum: a flipped digit of a stored float loads fine; the SHA-256 trailer refuses it
    store = UnitStore(tmp_path / "units")
    unit = Unit("sq/7", _square, (7,))
    expected = run_units([unit], SerialExecutor(), store)["sq/7"]
    path = store.path("sq/7")
    original = path.read_bytes()
    assert pickle.loads(original)["result"] == expected
    fp = fingerprint(unit)
    reused = 0
    for index in range(len(original)):
        data = bytearray(original)
        data[index] ^= 0x04
        path.write_bytes(bytes(data))
        hit = store.load("sq/7", fp)
        if hit is not MISSING:
            assert hit == expected, f"byte {index}: a damaged result was reused"
            reused += 1
    capsys.readouterr()
    assert reused < 0.1 * len(original)  # only flips in the trailer's magic leave the (intact) pickle readable


# ---------------------------------------------------------------- stage drivers: exit 1, one line
def stage_dir(tmp_path: Path) -> Path:
    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    params["profile"] = "default"
    params["go_expert_data"].update(board_size=5, komi=5.5)
    params["go_rollout"] = {"epochs": 1, "batch_size": 64, "lr": 0.05, "l2": 0.00001, "tactical": False}
    save_params(tmp_path, params)
    expert = tmp_path / "data" / "go" / "expert"
    table = small_table()
    save_table(expert / "train.npz", table.subset(table.game_id < 3))
    save_table(expert / "test.npz", table.subset(table.game_id == 3))
    return tmp_path


def assert_one_error_line(code: int, stderr: str, stage: str, path: Path) -> None:
    assert code == 1
    assert "Traceback" not in stderr
    errors = [line for line in stderr.splitlines() if "error:" in line]
    assert len(errors) == 1 and errors[0].startswith(f"error: {stage}: "), stderr
    assert str(path) in errors[0], errors[0]


def test_go_rollout_with_a_truncated_train_table_exits_1_with_one_line(tmp_path, capfd):
    directory = stage_dir(tmp_path)
    train = directory / "data" / "go" / "expert" / "train.npz"
    truncate(train)
    code = run_driver("go_rollout", directory)
    assert_one_error_line(code, capfd.readouterr().err, "go_rollout", train)
    assert not (directory / "data" / "go" / "rollout" / "rollout_policy.pt").exists()
    assert not (directory / "metrics" / "go_rollout").exists()
    assert not (directory / "results" / "go_rollout.json").exists()


@pytest.mark.parametrize("damage", sorted(DAMAGE))
def test_go_sl_with_a_damaged_rollout_checkpoint_exits_1_with_one_line(tmp_path, capfd, damage):
    directory = stage_dir(tmp_path)
    checkpoint = write_rollout(directory / "data" / "go" / "rollout" / "rollout_policy.pt")
    DAMAGE[damage](checkpoint)
    code = run_driver("go_sl", directory)
    assert_one_error_line(code, capfd.readouterr().err, "go_sl", checkpoint)
    assert not (directory / "data" / "go" / "sl" / "sl_policy.pt").exists()


def test_go_sl_without_the_rollout_checkpoint_exits_1_with_one_line(tmp_path, capfd):
    directory = stage_dir(tmp_path)
    code = run_driver("go_sl", directory)
    assert_one_error_line(
        code, capfd.readouterr().err, "go_sl", directory / "data" / "go" / "rollout" / "rollout_policy.pt"
    )


def test_go_eval_with_a_truncated_checkpoint_exits_1_with_one_line(tmp_path, capfd):
    # the checkpoint is loaded inside a unit (a worker): the unit's UserError is still one line, no traceback
    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    params["profile"] = "default"
    params["go_expert_data"].update(board_size=5, komi=5.5)
    params["go_eval"].update(
        checkpoints={"sl": "ck/sl.pt", "rollout": "ck/rollout.pt", "rl": "ck/rl.pt", "value": "ck/value.pt"},
        policies=["random", "sl"],
        lambdas=[1.0],
        gnugo_levels=[1],
        games_per_pair=1,
        featured={"games": 1, "pairs": [], "extended": []},
        paired={"entrants": [], "opponent": "gnugo_l1", "games": 1},
        pachi={"playouts": [], "equal_time": 0},
        rollout_impl="numpy",
    )
    params["go_eval"]["mcts"].update(simulations=2, batch_size=2, max_seconds=0.0)
    save_params(tmp_path, params)
    for name, write in (("sl", write_policy), ("rl", write_policy), ("value", write_value), ("rollout", write_rollout)):
        write(tmp_path / "ck" / f"{name}.pt")
    truncate(tmp_path / "ck" / "sl.pt")
    code = run_driver("go_eval", tmp_path)
    assert_one_error_line(code, capfd.readouterr().err, "go_eval", Path("ck/sl.pt"))


def test_a_table_of_another_layout_is_refused_naming_what_is_wrong(tmp_path):
    # a readable .npz that save_table did not write: wrong shapes, a member missing, values out of range
    table = small_table()
    arrays = {
        name: getattr(table, name)
        for name in ("board_size", "komi", "boards", "to_play", "moves", "game_id", "result", "history", "legal")
    }
    cases = {
        "scalar_moves": ({"moves": np.int16(3)}, "moves has 0 dimensions"),
        "short_legal": ({"legal": table.legal[:, :5]}, "legal has shape (40, 5), expected (40, 26)"),
        "huge_board": ({"board_size": 99}, "board size 99"),
        "off_board_move": ({"moves": table.moves + 100}, "moves out of range"),
        "no_komi": ({"komi": None}, "komi is not a file in the archive"),
    }
    for name, (override, words) in cases.items():
        content = {k: v for k, v in {**arrays, **override}.items() if v is not None}
        path = tmp_path / f"{name}.npz"
        np.savez_compressed(path, **content)
        with pytest.raises(UserError, match=re.escape(words)) as caught:
            load_table(path)
        assert_one_line_naming(caught.value, path, "run go_expert_data again")
