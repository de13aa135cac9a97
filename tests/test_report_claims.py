"""The verdict rule of the claims table, the claims' paths into the metrics, and metrics/claims/."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from pglab.report.claims import (
    CLAIMS,
    DIRECTION_ONLY,
    NOT_MEASURED,
    NOT_REPRODUCED,
    REPRODUCED,
    Claim,
    claims_json,
    evaluate,
    lookup,
    verdict,
)

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize(
    "value,lo,hi,null,direction,check,expected",
    [
        (2.4, 1.8, 3.3, 1.0, ">", None, REPRODUCED),  # CI above the null
        (0.5, 0.2, 0.8, 1.0, "<", None, REPRODUCED),  # CI below the null for a '<' claim
        (1.05, 0.94, 1.17, 1.0, ">", None, DIRECTION_ONLY),  # point above, CI crosses
        (1.2, 1.0, 1.4, 1.0, ">", None, DIRECTION_ONLY),  # CI touching the null is not clear of it
        (0.99, 0.86, 1.14, 1.0, ">", None, NOT_REPRODUCED),  # point below, CI crosses
        (0.5, 0.4, 0.6, 1.0, ">", None, NOT_REPRODUCED),  # CI on the wrong side
        (1.0, 0.9, 1.1, 1.0, ">", None, NOT_REPRODUCED),  # point on the null
        (None, None, None, 1.0, ">", None, NOT_MEASURED),  # metric missing
        (1.0, None, None, None, ">", None, NOT_MEASURED),  # null missing
        (math.nan, None, None, 1.0, ">", None, NOT_MEASURED),  # NaN estimate
        (5e-15, None, None, 1e-8, "<", None, REPRODUCED),  # exact number: its own interval
        (3e-5, None, None, 1e-8, "<", None, NOT_REPRODUCED),
        (-12.8, -14.0, -11.5, -48.6, ">", (-11.657, 1.0), REPRODUCED),  # anchor inside the CI
        (-14.2, -14.8, -13.5, -48.6, ">", (-11.657, 1.0), DIRECTION_ONLY),  # CI clear of the null, misses the anchor
        (0.86, 0.85, 0.87, 0.0, ">", (1.0, 0.1), DIRECTION_ONLY),
        (0.95, 0.91, 0.99, 0.0, ">", (1.0, 0.1), REPRODUCED),
    ],
)
def test_verdict_rule(value, lo, hi, null, direction, check, expected):
    assert verdict(value, lo, hi, null, direction, check) == expected


def test_verdict_rejects_an_unknown_direction():
    with pytest.raises(ValueError, match="direction"):
        verdict(1.0, 0.5, 1.5, 0.0, ">=")


def test_lookup_wildcards_keep_the_least_favourable_entry():
    metrics = {
        "s": {
            "h": {"a": {"value": 3.0}, "b": {"value": 1.5}, "c": {"value": 0.1}},
            "d": {"2": {"x": 1}, "16": {"x": 9}, "4": {"x": 3}},
        }
    }
    assert lookup(metrics, ("s", "h", "*"), ">") == ({"value": 0.1}, "c")
    assert lookup(metrics, ("s", "h", "*"), ">", exclude=("c",)) == ({"value": 1.5}, "b")
    assert lookup(metrics, ("s", "h", "*"), "<") == ({"value": 3.0}, "a")
    assert lookup(metrics, ("s", "d", "@max", "x"))[0] == 9
    assert lookup(metrics, ("s", "d", "@min", "x"))[0] == 1
    assert lookup(metrics, ("s", "missing", "x")) == (None, None)
    assert lookup({}, ("s", "h", "*")) == (None, None)


def test_a_claim_whose_stage_has_not_run_is_not_measured():
    for claim in CLAIMS:
        assert evaluate(claim, {})["verdict"] == NOT_MEASURED, claim.key


def test_null_from_competitors_takes_the_strongest():
    claim = Claim("k", "t", "sec", ("s", "a"), [("s", "b"), ("s", "c")], ">", "anchor", "null")
    metrics = {"s": {"a": {"value": 5.0, "lo": 4.0, "hi": 6.0}, "b": 3.0, "c": 4.5}}
    result = evaluate(claim, metrics)
    assert result["null"] == 4.5 and result["verdict"] == DIRECTION_ONLY


def test_claim_keys_are_unique_and_have_no_spaces():
    keys = [c.key for c in CLAIMS]
    assert len(set(keys)) == len(keys)
    assert all(" " not in k and k == k.lower() for k in keys)
    assert all(c.direction in (">", "<") for c in CLAIMS)


def test_every_claim_is_measured_on_the_committed_metrics():
    """Every path of every claim resolves in the committed default-profile metrics (no silent 'not measured')."""
    metrics = {p.stem: json.loads(p.read_text()) for p in (ROOT / "results").glob("*.json") if p.stem != "claims"}
    if len(metrics) < 9:
        pytest.skip("the committed results of every stage are needed")
    out = claims_json(metrics)
    # "not measured" with a reason (n too small, a failed fit) is a measured outcome; without one a path is missing
    missing = [k for k, r in out["claims"].items() if r["verdict"] == NOT_MEASURED and not r["reason"]]
    assert not missing, missing
    assert sum(out["verdicts"].values()) == len(CLAIMS)
    assert set(out["verdicts"]) == {"reproduced", "in_direction_only", "not_reproduced", "not_measured"}
    # the verdict follows from the committed numbers by the rule written out here (null 1, direction '>'):
    # not a golden copy of the committed run's verdict, which a rerun may change
    ratio = metrics["gradient_study"]["headline"]["baseline_variance_ratio"]["short_corridor"]
    expected = REPRODUCED if ratio["lo"] > 1 else DIRECTION_ONLY if ratio["value"] > 1 else NOT_REPRODUCED
    corridor = out["claims"]["baseline_cuts_variance_short_corridor"]
    assert corridor["verdict"] == expected and (corridor["value"], corridor["lo"]) == (ratio["value"], ratio["lo"])
    assert corridor["verdict_rank"] == {REPRODUCED: 3, DIRECTION_ONLY: 2, NOT_REPRODUCED: 1}[expected]
    json.dumps(out)  # plain JSON


@pytest.mark.slow  # builds every report section from the committed results (committed_sections)
def test_every_claim_links_to_a_section_of_the_report(committed_sections):
    if len(committed_sections["tracked"].metrics) < 9:
        pytest.skip("the committed metrics of every stage are needed")
    ids = {section.id for _, section in committed_sections["sections"] if section is not None}
    assert {c.section for c in CLAIMS} <= ids
