"""The one way tests read a stage's numbers: results/<stage>.json ({"headline", "results", "run"}).

metrics/<stage>.json is only the stage's DVC metric view (pglab.tracking.metric_view of its headline).
"""

from __future__ import annotations

import json
from pathlib import Path


def results_file(root: Path, stage: str) -> Path:
    return Path(root) / "results" / f"{stage}.json"


def read_stage_results(root: Path, stage: str) -> dict:
    return json.loads(results_file(root, stage).read_text())
