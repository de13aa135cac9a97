"""Where a result came from: git commit, dirty flag, repository root."""

from __future__ import annotations

import subprocess
from pathlib import Path

DVC_WRITTEN = ("dvc.lock", "results", "metrics", "plots", "reports", "data")
"""What `dvc repro` writes: every out, metric and plot of dvc.yaml lies under one of these (tested)."""


def _git(args: list[str], cwd: Path) -> str | None:
    try:
        out = subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True, timeout=20, check=True)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip()


def repo_root(start: str | Path = ".") -> Path:
    """The enclosing git work tree (or ``start`` itself outside one)."""
    start = Path(start).resolve()
    top = _git(["rev-parse", "--show-toplevel"], start)
    return Path(top) if top else start


def git_commit(root: Path) -> str:
    return _git(["rev-parse", "HEAD"], root) or "unknown"


def git_dirty(root: Path) -> bool:
    """True if tracked source files differ from HEAD.

    What ``dvc repro`` itself rewrites (dvc.lock, results, metrics, plots, reports, data) does
    not count, or every stage after the first would call its run dirty.
    """
    excludes = [f":(exclude){p}" for p in DVC_WRITTEN]
    status = _git(["status", "--porcelain", "--untracked-files=no", "--", ".", *excludes], root)
    return bool(status)
