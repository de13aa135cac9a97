"""The report stage's CPU seconds per phase, its figures' text as glyph paths (before) against as SVG text (now).

    python benchmarks/report_cost.py [--root .] [--rounds 1]

Builds the report from a finished pipeline's files under ``--root`` (results/, plots/; nothing is
re-run, nothing under ``--root`` is written: the PDF goes to a temporary directory) the way the
``report`` stage does (:mod:`pglab.report.build`), once with matplotlib's ``svg.fonttype = "path"``
(every glyph a path: the old figures) and once with ``"none"`` (what :mod:`pglab.report.figures`
sets), each in a fresh interpreter, alternately, ``--rounds`` times; each setting's best round counts
(load from other processes hits both alike).

Printed: CPU seconds of the figures (the section builders, which draw them), the HTML and the PDF
(WeasyPrint), the PDF's page count, and the ratio path / none (> 1: the SVG text is cheaper).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

PHASES = r"""
import json, subprocess, sys, tempfile, time
from pathlib import Path
import matplotlib.pyplot as plt
from pglab.plan import STAGES
from pglab.report import build, figures  # figures sets the rcParams; the setting under test overrides them
from pglab.report.sections import SECTIONS, SUMMARY
from weasyprint import HTML

plt.rcParams["svg.fonttype"] = sys.argv[2]
root = Path(sys.argv[1])
clock = time.process_time()
tracked = build.load_tracked(root, [stage for stage in STAGES if stage != "report"])
sections = [section for section in (builder(tracked) for builder in SECTIONS) if section is not None]
summary = SUMMARY(tracked)
figures_s = time.process_time() - clock
clock = time.process_time()
appendix = build.number_tables(summary, sections)
html = build.render_html("pglab report", summary, sections, appendix, build.footer(root, tracked, {}, "bench", False))
html_s = time.process_time() - clock
clock = time.process_time()
with tempfile.TemporaryDirectory() as tmp:
    pdf = Path(tmp) / "report.pdf"
    pdf.write_bytes(HTML(string=html, base_url=tmp).write_pdf())
    pdf_s = time.process_time() - clock
    info = subprocess.run(["pdfinfo", str(pdf)], capture_output=True, text=True).stdout
pages = next((int(line.split()[1]) for line in info.splitlines() if line.startswith("Pages:")), None)
n_figures = sum(len(section.figures) for section in sections)
print(json.dumps({"figures": figures_s, "html": html_s, "pdf": pdf_s, "n_figures": n_figures, "pages": pages}))
"""
SETTINGS = {"path": "glyph paths (before)", "none": "SVG text (now)"}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", type=Path, default=Path("."), help="a finished pipeline's checkout")
    parser.add_argument("--rounds", type=int, default=1)
    args = parser.parse_args()
    best: dict[str, dict] = {}
    for _ in range(args.rounds):
        for fonttype in SETTINGS:
            run = subprocess.run(
                [sys.executable, "-c", PHASES, str(args.root.resolve()), fonttype],
                capture_output=True,
                text=True,
                check=True,
            )
            cost = json.loads(run.stdout.strip().splitlines()[-1])
            cost["total"] = cost["figures"] + cost["html"] + cost["pdf"]
            if fonttype not in best or cost["total"] < best[fonttype]["total"]:
                best[fonttype] = cost
    print(f"{'svg.fonttype':<24} {'figures':>8} {'html':>6} {'pdf':>6} {'total':>7}  (CPU s)  pages")
    for fonttype, label in SETTINGS.items():
        cost = best[fonttype]
        print(
            f"{label:<24} {cost['figures']:8.1f} {cost['html']:6.2f} {cost['pdf']:6.1f} {cost['total']:7.1f}"
            f"           {cost['pages']}  ({cost['n_figures']} figures)"
        )
    ratios = {phase: best["path"][phase] / best["none"][phase] for phase in ("figures", "pdf", "total")}
    print("path / none: " + ", ".join(f"{phase} {ratio:.2f}x" for phase, ratio in ratios.items()))


if __name__ == "__main__":
    main()
