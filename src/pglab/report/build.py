"""Build reports/index.html and reports/report.pdf from the tracked metrics and series.

The report never re-runs an experiment: it reads ``results/<stage>.json`` (each
stage's whole document; ``metrics/<stage>/`` is only its DVC metric view) and
``plots/<stage>/*.csv``, renders the claims summary and the sections of
:mod:`pglab.report.sections` with Jinja2 (figures inline as SVG, so the HTML
renders offline) and prints the same HTML to PDF with WeasyPrint.  Every
table is also written as reports/tables/<name>.csv, which the HTML links.
"""

from __future__ import annotations

import hashlib
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import jinja2
import pandas as pd
import yaml
from markupsafe import Markup

from pglab.io import atomic_write_bytes, atomic_write_text, write_csv
from pglab.report.base import Section, Table, Tracked
from pglab.report.claims import claims_json
from pglab.report.sections import SECTIONS, SUMMARY
from pglab.tracking.dvc_outputs import read_stage_results, results_path

TEMPLATES = Path(__file__).parent / "templates"


def load_tracked(root: Path, stages: list[str]) -> Tracked:
    """results/<stage>.json and plots/<stage>/*.csv of the stages that have run."""
    metrics: dict[str, Any] = {}
    series: dict[str, dict[str, pd.DataFrame]] = {}
    for stage in stages:
        if not results_path(root, stage).exists():
            continue
        metrics[stage] = read_stage_results(root, stage)
        series[stage] = {}
        for csv in sorted((root / "plots" / stage).glob("*.csv")):
            try:
                series[stage][csv.stem] = pd.read_csv(csv)
            except (pd.errors.ParserError, pd.errors.EmptyDataError) as e:
                raise ValueError(f"{csv}: corrupt CSV series: {e}") from None
    return Tracked(metrics=metrics, series=series)


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16] if path.exists() else "absent"


def footer(root: Path, tracked: Tracked, params: dict[str, Any], commit: str, dirty: bool) -> dict[str, Any]:
    """The reproducibility footer (docs/DESIGN.md, "The report"): commit, dvc.lock hash, params, MLflow run ids."""
    runs = [
        {
            "stage": stage,
            "experiment_id": stage_metrics.get("run", {}).get("mlflow_experiment_id", "?"),
            "run_id": stage_metrics.get("run", {}).get("mlflow_parent_run_id", "?"),
            "wall_time_s": stage_metrics.get("run", {}).get("wall_time_s"),
        }
        for stage, stage_metrics in tracked.metrics.items()
    ]
    return {
        "commit": commit,
        "dirty": dirty,
        "dvc_lock": _sha256(root / "dvc.lock"),
        "params_yaml": yaml.safe_dump(params, sort_keys=False, width=100),
        "runs": runs,
        "built": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"),
    }


def number_tables(summary: Section | None, sections: list[Section]) -> list[Table]:
    """Name and label every table by its number (claims, 3-1, A-2); return the appendix tables in order."""
    if summary is not None:
        for i, table in enumerate(summary.tables):
            table.name = "claims" if i == 0 else f"claims-{i + 1}"
            table.label = "Claims"
    appendix = []
    for section_no, section in enumerate(sections, start=1):
        for table_no, table in enumerate(section.tables, start=1):
            table.name, table.label = f"{section_no}-{table_no}", f"Table {section_no}.{table_no}"
        for table in section.appendix:
            appendix.append(table)
            table.name = f"A-{len(appendix)}"
            table.label = f"Table A.{len(appendix)} ({section.title})"
    return appendix


def _plain(value) -> str:
    return value.striptags() if isinstance(value, Markup) else str(value)


def write_tables(out_dir: Path, tables: list[Table]) -> list[Path]:
    """reports/tables/table-<name>.csv for every table (stale ones of an earlier build removed first)."""
    directory = out_dir / "tables"
    for old in directory.glob("table-*.csv"):
        old.unlink()
    return [
        write_csv(
            directory / f"table-{table.name}.csv",
            [dict(zip(table.columns, (_plain(v) for v in row))) for row in table.rows],
            columns=table.columns,
        )
        for table in tables
    ]


def render_html(
    title: str, summary: Section | None, sections: list[Section], appendix: list[Table], foot: dict[str, Any]
) -> str:
    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(TEMPLATES), autoescape=jinja2.select_autoescape(["html", "j2"])
    )
    return env.get_template("report.html.j2").render(
        title=title, summary=summary, sections=sections, appendix=appendix, footer=foot
    )


def build(
    root: Path,
    stages: list[str],
    params: dict[str, Any],
    title: str,
    commit: str,
    dirty: bool,
    out_dir: Path | None = None,
    pdf: bool = True,
) -> dict[str, Any]:
    """Write index.html, report.pdf and tables/*.csv; return their paths, the sections' ids, the figures'
    SVGs and the claims' verdicts (what results/claims.json holds)."""
    from weasyprint import HTML

    out_dir = out_dir or root / "reports"
    tracked = load_tracked(root, stages)
    sections = [s for s in (build_section(tracked) for build_section in SECTIONS) if s is not None]
    if not sections:
        raise ValueError(f"no tracked results under {root / 'results'}: run the experiment stages first")
    summary = SUMMARY(tracked)
    appendix = number_tables(summary, sections)
    tables = (
        (summary.tables if summary else []) + [table for section in sections for table in section.tables] + appendix
    )
    csvs = write_tables(out_dir, tables)
    html = render_html(title, summary, sections, appendix, footer(root, tracked, params, commit, dirty))
    index = atomic_write_text(out_dir / "index.html", html)
    out = {
        "html": index,
        "sections": [section.id for section in sections],
        "tables": csvs,
        "headings": [f"{i}. {s.title}" for i, s in enumerate(sections, start=1)]
        + (["Appendix: full tables"] if appendix else [])
        + ["Reproducibility"],
        "table_heads": {f"{table.label}.": (table.caption, table.columns) for table in tables},
        "figures": {
            f"{section.id}-{i + 1}.svg": figure.svg for section in sections for i, figure in enumerate(section.figures)
        },
        "claims": claims_json(tracked.metrics),
    }
    if pdf:
        out["pdf"] = atomic_write_bytes(out_dir / "report.pdf", HTML(string=html, base_url=str(out_dir)).write_pdf())
    return out
