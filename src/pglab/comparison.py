"""``pglab.compare``: the gradient study's cells for a notebook, as one pandas DataFrame.

Every (env, estimator, budget) row is one cell of stage ``gradient_study``
computed by the same function (:func:`pglab.studies.gradient.measure_cell`:
K estimates, bias / variance / MSE / cosine against the exact grad J with
bootstrap CIs, Hotelling's test; docs/DESIGN.md, *The gradient study*), with the
same seeds for the same labels, so an env given as a params entry under the
label the study uses gives the study's numbers.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import torch

from pglab.estimators.registry import EstimatorInfo, get
from pglab.estimators.tasks import Task, kind
from pglab.mdp import library
from pglab.studies import gradient as study

COLUMNS = (
    "env",
    "estimator",
    "budget",
    "grad_norm",
    "bias_norm",
    "bias_norm_lo",
    "bias_norm_hi",
    "variance",
    "variance_lo",
    "variance_hi",
    "mse",
    "mse_lo",
    "mse_hi",
    "rel_mse",
    "rel_mse_lo",
    "rel_mse_hi",
    "cosine",
    "cosine_lo",
    "cosine_hi",
    "p_value",
    "t2",
    "rank",
    "env_steps",
    "episodes",
    "mse_x_steps",
    "family",
    "claimed_unbiased",
    "origin",
)
"""The DataFrame's columns: one cell's row (``Cell.row``, ``bias`` named ``bias_norm``) and the estimator's facts."""


def _env_entry(label: str, entry: Any) -> tuple[Task, torch.Tensor]:
    """A task and its theta from: a library / plugin name, a params-like dict, a Task, or (Task, theta)."""
    if isinstance(entry, str):
        entry = {"mdp": entry}
    if isinstance(entry, Mapping):
        spec = dict(entry)
        spec.setdefault("mdp", label)
        kwargs = {k: v for k, v in spec.items() if k not in study.ENV_STUDY_KEYS}
        task = library.make(spec["mdp"], **kwargs)
        theta = spec.get("theta")
    elif isinstance(entry, tuple) and len(entry) == 2:
        task, theta = entry
    else:
        task, theta = entry, None
    try:
        kind(task)
    except TypeError:
        raise TypeError(
            f"envs[{label!r}]: expected an MDP name, a params-like dict, a TabularMDP / LQR or (task, theta), "
            f"got {type(task).__name__}"
        ) from None
    if getattr(task, "horizon", None) is None:
        raise ValueError(f"envs[{label!r}]: {task.name} has no horizon; sampling needs one (task.with_horizon(T))")
    if theta is None:
        theta = torch.zeros(task.n_features, dtype=torch.float64)
    elif not isinstance(theta, torch.Tensor):
        theta = study.theta_of(task, theta, label)
    theta = theta.detach().to(torch.float64)
    if theta.shape != (task.n_features,):
        raise ValueError(f"envs[{label!r}]: theta must have {task.n_features} entries, got {tuple(theta.shape)}")
    return task, theta


def _label(entry: Any) -> str:
    if isinstance(entry, str):
        return entry
    if isinstance(entry, Mapping):
        return str(entry.get("mdp", "env"))
    task = entry[0] if isinstance(entry, tuple) else entry
    return str(getattr(task, "name", type(task).__name__))


def _envs(envs: Any) -> dict[str, tuple[Task, torch.Tensor]]:
    """{label: (task, theta)} of one env, a list of envs, or a dict {label: env}."""
    single = isinstance(envs, str) or (isinstance(envs, Mapping) and "mdp" in envs) or _is_task_pair(envs)
    if single or not isinstance(envs, (Mapping, list, tuple)):
        items = [(_label(envs), envs)]
    elif isinstance(envs, Mapping):
        items = [(str(label), entry) for label, entry in envs.items()]
    else:
        items = [(_label(entry), entry) for entry in envs]
    out: dict[str, tuple[Task, torch.Tensor]] = {}
    for label, entry in items:
        if label in out:
            raise ValueError(f"envs: two envs are labelled {label!r}; pass a dict {{label: env}}")
        out[label] = _env_entry(label, entry)
    if not out:
        raise ValueError("envs: at least one env is needed")
    return out


def _is_task_pair(value: Any) -> bool:
    """(task, theta): a tuple of two whose first entry is a task, not an env name or spec."""
    return isinstance(value, tuple) and len(value) == 2 and hasattr(value[0], "n_features")


def _estimator(entry: str | Callable | EstimatorInfo) -> tuple[str, EstimatorInfo]:
    """(label, info) of a name, a decorated or plain function, or an EstimatorInfo."""
    if isinstance(entry, str):
        return entry, get(entry)
    if isinstance(entry, EstimatorInfo):
        return entry.name or entry.fn.__name__, entry
    info = getattr(entry, "pglab_estimator", None)
    if isinstance(info, EstimatorInfo):
        return info.name, info
    if callable(entry):
        parameters = list(inspect.signature(entry).parameters)
        if len(parameters) < 3:
            raise TypeError(f"estimators: {entry!r} must take (task, theta, episodes, repetitions, seed)")
        doc = (entry.__doc__ or "").strip().splitlines()
        name = getattr(entry, "__name__", repr(entry))
        return name, EstimatorInfo(
            entry, "other", False, doc[0] if doc else name, ("tabular", "lqr"), name=name, origin="function"
        )
    raise TypeError(f"estimators: expected a name, a function or an EstimatorInfo, got {type(entry).__name__}")


