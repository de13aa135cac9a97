"""Plan before you pay: a pipeline's units and its wall time on N workers, from measured unit costs.

For each stage, the units its params make (``work(params)`` of the stage's
library module, no unit built or run) times the measured cost of a unit of
each kind (worker seconds per unit, from the ``run.units`` block of the
stage's last tracked run in results/<stage>.json), scaled to the target
profile by the kind's declared size where the stage declares one.  On N
workers one wave of units takes at least max(total work / N, its costliest
unit); waves run one after another (go_rl's iterations), and so does what the
driver does itself (training a network, the reduce): that serial part is the
floor no number of workers removes.  docs/DESIGN.md, "Units of work".
"""

from __future__ import annotations

import importlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pglab.tracking.dvc_outputs import results_path
from pglab.units import StageWork

STAGES = (
    "gradient_study",
    "learning",
    "gait",
    "go_expert_data",
    "go_rollout",
    "go_sl",
    "go_rl",
    "go_value",
    "go_eval",
    "deep_gradients",
    "report",
)
WORK = {
    "gradient_study": "pglab.studies.gradient:work",
    "learning": "pglab.learning.plan:work",
    "gait": "pglab.gait.plan:work",
    "go_expert_data": "pglab.go.training.expert_games:work",
    "go_rl": "pglab.go.training.rl_units:work",
    "go_value": "pglab.go.training.value_units:work",
    "go_eval": "pglab.go.play.tournament:work",
    "deep_gradients": "pglab.deep.plan:work",
}
"""The stages cut into units, and where each one says how many its params make."""


def _go_sl_size(params: dict) -> float:
    """p_sigma's training work: epochs x expert games x multiply-adds per position (filters^2 x layers x points)."""
    policy = params["go_sl"]["sl"]
    expert = params["go_expert_data"]
    return float(
        policy["epochs"] * expert["n_games"] * policy["filters"] ** 2 * policy["layers"] * expert["board_size"] ** 2
    )


TIME_CAP = {"go_sl": (lambda params: float(params["go_sl"]["sl"]["max_seconds"]), _go_sl_size)}
"""Driver-only stages whose params cap their time, with their work's size: the measured time scaled by the
size to the planned profile, never above the cap (p_sigma stops at ``go_sl.sl.max_seconds``)."""


def _work_fn(stage: str):
    module, _, name = WORK[stage].partition(":")
    return getattr(importlib.import_module(module), name)


@dataclass
class StagePlan:
    stage: str
    work: StageWork | None  # None: the stage runs in its driver alone (training, the report)
    cost_by_kind: dict[str, float] = field(default_factory=dict)  # worker seconds per unit, target profile
    serial_seconds: float = 0.0  # what the driver does itself
    measured: str = "not measured"  # where the costs come from

    @property
    def units(self) -> int:
        return sum(self.work.units_by_kind.values()) if self.work else 0

    def seconds(self, workers: int) -> float | None:
        """Estimated wall time on ``workers`` workers (None if a unit kind has no measured cost)."""
        if self.work is None:
            return self.serial_seconds if self.measured != "not measured" else None
        waves = max(1, self.work.waves)
        total, longest, serial = 0.0, 0.0, 0.0
        for kind, count in self.work.units_by_kind.items():
            if kind not in self.cost_by_kind:
                return None
            cost = self.cost_by_kind[kind]
            if kind in self.work.serial_kinds:
                serial += count * cost
            else:
                total += count * cost
                longest = max(longest, cost)
        per_wave = max(total / waves / workers, longest) if total else 0.0
        return self.serial_seconds + serial + waves * per_wave


def _measured_run(root: Path, stage: str) -> dict[str, Any] | None:
    path = results_path(root, stage)
    if not path.is_file():
        return None
    try:
        run = json.loads(path.read_text()).get("run")
    except (OSError, ValueError, AttributeError):  # unreadable, not JSON, or not a JSON object
        return None
    return run if isinstance(run, dict) else None


def plan_stage(stage: str, params: dict, root: Path, params_file: Path) -> StagePlan:
    """One stage's units under ``params`` and their costs from its last tracked run."""
    from pglab.config import load_params

    work = _work_fn(stage)(params) if stage in WORK else None
    out = StagePlan(stage, work)
    run = _measured_run(root, stage)
    if not run:
        return out
    wall = float(run.get("wall_time_s") or 0.0)
    units = run.get("units") or {}
    seconds, counts = units.get("seconds_by_kind") or {}, units.get("computed_by_kind") or {}
    workers = max(1, int(run.get("workers") or 1))
    measured_profile = run.get("profile", "default")
    out.measured = f"last run ({measured_profile} profile)"
    # the driver's own part: the stage's wall time less its units' share of it
    out.serial_seconds = max(0.0, wall - sum(seconds.values()) / workers)
    if stage in TIME_CAP:
        cap, size = TIME_CAP[stage]
        scale = 1.0
        if measured_profile != params["profile"]:
            scale = size(params) / size(load_params(params_file, profile=measured_profile))
        out.serial_seconds = min(out.serial_seconds * scale, cap(params))
    if work is None:
        return out
    sizes_then: dict[str, float] = {}
    if work.size_by_kind and measured_profile != params["profile"]:
        sizes_then = _work_fn(stage)(load_params(params_file, profile=measured_profile)).size_by_kind
    for kind, count in counts.items():
        if count:
            cost = seconds[kind] / count
            if kind in work.size_by_kind and sizes_then.get(kind):
                cost *= work.size_by_kind[kind] / sizes_then[kind]
            out.cost_by_kind[kind] = cost
    return out


def plan(params_file: str | Path, profile: str | None, root: Path) -> list[StagePlan]:
    from pglab.config import load_params

    params_file = Path(params_file)
    params = load_params(params_file, profile=profile)
    return [plan_stage(stage, params, root, params_file) for stage in STAGES]


def _duration(seconds: float | None) -> str:
    if seconds is None:
        return "?"
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 90 * 60:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"


def format_plan(plans: list[StagePlan], workers: list[int], profile: str) -> str:
    """A table a terminal can hold: one row per stage, one column per worker count, the total last."""
    head = f"{'stage':15s} {'units':>7s} {'waves':>5s}  {'s/unit (kind)':34s}" + "".join(
        f"{f'{n} workers':>12s}" for n in workers
    )
    lines = [f"pglab plan: profile {profile}", head, "-" * len(head)]
    totals = [0.0 for _ in workers]
    unknown = [False for _ in workers]
    for stage_plan in plans:
        costs = ", ".join(f"{cost:.3g} {key}" for key, cost in stage_plan.cost_by_kind.items()) or (
            "driver only" if stage_plan.work is None else "not measured"
        )
        cells = []
        for i, n in enumerate(workers):
            s = stage_plan.seconds(n)
            if s is None:
                unknown[i] = True
            else:
                totals[i] += s
            cells.append(f"{_duration(s):>12s}")
        waves = stage_plan.work.waves if stage_plan.work else 1
        lines.append(f"{stage_plan.stage:15s} {stage_plan.units:7d} {waves:5d}  {costs[:34]:34s}" + "".join(cells))
    lines.append("-" * len(head))
    lines.append(
        f"{'total':15s} {'':7s} {'':5s}  {'':34s}"
        + "".join(f"{('≥ ' if unknown[i] else '') + _duration(t):>12s}" for i, t in enumerate(totals))
    )
    lines.append(
        "Costs: worker seconds per unit from each stage's last tracked run (results/<stage>.json), scaled "
        "to the profile by unit size where a stage declares it; '?' = not measured yet (run the stage once)."
    )
    return "\n".join(lines)
