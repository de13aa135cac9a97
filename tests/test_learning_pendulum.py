"""§9.2 on InvertedPendulum-v5: batched episodes, masked returns, and a linear Gaussian policy that learns."""

import math

import numpy as np
import pytest
import torch

from pglab.config import ParamsError
from pglab.config.load import deep_merge, read_yaml
from pglab.config.params import validate_section
from pglab.learning import pendulum
from pglab.policies.gaussian import gaussian_actor


@pytest.fixture(scope="module")
def tiny():
    from pathlib import Path

    base = read_yaml(Path("params.yaml"))["learning"]
    return deep_merge(base, read_yaml(Path("experiments/profiles/tiny.yaml"))["learning"])["pendulum"]


def test_returns_to_go_stop_at_the_episode_end():
    r = torch.ones(2, 4, dtype=torch.float64)
    mask = torch.tensor([[True, True, False, False], [True, True, True, True]])
    G = pendulum._returns_to_go(r, mask, 0.5)
    assert torch.allclose(G[0], torch.tensor([1.5, 1.0, 0.0, 0.0], dtype=torch.float64))
    assert torch.allclose(G[1], torch.tensor([1.875, 1.75, 1.5, 1.0], dtype=torch.float64))


def test_batched_episodes_are_masked_after_their_end():
    env = pendulum.make_env(3, num_envs=4, horizon=50)
    actor = gaussian_actor(torch.zeros(1, 4), 0.5, action_spec=env.action_spec)
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        td, mask = pendulum._episodes(env, actor, 50)
    env.close()
    done = td["next", "done"].squeeze(-1)
    lengths = mask.sum(-1)
    # every episode is one prefix of the rollout ending in its first done (a fall or the 50-step limit)
    for i in range(4):
        L = int(lengths[i])
        assert mask[i, :L].all() and not mask[i, L:].any()
        assert bool(done[i, L - 1]) and not done[i, : L - 1].any()


def test_reinforce_baseline_learns_in_the_tiny_profile(tiny):
    # Direction, not a tuned number: the learned mean action balances longer than K = 0 by more than
    # the standard error of the difference of the two means over the scoring episodes.
    p = tiny
    run = pendulum.train(
        "reinforce_baseline",
        0,
        p["iterations"],
        p["episodes"],
        p["sigma"],
        p["lr"],
        p["gamma"],
        p["final_episodes"],
        p["max_env_steps"],
        p["horizon"],
    )
    actor = gaussian_actor(torch.zeros(1, 4), p["sigma"])
    initial = pendulum.evaluate(actor, 0 * 100_003 + 50_000, p["final_episodes"])
    f, i = np.array(run.final_returns), np.array(initial)
    se = math.sqrt(f.var(ddof=1) / len(f) + i.var(ddof=1) / len(i))
    assert f.mean() - i.mean() > se, (f, i)
    # the training curve rises too: last batch above the first
    assert run.returns[-1] > run.returns[0]
    assert run.env_steps[-1] >= p["max_env_steps"] and len(run.returns) == len(run.env_steps)


def test_same_seed_same_run():
    a, b = (pendulum.train("actor_critic", 5, 3, 4, 0.5, 0.1, 0.99, 2, horizon=30) for _ in range(2))
    assert a == b


def test_horizon_is_validated(tiny):
    section = read_yaml(__import__("pathlib").Path("params.yaml"))["learning"]
    section["pendulum"]["horizon"] = 2000
    with pytest.raises(ParamsError, match=r"learning\.pendulum\.horizon"):
        validate_section("learning", section)
