"""§9.1 on the aliased grid world: enumeration, its cross-check with the exact solver, softmax beats it."""

import json

import numpy as np
import pytest

from pglab.learning import aliased
from pglab.learning.exact_batch import J_batch
from pglab.learning.stats import mean_ci
from pglab.learning.units import aliased_unit
from pglab.mdp import exact
from pglab.mdp.library import aliased_gridworld

TINY = {
    "horizon": 20,
    "runs": 10,
    "softmax": {"alpha": 0.0625, "alpha_w": 0.0625, "episodes": 400},
    "q_learning": {"alpha": 0.1, "epsilon": 0.1, "episodes": 300},
}


def test_best_deterministic_policy_by_enumeration_is_cross_checked_by_the_exact_solver():
    mdp = aliased_gridworld(horizon=20)
    det = aliased.enumerate_deterministic(mdp, [6])
    assert det.n_policies == 4**4  # 4 observation classes on the top row, 4 actions
    # Hand count: it must go E from c0, W from c4, S from c2; the aliased c1/c3 then share one action,
    # which succeeds from one side only: 3 of 5 starts.
    assert det.success_rates.max() == pytest.approx(0.6)
    assert pytest.approx(float(exact.J(mdp, aliased.realize(mdp, det.actions))), abs=1e-12) == det.J
    # Every map, not only the best: the enumeration's J equals the exact solver's at a realising theta.
    classes = aliased.live_classes(mdp)
    for choice in [(0, 1, 2, 3), (2, 1, 3, 1), (1, 2, 2, 3), (3, 3, 0, 1)]:
        acts = dict(zip(classes, choice))
        probs = np.full((int(max(classes)) + 1, 4), 0.25)
        for c, a in acts.items():
            probs[c] = np.eye(4)[a]
        J_enum = J_batch(mdp, pi=aliased.class_policy(mdp, probs)[None])[0]
        assert J_enum == pytest.approx(float(exact.J(mdp, aliased.realize(mdp, acts))), abs=1e-12)


def test_learned_softmax_beats_the_best_deterministic_policy():
    res = aliased_unit(TINY, seed=0)
    det = res["best_deterministic"]["success_rate"]
    soft = res["softmax"]["success_rate"]
    assert soft["lo"] > det, (soft, det)  # the whole 95% interval over seeds is above it
    # and the learned policy is stochastic in the aliased cells (c1, c3): both E and W have mass
    probs = np.array(res["softmax"]["probs_mean"])
    assert probs[1, 1] > 0.1 and probs[1, 3] > 0.1 and probs[3, 1] > 0.1 and probs[3, 3] > 0.1


def test_q_learning_greedy_policy_is_no_better_than_the_best_deterministic_one():
    res = aliased_unit(TINY, seed=1)
    greedy = res["q_learning_greedy"]["success_rate"]
    assert greedy["hi"] <= res["best_deterministic"]["success_rate"] + 1e-12


@pytest.mark.slow  # two learning runs
def test_same_seed_same_results():
    # compared as JSON: NaN (no success from a cell, hence no mean steps) equals itself there
    assert json.dumps(aliased_unit(TINY, seed=2)) == json.dumps(aliased_unit(TINY, seed=2))


def test_mean_ci_brackets_the_mean():
    iv = mean_ci(np.arange(10.0))
    assert iv["lo"] < iv["value"] == 4.5 < iv["hi"]
