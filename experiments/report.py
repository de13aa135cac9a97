"""DVC stage ``report``: reports/index.html, reports/report.pdf and metrics/claims.json from the tracked metrics.

Never re-runs an experiment.  Its figures are also logged as MLflow artifacts;
metrics/claims.json (a DVC metric) holds each claim's number, CI and verdict,
so ``dvc metrics diff`` shows a verdict changing.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from pglab.io import write_json
from pglab.report.build import build
from pglab.stage import StageContext, run_stage

STAGE = "report"
EXPERIMENT_STAGES = ["gradient_study", "learning", "gait", "go_expert_data", "go_rollout", "go_sl", "go_rl", "go_value", "go_eval"]


def body(ctx: StageContext) -> None:
    out = build(
        ctx.root,
        EXPERIMENT_STAGES,
        params=ctx.params,
        title=ctx.section["title"],
        commit=ctx.tracker.tags["pglab.git_commit"],
        dirty=ctx.tracker.tags["pglab.git_dirty"] == "true",
    )
    claims = write_json(ctx.root / "metrics" / "claims.json", out["claims"])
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
