"""The report section "GAE's λ: bias against variance" renders from a results document and its series."""

from __future__ import annotations

import pandas as pd

from pglab.report import figures
from pglab.report.base import Tracked
from pglab.report.claims import evaluate_all
from pglab.report.gae_section import gae_section
from pglab.studies.gradient_reduce import GAE_COLUMNS


def _tracked(best: dict) -> Tracked:
    rows = []
    for env, scale in (("garnet_d8", 1.0), ("frozen_lake_8x8", 1e-4)):
        for lam in (0.0, 0.5, 0.9, 0.95, 0.99, 1.0):
            row = {"env": env, "budget": 16, "lambda": lam}
            values = {"bias": (1 - lam) * scale, "variance": (1 + lam) * scale, "mse": (1 + lam) * scale * 1.1}
            values["bias2"] = values["bias"] ** 2
            values["rel_mse"] = values["mse"]
            for name, v in values.items():
                row.update({name: v, f"{name}_lo": 0.8 * v, f"{name}_hi": 1.2 * v})
            rows.append(row)
    series = pd.DataFrame(rows)[GAE_COLUMNS]
    metrics = {
        "headline": {"gae_best_lambda": best, "repetitions": 200},
        "results": {"gae": {"schulman_range": [0.9, 0.99], "rows": rows}},
    }
    return Tracked(metrics={"gradient_study": metrics}, series={"gradient_study": {"gae_lambda": series}})


BEST = {
    "garnet_d8": {"value": 0.5, "lo": 0.0, "hi": 0.9, "budget": 16, "mse": 1.1, "mse_at_1": 2.2},
    "frozen_lake_8x8": {"value": 0.95, "lo": 0.9, "hi": 0.99, "budget": 16, "mse": 1e-4, "mse_at_1": 2e-4},
}


def test_the_section_has_a_figure_per_env_and_the_best_lambda_beside_schulmans_range():
    labels = []
    figures.AUDITS.append(lambda fig: labels.append({t.get_text() for t in fig.axes[-1].get_legend().get_texts()}))
    try:
        section = gae_section(_tracked(BEST))
    finally:
        figures.AUDITS.pop()
    assert section.id == "gae-lambda" and section.title == "GAE's λ: bias against variance"
    assert labels == [{"bias²", "variance", "MSE"}]
    assert section.figures[0].svg.startswith("<svg")
    assert "garnet_d8: λ* = 0.5 [0, 0.9]" in section.figures[0].caption
    table = section.tables[0]
    assert [r[0] for r in table.rows] == ["garnet_d8", "frozen_lake_8x8"]
    assert [r[-1] for r in table.rows] == ["CI overlaps", "inside"]
    assert all(r[5] == "[0.9, 0.99]" for r in table.rows)


def test_no_section_without_a_sweep_and_the_claims_verdicts_follow_the_ci():
    assert gae_section(Tracked(metrics={}, series={})) is None
    assert gae_section(_tracked({})) is None
    t = _tracked(BEST)
    verdicts = {k: r["verdict"] for k, r in evaluate_all(t.metrics).items() if k.startswith("gae_best_lambda")}
    # garnet: CI [0, 0.9] below 1 and touching [0.9, 0.99]; frozen lake: inside
    assert verdicts == {"gae_best_lambda_garnet_d8": "reproduced", "gae_best_lambda_frozen_lake_8x8": "reproduced"}
    del t.metrics["gradient_study"]["headline"]["gae_best_lambda"]["frozen_lake_8x8"]
    assert evaluate_all(t.metrics)["gae_best_lambda_frozen_lake_8x8"]["verdict"] == "not measured"
    t.metrics["gradient_study"]["headline"]["gae_best_lambda"]["garnet_d8"].update(value=1.0, lo=0.9, hi=1.0)
    assert evaluate_all(t.metrics)["gae_best_lambda_garnet_d8"]["verdict"] == "not reproduced"
