"""The Gaussian policy and the LQR env agree with the exact LQR solution."""

import math

import torch
from torchrl.envs.utils import ExplorationType, check_env_specs, set_exploration_type

from pglab.envs.lqr import LQREnv
from pglab.estimators.sampling import seeded
from pglab.mdp.lqr import J, random_lqr
from pglab.policies.gaussian import gaussian_actor


def test_lqr_env_passes_check_env_specs():
    for shape in ((), (4,), (2, 3)):
        check_env_specs(LQREnv(random_lqr(seed=0, horizon=5), shape, seed=0), seed=0)
    check_env_specs(LQREnv(random_lqr(seed=0, horizon=5), (3,), seed=0, state_features=False), seed=0)


def test_score_of_the_gaussian_policy_is_the_lecture_formula():
    """grad_K log pi(u|x) = -(u - mu) x^T / sigma^2 with mu = -K x (§9.3), against autograd of TorchRL's log_prob."""
    sigma = 0.7
    K = torch.randn(2, 3, dtype=torch.float64)
    actor = gaussian_actor(K, sigma)
    x = torch.randn(3, dtype=torch.float64)
    u = torch.randn(2, dtype=torch.float64)
    from tensordict import TensorDict

    td = TensorDict({"observation": x, "action": u}, batch_size=[])
    logp = actor.get_dist(td).log_prob(u)
    (g,) = torch.autograd.grad(logp, actor.module[0].module.K)
    mu = -K @ x
    assert torch.allclose(g, -torch.outer(u - mu, x) / sigma**2, atol=1e-10)


def test_monte_carlo_return_lies_in_its_own_99pct_ci_of_exact_J():
    lqr = random_lqr(n=3, m=2, seed=1, sigma=0.4, gamma=0.95, horizon=15)
    K = 0.1 * torch.randn(2, 3, generator=torch.Generator().manual_seed(2), dtype=torch.float64)
    env = LQREnv(lqr, (20000,), seed=3)
    # env.rollout plays a ProbabilisticActor's mode unless told to sample (the Collector samples by default).
    with seeded(4), torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        td = env.rollout(lqr.horizon, gaussian_actor(K.float(), lqr.sigma), break_when_any_done=False)
    disc = lqr.gamma ** torch.arange(lqr.horizon, dtype=torch.float64)
    G = (td["next", "reward"].squeeze(-1).double() * disc).sum(-1)
    se = float(G.std()) / math.sqrt(len(G))
    assert abs(float(G.mean()) - float(J(lqr, K))) < 2.5758 * se
