"""What every report section builds and reads: Section, Figure, Table, Tracked and the number formats.

A section builder takes the loaded :class:`Tracked` results and returns a
:class:`Section`, or None when its stage has not produced anything yet.
Captions state the claim and the measured number with its CI.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import pandas as pd


@dataclass
class Figure:
    svg: str
    caption: str


@dataclass
class Table:
    """A table of the report; the build sets ``name`` (its CSV: reports/tables/table-<name>.csv) and ``label``."""

    caption: str
    columns: list[str]
    rows: list[list[Any]]
    name: str = ""
    label: str = ""


@dataclass
class Section:
    """One part of the report.  ``appendix`` tables are printed whole after the last section."""

    id: str
    title: str
    lecture: str
    intro: str
    figures: list[Figure] = field(default_factory=list)
    tables: list[Table] = field(default_factory=list)
    appendix: list[Table] = field(default_factory=list)


@dataclass
class Tracked:
    """What the report reads: ``metrics[stage]`` = results/<stage>.json ({"headline", "results", "run"}) and
    ``series[stage][name]`` = plots/<stage>/<name>.csv."""

    metrics: dict[str, dict[str, Any]]
    series: dict[str, dict[str, pd.DataFrame]]

    def has(self, stage: str) -> bool:
        return stage in self.metrics


def ci(iv: Mapping[Any, float], digits: int = 2) -> str:
    """'3.58 [2.70, 4.79]' (fixed decimals)."""
    return f"{iv['value']:.{digits}f} [{iv['lo']:.{digits}f}, {iv['hi']:.{digits}f}]"


def ci_g(iv: dict, digits: int = 2) -> str:
    """'2.4 [1.8, 3.3]' (significant digits: for numbers spanning orders of magnitude)."""
    return f"{iv['value']:.{digits}g} [{iv['lo']:.{digits}g}, {iv['hi']:.{digits}g}]"


def iv_or_point(x: Any, digits: int = 3) -> str:
    """An interval dict as 'v [lo, hi]', a single seed's one as 'v (n = 1, no CI)', a number as 'v'."""
    if isinstance(x, dict):
        if x.get("lo") is None or x["lo"] != x["lo"]:
            return f"{x['value']:.{digits}f} (n = {x.get('n', 1)}, no CI)"
        return ci(x, digits)
    return f"{x:.{digits}f}"


def fmt(x: Any, digits: int = 3) -> str:
    if isinstance(x, float):
        return f"{x:.{digits}g}"
    return str(x)
