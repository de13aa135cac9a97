"""DVC stage ``report``: reports/index.html, reports/report.pdf and the claims from the stages' results.

Never re-runs an experiment: reads results/<stage>.json and plots/.  Its figures
are also logged as MLflow artifacts.  results/claims.json holds each claim's
number, CI, null and verdict; metrics/claims/ (the DVC metric) one file per claim
with its number, CI and verdict_rank and one per verdict with its count, so
``dvc metrics diff`` shows a verdict changing.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from pglab.io import write_json
from pglab.plan import STAGES
from pglab.report.build import build
from pglab.report.claims import claims_metric_view
from pglab.stage import StageContext, run_stage
from pglab.tracking import write_metric_view

STAGE = "report"
EXPERIMENT_STAGES = [stage for stage in STAGES if stage != STAGE]
"""The stages whose results the report reads: every stage of the pipeline (``pglab.plan.STAGES``) but itself."""


def body(ctx: StageContext) -> None:
    out = build(
        ctx.root,
        EXPERIMENT_STAGES,
        params=ctx.params,
        title=ctx.section["title"],
        commit=ctx.tracker.tags["pglab.git_commit"],
        dirty=ctx.tracker.tags["pglab.git_dirty"] == "true",
    )
    # the whole evaluation first, then its metric view (never newer than what it is derived from)
    claims = write_json(ctx.root / "results" / "claims.json", out["claims"])
    write_metric_view(ctx.root / "metrics" / "claims", claims_metric_view(out["claims"]))
    ctx.tracker.parent.log_artifact(out["html"])
    ctx.tracker.parent.log_artifact(claims)
    ctx.tracker.parent.log_artifact(out["pdf"])
    with tempfile.TemporaryDirectory() as tmp:
        for name, svg in out["figures"].items():
            (Path(tmp) / name).write_text(svg)
            ctx.tracker.parent.log_artifact(Path(tmp) / name, "figures")
    ctx.tracker.parent.set_tags({"pglab.report_sections": ",".join(out["sections"])})
    print(f"wrote {out['html']} and {out['pdf']} ({len(out['sections'])} sections)", file=sys.stderr)


if __name__ == "__main__":
    sys.exit(run_stage(STAGE, body, description=__doc__))
