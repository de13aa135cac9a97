"""The printed report's layout, checked on the real PDF built from the committed metrics.

- Every table's caption starts on the page where its header row is printed (the caption is the first
  row of the table's header, so WeasyPrint repeats it with the header and can never strand it).
- No page is left nearly empty except the last page of a section (or of the document).  "Nearly empty"
  is measured by ink, not text: a page full of figures has few text lines of its own.  A page is nearly
  empty when its lowest inked row (above the page footer) lies in the top quarter of the page.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml
from PIL import Image

from pglab.plan import STAGES as PLAN_STAGES
from pglab.report.build import build

ROOT = Path(__file__).resolve().parents[1]
STAGES = [stage for stage in PLAN_STAGES if stage != "report"]  # every experiment stage (the claims link to each)
FOOTER = 0.08  # bottom fraction of the page holding the page-number footer
NEARLY_EMPTY = 0.25

pytestmark = [
    pytest.mark.slow,
    pytest.mark.poppler,  # pdftotext and pdftoppm: make setup installs them, so missing they fail the tests
]


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    if len(list((ROOT / "results").glob("*.json"))) < len(STAGES):
        pytest.skip("the committed results of every stage are needed")
    out_dir = tmp_path_factory.mktemp("report")
    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    out = build(ROOT, STAGES, params=params, title="pglab report", commit="test", dirty=False, out_dir=out_dir)
    pdf = out["pdf"]
    n_pages = int(
        re.search(
            r"Pages:\s+(\d+)", subprocess.run(["pdfinfo", str(pdf)], capture_output=True, text=True, check=True).stdout
        ).group(1)
    )
    pages = [
        " ".join(
            subprocess.run(
                ["pdftotext", "-f", str(i), "-l", str(i), str(pdf), "-"], capture_output=True, text=True, check=True
            ).stdout.split()
        )
        for i in range(1, n_pages + 1)
    ]
    return out, pages


def _page_of(pages: list[str], text: str) -> int | None:
    return next((i for i, page in enumerate(pages) if text in page), None)


def test_the_claims_table_is_on_the_first_page(report):
    _, pages = report
    assert "Claims." in pages[0] and "verdict" in pages[0]


def test_each_table_caption_starts_on_the_page_of_its_header(report):
    out, pages = report
    assert len(out["table_heads"]) > 20
    for label, (caption, columns) in out["table_heads"].items():
        start = " ".join(f"{label} {caption}".split())[:60]
        page = _page_of(pages, start)
        assert page is not None, f"caption of {label} not found: {start!r}"
        after = pages[page][pages[page].index(start) + len(start) :]
        for column in columns:
            first_word = column.split()[0]
            assert first_word in after, f"{label}: header '{column}' not on page {page + 1} after its caption"


def _ink_extent(png: Path) -> float:
    """The lowest non-white row above the footer, as a fraction of the page height."""
    gray = np.asarray(Image.open(png).convert("L"))
    body = gray[: int(gray.shape[0] * (1 - FOOTER))]
    inked = np.flatnonzero((body < 200).any(axis=1))
    return (inked[-1] + 1) / gray.shape[0] if inked.size else 0.0


def test_no_nearly_empty_page_mid_section(report, tmp_path):
    out, pages = report
    subprocess.run(["pdftoppm", "-r", "20", "-gray", "-png", str(out["pdf"]), str(tmp_path / "p")], check=True)
    pngs = sorted(tmp_path.glob("p-*.png"))
    assert len(pngs) == len(pages)
    starts_section = [any(h in page for h in out["headings"]) for page in pages]
    for i, png in enumerate(pngs[:-1]):
        if starts_section[i + 1]:
            continue  # the last page of a section may end anywhere
        extent = _ink_extent(png)
        assert extent >= NEARLY_EMPTY, f"page {i + 1} is nearly empty mid-section (ink down to {extent:.0%})"
