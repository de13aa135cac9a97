"""The TorchRL env and policy agree with the exact solver (lecture §9.3)."""

import math

import torch
from torchrl.envs.utils import check_env_specs

from pglab.envs.tabular import TabularEnv
from pglab.estimators.sampling import collect_episodes, seeded
from pglab.mdp import J, aliased_gridworld, garnet, short_corridor
from pglab.policies.loglinear import loglinear_actor


def test_env_passes_check_env_specs_for_every_batch_shape():
    for mdp in (short_corridor(horizon=30), aliased_gridworld(), garnet(horizon=10)):
        for shape in ((), (5,), (3, 4)):
            check_env_specs(TabularEnv(mdp, shape, seed=0), seed=0)
        # Without the critics' features (what finite differences sample), and absorbing.
        check_env_specs(TabularEnv(mdp, (3,), seed=0, absorbing=True, state_features=False), seed=0)


def test_observations_are_encodings_so_aliased_states_look_alike():
    env = TabularEnv(aliased_gridworld(), (64,), seed=0)
    td = env.reset()
    obs, state = td["observation"], td["state"]
    c1, c3 = obs[state == 1], obs[state == 3]
    assert len(c1) and len(c3)
    assert torch.equal(c1[0], c3[0])


def _mc_return(mdp, theta, n, seed):
    with seeded(seed):
        actor = loglinear_actor(theta.float()[None].expand(1, -1))
        td = collect_episodes(mdp, actor, (1, n), seed)
    m = td["first_episode"].squeeze(-1)
    r = td["next", "reward"].squeeze(-1).double()
    disc = mdp.gamma ** td["step_count"].squeeze(-1).double()
    return (r * disc * m).sum(-1).flatten(), td


def test_monte_carlo_return_lies_in_its_own_99pct_ci_of_exact_J():
    cases = [
        (short_corridor(horizon=60), torch.tensor([0.2, -0.1])),
        (aliased_gridworld(horizon=15), 0.5 * torch.randn(16, generator=torch.Generator().manual_seed(0))),
        (garnet(horizon=20, gamma=0.9, seed=2), torch.randn(8, generator=torch.Generator().manual_seed(1))),
    ]
    z99 = 2.5758
    for mdp, theta in cases:
        theta = theta.double()
        G, _ = _mc_return(mdp, theta, 20000, seed=11)
        se = float(G.std()) / math.sqrt(len(G))
        assert abs(float(G.mean()) - float(J(mdp, theta))) < z99 * se, mdp.name


def test_each_env_contributes_exactly_one_complete_episode():
    """Trap 1 (cut episodes): the mask keeps each env's one episode, which always ends in the batch.

    The sampler's env holds a finished episode in its terminal state until T (absorbing), so
    the Collector never resets mid-batch: done only at T, absorbed steps masked, zero reward.
    """
    mdp = short_corridor(horizon=40)
    _, td = _mc_return(mdp, torch.tensor([0.0, 0.0], dtype=torch.float64), 500, seed=3)
    mask = td["first_episode"].squeeze(-1)
    done = td["next", "done"].squeeze(-1)
    T = mdp.horizon
    assert bool(done[..., -1].all()) and not bool(done[..., :-1].any())  # no reset inside the batch
    # the masked steps are a prefix, and the episode ends at its last one (goal reached or horizon)
    n = mask.sum(-1)
    assert torch.equal(mask, torch.arange(T) < n[..., None])
    last = (n - 1)[..., None]
    ended = mdp.terminal[td["next", "state"].gather(-1, last)] | (n[..., None] == T)
    assert bool(ended.all())
    # the absorbed steps earn nothing, and some episodes really ended early
    assert bool((td["next", "reward"].squeeze(-1)[~mask] == 0).all())
    assert bool((~mask).any())


def test_collect_episodes_refuses_to_discard_what_the_env_step_reads():
    """Dropping a key the env's step reads would fail deep inside the Collector: refused up front, by name."""
    import pytest

    from pglab.estimators import tasks
    from pglab.mdp import library

    lqr = library.make("lqr", horizon=3)
    actor = tasks.make_actor(lqr, torch.zeros(1, lqr.n_features))
    with pytest.raises(ValueError, match="observation"):
        collect_episodes(lqr, actor, (1, 2), seed=0, discard=("observation",))
    mdp = short_corridor(horizon=5)
    with pytest.raises(ValueError, match="state"):
        collect_episodes(mdp, loglinear_actor(torch.zeros(1, mdp.n_features)), (1, 2), seed=0, discard=("state",))
