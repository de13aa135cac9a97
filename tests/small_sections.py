"""Smaller stage sections for the tests that need a stage's runs and files, not its numbers.

The tiny profile sizes every stage for the report; the tests of tracking and of DVC's queue check that each
run, tag, metric and artifact a stage makes arrives whole, which any size shows.  :func:`use_sections` writes
such a section into a copy's params.yaml and, the same, into its tiny profile (which deep-merges over
params.yaml, and which dvc.yaml reads the section from): the merge is that section.  It commits them, so the
copy stays a clean checkout on the tiny profile.
Counts the tests compare are read from the stage's own metrics, never from these sizes.
"""

from __future__ import annotations

from pathlib import Path

import yaml
from repo_copy import run

GRADIENT_STUDY = {
    # one MDP, two estimators, one budget: two cells; one exact-variance unit (exact/short_corridor) and a GAE
    # sweep of two lambdas: every kind of child run the stage makes (cell, sweep lambda, exact unit)
    "envs": {"short_corridor": {"mdp": "short_corridor", "horizon": 50, "theta": [0.0, 0.5]}},
    "estimators": ["reinforce", "reinforce_baseline"],
    "budgets": [4],
    "repetitions": 10,
    "bootstrap": 100,
    "gae": {"lam": 0.95, "lambdas": [0.0, 1.0], "envs": ["short_corridor"], "budgets": [4]},
}
"""gradient_study: every kind of child run once or twice."""

GAIT = {
    # two searches (the killed-server test stops the stage between them), two iterations of 4 policies each
    "methods": ["kohl_stone"],
    "seeds": 3,
    "evaluations": 40,
    "threads": 0,
    "search": {
        "eta": 2.0,
        "n_policies": 4,
        "repeats": 1,
        "epsilon_scale": 1.0,
        "monitor_repeats": 0,
        "final_repeats": 4,
    },
    "evaluation": {"duration": 1.0, "settle": 0.4, "ramp": 0.2, "timestep": 0.004},
    "filmstrip": {"frames": 2, "width": 64, "height": 48},
}
"""gait: two searches of two iterations (a curve of two points each), one learned gait per search."""


def use_sections(repo: Path, env: dict, sections: dict[str, dict]) -> None:
    """Replace each stage's section (params.yaml's and the tiny profile's) by ``sections``'s; commit."""
    params_file = repo / "params.yaml"
    profile_file = repo / "experiments" / "profiles" / "tiny.yaml"
    params = yaml.safe_load(params_file.read_text())
    profile = yaml.safe_load(profile_file.read_text())
    for stage, section in sections.items():
        assert stage in params, stage  # a stage's section, never a new key
        params[stage] = section
        profile[stage] = section  # deep_merge(section, section) == section
    params_file.write_text(yaml.safe_dump(params, sort_keys=False))
    profile_file.write_text(yaml.safe_dump(profile, sort_keys=False))
    run(["git", "-c", "user.email=t@t", "-c", "user.name=t", "commit", "-qam", "smaller sections"], repo, env)
