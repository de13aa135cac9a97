"""The one exception type for expected errors in what a user gave pglab (a damaged file, a bad argument).

A loader that finds a file missing, truncated, bit-flipped or of the wrong
kind raises :class:`UserError` naming the file and what to do about it; the
stage drivers (``pglab.stage.run_stage``) and the ``pglab`` command print it
as one line ``error: ...`` and exit non-zero.  A traceback is for bugs only.

``UserError`` is a ``ValueError``, so callers that caught the loaders'
ValueError before keep working.
"""

from __future__ import annotations

import os
from pathlib import Path

MAX_DETAIL = 200
"""Characters kept of an underlying library's message (torch's can run to pages)."""


def one_line(text: object, limit: int = MAX_DETAIL) -> str:
    """``text`` as a single short line: its first non-empty line, shortened to ``limit`` characters.

    A first line that only announces the next ("Error(s) in loading state_dict
    for PolicyNet:") is joined with it.
    """
    lines = [line.strip() for line in str(text).splitlines() if line.strip()]
    first = lines[0] if lines else type(text).__name__ if isinstance(text, BaseException) else ""
    if first.endswith(":") and len(lines) > 1:
        first = f"{first} {lines[1]}"
    return first if len(first) <= limit else first[: limit - 3] + "..."


class UserError(ValueError):
    """An expected, user-facing error: ``<problem naming the file>; <what to do>`` on one line.

    ``path`` is the file concerned (None for a bad argument; named at the
    start of the message if ``problem`` does not already name it), ``fix``
    what the user should do (regenerate it with a named stage, pass another
    value, ...).
    """

    def __init__(self, problem: str, path: str | os.PathLike | None = None, fix: str = ""):
        self.path = Path(path) if path is not None else None
        self.problem = one_line(problem, 3 * MAX_DETAIL)
        self.fix = one_line(fix, MAX_DETAIL)
        text = self.problem
        if self.path is not None and str(self.path) not in text:
            text = f"{self.path}: {text}"
        super().__init__(f"{text}; {self.fix}" if self.fix else text)

    def __reduce__(self):  # picklable with its fields (a unit's error crosses processes)
        return (type(self), (self.problem, self.path, self.fix))


def corrupt(what: str, path: str | os.PathLike, detail: object, fix: str) -> UserError:
    """The error for a file that exists but cannot be trusted (truncated, bit-flipped, of another format).

    ``what`` names the kind of file ("checkpoint file", "position table");
    ``detail`` is the underlying reason, cut to one short line.
    """
    detail = one_line(detail)
    return UserError(f"corrupt {what} {path}" + (f": {detail}" if detail else ""), path, fix)
