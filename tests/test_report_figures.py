"""Every figure of the report, built from the committed metrics and series, labels every line it draws.

The figures are audited live (before they become SVG) through pglab.report.figures.AUDITS.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import pytest

from pglab.report import figures, palette


@pytest.fixture(scope="module")
def audited(committed_sections):
    """(builder name, figure problems, series per axes) for every figure the committed results give."""
    if not committed_sections["tracked"].metrics:
        pytest.skip("no committed metrics")
    return committed_sections["audited"]


@pytest.mark.slow  # builds every report section from the committed results (committed_sections)
def test_every_section_draws_figures(audited):
    names = {name for name, _, _ in audited}
    assert {"baseline_vs_none", "all_estimators", "learning_curves_section", "gait_section"} <= names


@pytest.mark.slow  # builds every report section from the committed results (committed_sections)
def test_no_multi_line_axes_without_labels(audited):
    bad = [(name, problem) for name, problems, _ in audited for problem in problems]
    assert not bad, bad


@pytest.mark.slow  # builds every report section from the committed results (committed_sections)
def test_no_panel_draws_more_than_max_lines(audited):
    crowded = [(name, counts) for name, _, counts in audited if counts and max(counts) > figures.MAX_LINES]
    assert not crowded, crowded


def test_the_audit_catches_an_unlabelled_pair_of_lines():
    fig, ax = plt.subplots()
    ax.plot([0, 1, 2], [0, 1, 2])
    ax.plot([0, 1, 2], [2, 1, 0])
    assert figures.unlabelled_axes(fig)
    plt.close(fig)
    fig, (left, right) = plt.subplots(1, 2)
    (first,) = left.plot([0, 1, 2], [0, 1, 2], label="reinforce")
    left.plot([0, 1, 2], [2, 1, 0], label="ac_q")
    left.axhline(1.0)  # a reference line is not a series
    right.plot([0, 1, 2], [1, 1, 2], label="reinforce")
    assert figures.unlabelled_axes(fig)
    left.legend(handles=[first])  # a legend that leaves out ac_q does not label it
    assert figures.unlabelled_axes(fig)
    right.legend(handles=left.get_lines()[:2])  # a legend anywhere in the figure labels that name everywhere
    assert figures.unlabelled_axes(fig) == []
    plt.close(fig)


def test_one_colour_per_estimator_and_distinct_within_a_family():
    for fam, names in palette.FAMILIES.items():
        colours = [palette.color(n) for n in names]
        assert len(set(colours)) == len(colours), fam
    assert palette.color("kohl_stone") == palette.color("fd_kohl_stone")
    assert palette.family("ac_td") == "critic" and palette.family("sl") == "other"
