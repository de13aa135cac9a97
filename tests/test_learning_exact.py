"""Batched exact J and first-passage statistics against the single-policy exact solver."""

import numpy as np
import pytest
import torch

from pglab.learning.exact_batch import J_batch, first_passage, policies
from pglab.learning.sb_reinforce import short_corridor_value
from pglab.mdp import exact
from pglab.mdp.library import aliased_gridworld, garnet, short_corridor


@pytest.mark.parametrize(
    "mdp",
    [
        short_corridor(horizon=30),
        short_corridor(),
        aliased_gridworld(horizon=12),
        garnet(n_states=6, n_features=3, horizon=None),
        garnet(n_states=6, n_features=3),
    ],
)
def test_J_batch_matches_the_exact_solver(mdp):
    thetas = torch.randn(5, mdp.n_features, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    got = J_batch(mdp, thetas)
    want = [float(exact.J(mdp, th)) for th in thetas]
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-10)


def test_short_corridor_closed_form_at_the_optimum():
    p = 2 - np.sqrt(2)
    theta = torch.tensor([np.log(p), np.log(1 - p)], dtype=torch.float64)
    assert J_batch(short_corridor(), theta[None])[0] == pytest.approx(short_corridor_value(p), abs=1e-9)
    assert short_corridor_value(p) == pytest.approx(-11.657, abs=1e-3)


def test_first_passage_agrees_with_J_on_the_aliased_grid():
    # J = Pr[gold] - Pr[skull] (rewards +1 / -1 on entering them), both by first passage.
    mdp = aliased_gridworld(horizon=15)
    pi = policies(mdp, torch.randn(1, mdp.n_features, generator=torch.Generator().manual_seed(3), dtype=torch.float64))[
        0
    ]
    gold = first_passage(mdp, pi, [6])["success"]
    skull = first_passage(mdp, pi, [5, 7])["success"]
    rho0 = mdp.rho0.numpy()
    assert rho0 @ (gold - skull) == pytest.approx(J_batch(mdp, pi=pi[None])[0], abs=1e-12)
