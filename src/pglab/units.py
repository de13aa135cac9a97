"""Units of work and their one resume mechanism (docs/DESIGN.md, "Units of work").

Every stage is *plan → units → reduce*:

* **plan** (library): params section + seed → a list of :class:`Unit`, each
  with a key that names it ("short_corridor/reinforce/N=64", "game/00042");
* **unit**: a module-level pure function of its arguments → a small picklable
  result; its random streams derive from (stage seed, unit key) only, never
  from the worker it lands on or the order units finish in;
* **reduce** (library): the results in plan order → headline, results, series.

:func:`run_units` runs a plan on any executor.  A finished unit's result is
stored atomically in ``<stage data folder>/units/`` under a fingerprint of
everything it depends on — the function, its arguments (shared objects by
content digest), the content of the files it reads, and the pglab source —
so a rerun after a kill (or with one param changed) recomputes only the units
whose fingerprint is new, and a stored result is never reused for other
inputs.
"""

from __future__ import annotations

import functools
import hashlib
import pickle
import re
import sys
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pglab.executor import Call, Executor, Shared
from pglab.io import atomic_write_bytes

_MISSING = object()


@dataclass(frozen=True)
class Unit:
    """One unit of a stage's plan."""

    key: str
    fn: Callable[..., Any]
    args: tuple = ()
    reads: tuple[str | Path, ...] = ()  # files whose content the result depends on (checkpoints)
    meta: dict = field(default_factory=dict, compare=False)  # for the driver (tags of its MLflow child run)

    def call(self) -> Call:
        return Call(self.key, self.fn, self.args)


def _canonical(obj: Any) -> Any:
    """A picklable form of a unit's arguments whose bytes depend on their content only."""
    if isinstance(obj, Shared):
        return ("shared", obj.digest)
    if isinstance(obj, dict):
        return (
            "dict",
            tuple(sorted(((str(key), _canonical(value)) for key, value in obj.items()), key=lambda kv: kv[0])),
        )
    if isinstance(obj, (list, tuple)):
        return (type(obj).__name__, tuple(_canonical(v) for v in obj))
    if isinstance(obj, Path):
        return ("path", str(obj))
    if isinstance(obj, np.ndarray):
        return ("ndarray", obj.dtype.str, obj.shape, obj.tobytes())
    if hasattr(obj, "__dataclass_fields__") or hasattr(obj, "__pydantic_fields__"):
        # a config (dataclass or params model) by its fields' values: never by pickling a model, whose
        # bytes hold its set of explicitly given fields, ordered by the process's string hashing
        return (type(obj).__qualname__, _canonical(vars(obj)))
    if "torch" in sys.modules:
        import torch

        if isinstance(obj, torch.Tensor):
            return _canonical(obj.detach().cpu().numpy())
    return obj


@functools.lru_cache(maxsize=256)
def _file_digest(path: str, mtime_ns: int, size: int) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def file_digest(path: str | Path) -> str:
    """Content hash of a file ("missing" if absent), cached per (path, mtime, size)."""
    p = Path(path)
    if not p.is_file():
        return "missing"
    stat = p.stat()
    return _file_digest(str(p.resolve()), stat.st_mtime_ns, stat.st_size)


@functools.lru_cache(maxsize=1)
def code_digest() -> str:
    """Hash of the pglab source: a result computed by other code is never reused."""
    import pglab

    root = Path(pglab.__file__).parent
    hasher = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        hasher.update(str(path.relative_to(root)).encode())
        hasher.update(path.read_bytes())
    return hasher.hexdigest()


def fingerprint(unit: Unit) -> str:
    hasher = hashlib.sha256()
    hasher.update(f"{unit.fn.__module__}.{unit.fn.__qualname__}\0{unit.key}\0{code_digest()}".encode())
    hasher.update(pickle.dumps(_canonical(unit.args), protocol=5))
    for path in unit.reads:
        hasher.update(f"\0{file_digest(path)}".encode())
    return hasher.hexdigest()


def _file_name(key: str) -> str:
    """A unit key as a file name: readable, and distinct keys never collide."""
    safe = re.sub(r"[^A-Za-z0-9_.=-]+", "_", key)[:80]
    return f"{safe}-{hashlib.sha256(key.encode()).hexdigest()[:10]}.pkl"


_MAGIC = b"PGLABSHA"
_DIGEST = 32
_TRAILER = len(_MAGIC) + _DIGEST


