"""Names in the stage drivers and the library say what they hold: no one- or two-character assigned names.

The drivers in experiments/ and the library in src/pglab/ are read by people who did not write them
(CONTRIBUTING.md: "Names say what they hold"). In a driver, a one- or two-character name is allowed only
where it is the lecture's symbol for the quantity (Q, V, J, the transition P and reward R, a state s and
action a, K repetitions of N episodes, a horizon T, a return G) and for ``_``, the name of what is thrown
away.  The library implements the math, so it may also use the math's conventional symbols, each with
one meaning (MATH_SYMBOLS).
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DRIVERS = sorted((ROOT / "experiments").glob("*.py"))

LECTURE_SYMBOLS = frozenset({"Q", "V", "J", "P", "R", "s", "a", "K", "N", "T", "G"})
ALLOWED = LECTURE_SYMBOLS | {"_"}
LIBRARY = sorted((ROOT / "src" / "pglab").rglob("*.py"))
MATH_SYMBOLS = {
    "i": "an index",
    "j": "a second index",
    "k": "a third index, or a step count",
    "n": "a count",
    "x": "an input (of a model, a function) or a coordinate",
    "y": "a target, or the other coordinate",
    "t": "a time step",
    "z": "a game's outcome, ±1 (Silver et al. 2016)",
    "v": "a value, v(s)",
    "g": "a gradient estimate g_hat",
    "p": "a probability",
    "q": "a second probability, or a quantile",
    "r": "a reward",
    "b": "a baseline (the lecture's b)",
    "u": "the move number U of the value net's training position (Silver et al. 2016)",
    "lo": "an interval's lower end",
    "hi": "an interval's upper end",
    "ax": "a matplotlib Axes",
    "pi": "a policy",
    "A": "a matrix of the formula in the docstring",
    "B": "a second matrix of the formula",
    "S": "a sum, or a covariance, of the formula",
}
"""The conventional symbols the library may use besides the lecture's, and the one thing each holds."""
LIBRARY_ALLOWED = ALLOWED | set(MATH_SYMBOLS)


def _names(target: ast.expr) -> Iterator[ast.Name]:
    if isinstance(target, ast.Name):
        yield target
    elif isinstance(target, ast.Tuple | ast.List):
        for element in target.elts:
            yield from _names(element)
    elif isinstance(target, ast.Starred):
        yield from _names(target.value)


def assigned_names(tree: ast.AST) -> Iterator[ast.Name]:
    """Every Name bound by an assignment, a loop or comprehension target, a walrus or ``with ... as``.

    A class body's own assignments are left out: they declare fields (a params model's keys, a record's
    columns), named by the files and APIs they mirror, not locals.
    """
    fields = {
        id(statement)
        for node in ast.walk(tree)
        if isinstance(node, ast.ClassDef)
        for statement in node.body
        if isinstance(statement, ast.Assign | ast.AnnAssign)
    }
    for node in ast.walk(tree):
        if id(node) in fields:
            continue
        targets: list[ast.expr] = []
        if isinstance(node, ast.Assign):
            targets = list(node.targets)
        elif isinstance(
            node, ast.AnnAssign | ast.AugAssign | ast.NamedExpr | ast.For | ast.AsyncFor | ast.comprehension
        ):
            targets = [node.target]
        elif isinstance(node, ast.With | ast.AsyncWith):
            targets = [item.optional_vars for item in node.items if item.optional_vars is not None]
        for target in targets:
            yield from _names(target)


def short_names(source: str, allowed: frozenset[str] | set[str] = ALLOWED) -> list[tuple[int, str]]:
    """(line, name), in source order, of every assigned name of at most two characters that is not allowed."""
    found = [name for name in assigned_names(ast.parse(source)) if len(name.id) <= 2 and name.id not in allowed]
    return [(name.lineno, name.id) for name in sorted(found, key=lambda name: (name.lineno, name.col_offset))]


def test_the_check_finds_short_names_of_every_kind():
    source = (
        "x = 1\n"
        "ab, (cd, *ef) = 1, (2, 3)\n"
        "for ij in []: pass\n"
        "squares = [kk for kk in range(3)]\n"
        "with open('f') as fh: pass\n"
        "if (wv := 3): pass\n"
        "n: int = 0\n"
        "total = 0\n"
        "total += 1\n"
        "Q, J, s, a, _ = 1, 2, 3, 4, 5\n"
        "class Fields:\n    lr: float = 0.1\n    def method(self):\n        wd = 2\n"
    )
    assert [name for _, name in short_names(source)] == ["x", "ab", "cd", "ef", "ij", "kk", "fh", "wv", "n", "wd"]


def test_drivers_have_no_short_names():
    assert DRIVERS, "no drivers found in experiments/"
    found = [
        f"experiments/{path.name}:{line}: {name}" for path in DRIVERS for line, name in short_names(path.read_text())
    ]
    assert not found, "one- or two-character names in the drivers (say what they hold):\n" + "\n".join(found)


def test_the_library_has_no_short_names_but_the_math_symbols():
    assert LIBRARY, "no modules found in src/pglab/"
    found = [
        f"{path.relative_to(ROOT)}:{line}: {name}"
        for path in LIBRARY
        for line, name in short_names(path.read_text(), LIBRARY_ALLOWED)
    ]
    assert not found, "one- or two-character names in the library (say what they hold):\n" + "\n".join(found)
