"""Atomic file writes: a killed stage never leaves a half-written output behind.

Every writer goes through :func:`atomic_write_bytes`: write a temp file in the
target's directory, fsync, then ``os.replace`` (atomic on POSIX).
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import shutil
import tempfile
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    file_desc, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(file_desc, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        # mkstemp creates 0600 files; outputs are meant to be read by everyone.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    return atomic_write_bytes(path, text.encode())


def atomic_write_tree(directory: str | Path, files: Mapping[str, bytes]) -> Path:
    """Replace ``directory`` by one holding exactly ``files`` (name -> bytes).

    The new tree is written beside it (``.<name>.tmp``), then swapped in with two renames; a kill leaves
    either the old tree or the new one whole at ``directory`` (or, between the renames, the old one at
    ``.<name>.old``), never a mix, and a failed write removes its temp tree.
    """
    directory = Path(directory)
    directory.parent.mkdir(parents=True, exist_ok=True)
    tmp = directory.with_name(f".{directory.name}.tmp")
    old = directory.with_name(f".{directory.name}.old")
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        tmp.mkdir()
        for name, data in files.items():
            (tmp / name).write_bytes(data)
        shutil.rmtree(old, ignore_errors=True)
        if directory.exists():
            os.replace(directory, old)
        os.replace(tmp, directory)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        if old.exists() and not directory.exists():
            os.replace(old, directory)
        raise
    shutil.rmtree(old, ignore_errors=True)
    return directory


def _clean(value: Any) -> Any:
    """JSON has no NaN/inf: write them as null so every reader can parse the file."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, Mapping):
        return {str(key): _clean(v) for key, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    return value


def json_bytes(obj: Any) -> bytes:
    """``obj`` as the project's JSON (indented, NaN/inf as null, newline-terminated)."""
    return (json.dumps(_clean(obj), indent=2, sort_keys=False) + "\n").encode()


def write_json(path: str | Path, obj: Any) -> Path:
    return atomic_write_bytes(path, json_bytes(obj))


def read_json(path: str | Path) -> Any:
    """A JSON file; a missing or corrupt one is an error naming it."""
    path = Path(path)
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: file not found (has its DVC stage run?)") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        from pglab.errors import UserError

        raise UserError(f"{path}: corrupt JSON: {e}", path, "rerun the stage that writes it (dvc repro)") from None


def write_csv(path: str | Path, rows: Iterable[Mapping[str, Any]], columns: list[str] | None = None) -> Path:
    """A CSV series; an empty one needs ``columns`` (a header-only file is still a valid series)."""
    rows = list(rows)
    if not rows and not columns:
        raise ValueError(f"{path}: an empty series needs its columns")
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns or list(rows[0]), lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow(
            {
                key: ("" if isinstance(value, float) and not math.isfinite(value) else value)
                for key, value in row.items()
            }
        )
    return atomic_write_text(path, buf.getvalue())