class UnitStore:
    """Finished units' results, one atomic pickle per unit, each under its fingerprint.

    Each file is the pickle followed by ``PGLABSHA`` and the SHA-256 of the
    pickle's bytes: ``pickle`` has no checksum, and a flipped byte in a stored
    float loads without complaint.  A file whose trailer does not match is
    recomputed with a warning, like one that does not unpickle.
    """

    def __init__(self, directory: str | Path):
        self.dir = Path(directory)

    def path(self, key: str) -> Path:
        return self.dir / _file_name(key)

    def load(self, key: str, fp: str) -> Any:
        """The stored result of ``key`` if its fingerprint is ``fp``, else the sentinel ``MISSING``."""
        path = self.path(key)
        if not path.is_file():
            return _MISSING
        try:
            data = path.read_bytes()
            if data[-_TRAILER:-_DIGEST] == _MAGIC and hashlib.sha256(data[:-_TRAILER]).digest() != data[-_DIGEST:]:
                # a flipped byte that pickle still loads (another float) would otherwise be reused
                print(
                    f"warning: recomputing unit {key!r}: its stored result {path} is damaged "
                    "(its content does not match its SHA-256)",
                    file=sys.stderr,
                )
                return _MISSING
            saved = pickle.loads(data)  # stops at the pickle's end, before the trailer
        except Exception as e:  # a damaged file is recomputed, never trusted
            print(f"warning: recomputing unit {key!r}: its stored result {path} is unreadable ({e})", file=sys.stderr)
            return _MISSING
        if not isinstance(saved, dict) or saved.get("fingerprint") != fp or saved.get("key") != key:
            return _MISSING
        return saved["result"]

    def save(self, key: str, fp: str, result: Any) -> None:
        body = pickle.dumps({"key": key, "fingerprint": fp, "result": result}, protocol=5)
        atomic_write_bytes(self.path(key), body + _MAGIC + hashlib.sha256(body).digest())

    def prune(self, keys: Iterable[str]) -> int:
        """Remove stored units not in ``keys`` (a plan that changed); returns how many."""
        keep = {_file_name(key) for key in keys}
        removed = 0
        if self.dir.is_dir():
            for path in self.dir.glob("*.pkl"):
                if path.name not in keep:
                    path.unlink(missing_ok=True)
                    removed += 1
        return removed


MISSING = _MISSING


def kind_of(key: str) -> str:
    """A unit's kind: its key up to the first "/" ("game/00042" -> "game"), for costs by kind."""
    return key.split("/", 1)[0]


@dataclass
class RunSummary:
    """What :func:`run_units` did (the stage's ``run`` block; ``pglab plan`` reads the costs)."""

    units: int = 0
    resumed: int = 0
    computed: int = 0
    seconds_by_kind: dict[str, float] = field(default_factory=dict)  # worker seconds of computed units
    computed_by_kind: dict[str, int] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return {
            "planned": self.units,
            "resumed": self.resumed,
            "computed": self.computed,
            "seconds_by_kind": {k: round(v, 4) for k, v in sorted(self.seconds_by_kind.items())},
            "computed_by_kind": dict(sorted(self.computed_by_kind.items())),
        }


def run_units(
    units: Sequence[Unit],
    executor: Executor | Callable[[], Executor],
    store: UnitStore | None,
    on_result: Callable[[Unit, Any, bool], None] | None = None,
    summary: RunSummary | None = None,
) -> dict[str, Any]:
    """Run a plan: stored units are reused, the rest go to ``executor``; results in plan order.

    ``on_result(unit, result, resumed)`` runs in this process as each result
    arrives (stored ones first): where the driver tracks and shows progress.
    A unit that raises stops the run with :class:`pglab.executor.UnitFailed`
    naming its key; the units finished before it stay stored.  ``executor``
    may be a factory, called only when some unit is not stored.
    """
    keys = [unit.key for unit in units]
    if len(set(keys)) != len(keys):
        dupes = sorted({key for key in keys if keys.count(key) > 1})
        raise ValueError(f"a plan's unit keys must be unique; repeated: {', '.join(dupes[:5])}")
    by_key = {unit.key: unit for unit in units}
    results: dict[str, Any] = {}
    todo: list[Unit] = []
    fps: dict[str, str] = {}
    summary = summary if summary is not None else RunSummary()
    summary.units += len(units)
    for unit in units:
        fps[unit.key] = unit_fingerprint = fingerprint(unit)
        hit = store.load(unit.key, unit_fingerprint) if store is not None else MISSING
        if hit is MISSING:
            todo.append(unit)
            continue
        results[unit.key] = hit
        summary.resumed += 1
        if on_result is not None:
            on_result(unit, hit, True)
    if not todo:
        return {key: results[key] for key in keys}
    if not isinstance(executor, Executor):
        executor = executor()
    for key, result, seconds in executor.run([u.call() for u in todo]):
        if store is not None:
            store.save(key, fps[key], result)
        results[key] = result
        summary.computed += 1
        kind = kind_of(key)
        summary.seconds_by_kind[kind] = summary.seconds_by_kind.get(kind, 0.0) + seconds
        summary.computed_by_kind[kind] = summary.computed_by_kind.get(kind, 0) + 1
        if on_result is not None:
            on_result(by_key[key], result, False)
    return {key: results[key] for key in keys}


@dataclass(frozen=True)
class StageWork:
    """How much work a stage's params make, for ``pglab plan`` (no unit is built or run).

    ``units_by_kind``: units per kind (the key prefix, see :func:`kind_of`);
    ``waves``: rounds that must run one after another (go_rl's iterations: the
    units of wave i+1 need the weights wave i produced), each holding
    ``units_by_kind[k] / waves`` units of kind k; ``serial_kinds``: kinds whose
    units run in the driver between waves (a training step); ``size_by_kind``:
    the work in one unit of a kind in any unit of measure (env steps, moves x
    simulations), so a cost measured under one profile scales to another
    (a kind without a size is assumed to cost the same in every profile).
    """

    units_by_kind: dict[str, int]
    waves: int = 1
    serial_kinds: tuple[str, ...] = ()
    size_by_kind: dict[str, float] = field(default_factory=dict)
