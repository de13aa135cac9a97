"""Names of estimators and MDP builders that live outside pglab (docs/DESIGN.md, *Plugins*).

A name is resolved in this order, by :func:`resolve`:

1. a built-in name (the caller's dict: ``ESTIMATORS``, ``MDPS``);
2. ``module:attr`` (an *import path*: ``mypkg.estimators:my_reinforce``), imported on the spot;
3. a name in an entry-point group of the installed packages (``pglab.estimators``,
   ``pglab.mdps``), declared in a package's ``pyproject.toml``.

Resolution depends on the name only, never on what was imported before, so a
spawned worker that receives the name resolves it to the same object as the
driver.  A name that does not resolve raises :class:`UnknownName` (a
``KeyError``) whose message names the name, why (module not found, attribute
missing, not registered with the decorator, not an entry point) and the
built-in names.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import inspect
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pglab.errors import one_line

BUILT_IN = "built-in"


class UnknownName(KeyError):
    """A name that is not built-in, not an importable ``module:attr`` and not an entry point.

    ``str()`` is the message itself (a bare ``KeyError`` would quote it).
    """

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


@dataclass(frozen=True)
class Resolved:
    """What a name refers to and where it came from.

    Attributes:
        obj: the attribute (a decorated function, an ``EstimatorInfo``, a builder).
        origin: ``"built-in"``, ``"import path"`` or ``"entry point <distribution>"``.
        source: the file that defines it (for unit fingerprints), or None if unknown.
    """

    obj: Any
    origin: str
    source: str | None = None


def is_import_path(name: str) -> bool:
    """``module:attr`` (both parts non-empty)."""
    module, sep, attr = name.partition(":")
    return bool(sep and module and attr)


def _source_of(obj: Any, module: Any = None) -> str | None:
    for candidate in (obj, getattr(obj, "fn", None), module):
        if candidate is None:
            continue
        try:
            path = inspect.getsourcefile(candidate)
        except TypeError:
            continue
        if path:
            return str(Path(path).resolve())
    return None


def _import_attr(name: str, what: str, built_in: Iterable[str]) -> Resolved:
    module_name, _, attr = name.partition(":")
    known = _known(built_in)
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as e:
        if e.name and (module_name == e.name or module_name.startswith(e.name + ".")):
            raise UnknownName(
                f"{what} {name!r}: module {module_name!r} not found (install its package or put it on "
                f"PYTHONPATH); {known}"
            ) from None
        raise UnknownName(f"{what} {name!r}: importing {module_name!r} failed: {one_line(e)}; {known}") from None
    except Exception as e:  # the plugin's own module raised while importing
        raise UnknownName(
            f"{what} {name!r}: importing {module_name!r} failed: {type(e).__name__}: {one_line(e)}; {known}"
        ) from None
    obj: Any = module
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise UnknownName(f"{what} {name!r}: module {module_name!r} has no attribute {attr!r}; {known}")
        obj = getattr(obj, part)
    return Resolved(obj, "import path", _source_of(obj, module))


def entry_points(group: str) -> dict[str, importlib.metadata.EntryPoint]:
    """The installed packages' entry points of ``group``, by name (the first of a duplicated name wins)."""
    out: dict[str, importlib.metadata.EntryPoint] = {}
    for entry_point in importlib.metadata.entry_points(group=group):
        out.setdefault(entry_point.name, entry_point)
    return out


def distribution_of(ep: importlib.metadata.EntryPoint) -> str:
    dist = getattr(ep, "dist", None)
    return getattr(dist, "name", None) or "?"


def _known(built_in: Iterable[str]) -> str:
    return f"built-in: {', '.join(sorted(built_in))}"


def resolve(name: str, built_in: dict[str, Any], group: str, what: str) -> Resolved:
    """``name`` as a built-in, an import path or an entry point of ``group`` (see the module docstring).

    ``what`` names the kind in messages ("estimator", "MDP").
    """
    if not isinstance(name, str) or not name:
        raise UnknownName(f"{what} name must be a non-empty string, got {name!r}; {_known(built_in)}")
    if name in built_in:
        return Resolved(built_in[name], BUILT_IN)
    if ":" in name:
        if not is_import_path(name):
            raise UnknownName(f"{what} {name!r}: an import path is 'module:attr'; {_known(built_in)}")
        return _import_attr(name, what, built_in)
    entry_point = entry_points(group).get(name)
    if entry_point is None:
        raise UnknownName(
            f"must be one of the built-in {what}s {', '.join(sorted(built_in))}, an import path module:attr "
            f"or an entry point of the group {group!r} of an installed package, got {name!r}"
        )
    try:
        obj = entry_point.load()
    except Exception as e:
        raise UnknownName(
            f"{what} {name!r}: the entry point {entry_point.value!r} of {distribution_of(entry_point)} (group "
            f"{group!r}) does not "
            f"load: {type(e).__name__}: {one_line(e)}; {_known(built_in)}"
        ) from None
    return Resolved(obj, f"entry point {distribution_of(entry_point)}", _source_of(obj))


def check_callable(resolved: Resolved, name: str, what: str, built_in: Iterable[str]) -> Callable:
    if not callable(resolved.obj):
        raise UnknownName(
            f"{what} {name!r} ({resolved.origin}) is a {type(resolved.obj).__name__}, not a function; "
            f"{_known(built_in)}"
        )
    return resolved.obj
