"""The one way tests read a stage's numbers: results/<stage>.json ({"headline", "results", "run"}).

metrics/<stage>.json is only the stage's DVC metric view (pglab.tracking.metric_view of its headline).
"""

from __future__ import annotations

import csv
import json
from pathlib import Path


def results_file(root: Path, stage: str) -> Path:
    return Path(root) / "results" / f"{stage}.json"


def read_stage_results(root: Path, stage: str) -> dict:
    return json.loads(results_file(root, stage).read_text())


def plot_rows(table: Path) -> list[dict]:
    """A plot table's rows without its timing columns (``seconds``, ``seconds_per_estimate``,
    ``episodes_per_second``: the machine's, not the params'); the rest is decided by params + seed alone."""
    with Path(table).open(newline="") as handle:
        return [{k: v for k, v in row.items() if "second" not in k} for row in csv.DictReader(handle)]