def compare(
    envs: Any,
    estimators: Iterable[str | Callable | EstimatorInfo],
    budgets: Iterable[int] = (16,),
    repetitions: int = 100,
    seed: int = 0,
    bootstrap: int = 1000,
    log_to_mlflow: bool = False,
    experiment: str = "compare",
    root: str | Path | None = None,
):
    """Bias, variance, MSE and cosine with 95% CIs of each estimator on each env at each budget.

    Args:
        envs: one env or several, each a name (``"garnet"``, ``"mypkg.mdps:chain"``), a
            params-like dict (``{"mdp": "short_corridor", "horizon": 50, "theta": [0, 0.5]}``),
            a TabularMDP / LQR (theta = 0) or a (task, theta) pair; a dict ``{label: env}``
            labels them (labels and the study's seeds go together).
        estimators: names (built-in, ``module:attr``, entry points), functions decorated with
            :func:`pglab.estimators.estimator`, plain functions ``(task, theta, episodes,
            repetitions, seed) -> Estimates`` (family "other", no unbiasedness claim) or
            EstimatorInfos.  An estimator that does not apply to an env (e.g. an
            actor-critic on the LQR) is skipped there, as in the study.
        budgets: episodes per estimate.
        repetitions: K independent estimates per cell (>= 2).
        seed: the cells' seeds derive from (seed, env label, estimator label, budget).
        bootstrap: resamples of every CI.
        log_to_mlflow: log a parent run and one child run per row (the gradient study's
            ``grad/*`` metric names) to the store ``MLFLOW_TRACKING_URI`` names, else
            ``<root>/mlflow.db``; the parent's run id is in ``df.attrs["mlflow_run_id"]``.
        experiment: the MLflow experiment.
        root: where the default store lives and whose git commit is tagged (default: the cwd).

    Returns:
        A pandas DataFrame with :data:`COLUMNS`, one row per cell in (env, estimator,
        budget) order; ``df.attrs["exact_grad"]`` maps env -> the exact grad J.
    """
    import pandas as pd

    if repetitions < 2:
        raise ValueError(f"repetitions must be >= 2 (a variance needs two estimates), got {repetitions}")
    budgets = sorted({int(b) for b in budgets})
    if not budgets or budgets[0] < 1:
        raise ValueError(f"budgets must be integers >= 1, got {budgets}")
    tasks = _envs(envs)
    named = [_estimator(est_name) for est_name in estimators]
    if not named:
        raise ValueError("estimators: at least one estimator is needed")
    rows, exact = [], {}
    for label, (task, theta) in tasks.items():
        for name, info in named:
            if not info.applies(task):
                continue
            for budget in budgets:
                cell = study.measure_cell(label, task, theta, name, info, budget, repetitions, bootstrap, seed)
                exact[label] = cell.grad.tolist()
                row = cell.row()
                row["bias_norm"], row["bias_norm_lo"], row["bias_norm_hi"] = (
                    row.pop("bias"),
                    row.pop("bias_lo"),
                    row.pop("bias_hi"),
                )
                row.update(family=info.family, claimed_unbiased=info.unbiased, origin=info.origin)
                rows.append(row)
    frame = pd.DataFrame(rows, columns=list(COLUMNS))
    frame.attrs["exact_grad"] = exact
    if log_to_mlflow:
        params = {
            "envs": list(tasks),
            "estimators": [n for n, _ in named],
            "budgets": budgets,
            "repetitions": repetitions,
            "bootstrap": bootstrap,
            "seed": seed,
        }
        frame.attrs["mlflow_run_id"] = log_comparison(frame, params, experiment, Path(root or Path.cwd()))
    return frame


NUMERIC = [
    column for column in COLUMNS if column not in ("env", "estimator", "budget", "family", "claimed_unbiased", "origin")
]


def log_comparison(df, params: dict[str, Any], experiment: str, root: Path) -> str:
    """A parent run with ``params`` and one child run per row with ``grad/<column>`` metrics; the parent's id."""
    from pglab.config.load import params_hash
    from pglab.tracking import StageTracker

    with StageTracker(root, experiment, "compare", params, params_hash(params), "api") as tracker:
        for row in df.to_dict("records"):
            tags = {k: row[k] for k in ("env", "estimator", "budget", "family", "origin")}
            run = tracker.child(f"{row['env']}/{row['estimator']}/N={row['budget']}", tags=tags)
            # NaN (a test on zero-variance estimates) would be dropped: -1 as the stage logs it
            run.log_metrics({f"grad/{k}": float(row[k]) if row[k] == row[k] else -1.0 for k in NUMERIC})
            tracker.end_child(run)
        return tracker.parent.run_id
