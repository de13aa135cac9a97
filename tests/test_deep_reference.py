"""The reference machinery against the truth: the exact LQR gradient, and a common-random-numbers central
finite difference of J on InvertedPendulum-v5; PPO's estimator against ClipPPOLoss; a broken estimator fails."""

from dataclasses import dataclass

import numpy as np
import pytest
import torch
from scipy import stats
from torch import nn

from pglab.deep import measures
from pglab.deep.agent import make_agent
from pglab.deep.gradients import chunk_gradients
from pglab.deep.sampler import Episodes, fixed_episode_returns, sample_episodes
from pglab.deep.simulator import BatchSimulator
from pglab.deep.tasks import get_task
from pglab.deep.train import PPOConfig, make_loss
from pglab.mdp.library import lqr

Z = 4.0
"""|z| <= 4 per coordinate: false-failure rate 6e-5 per coordinate under the normal approximation."""


class LinearGaussian(nn.Module):
    """The LQR's policy u ~ N(-K x, sigma^2 I) in the deep agent's (loc, scale) interface; theta = vec K."""

    def __init__(self, gain: torch.Tensor, sigma: float):
        super().__init__()
        self.gain = nn.Parameter(gain.float().clone())
        self.sigma = sigma

    def forward(self, observation):
        loc = -observation @ self.gain.T
        return loc, torch.full_like(loc, self.sigma)


@dataclass
class LinearAgent:
    head: LinearGaussian

    def norm(self, observation):
        return observation

    def value(self, observation):  # no critic: the reference's baseline is its own held-out regression
        return torch.zeros(observation.shape[0], 1)

    def theta(self):
        return [self.head.gain]


def lqr_episodes(task, agent: LinearAgent, episodes: int, rng: np.random.Generator) -> Episodes:
    """``episodes`` LQR episodes of T steps (the horizon is a time limit: truncated, not terminated)."""
    T, n, m = task.horizon, task.n, task.m
    A, B, Q, R = (x.double().numpy() for x in (task.A, task.B, task.Q, task.R))
    gain = agent.head.gain.detach().double().numpy()
    x = rng.multivariate_normal(np.zeros(n), task.Sigma0.double().numpy(), size=episodes)
    obs, act, rew, nxt = [], [], [], []
    for _ in range(T):
        u = -x @ gain.T + task.sigma * rng.standard_normal((episodes, m))
        r = -np.einsum("ei,ij,ej->e", x, Q, x) - np.einsum("ei,ij,ej->e", u, R, u)
        x_next = x @ A.T + u @ B.T
        obs.append(x), act.append(u), rew.append(r), nxt.append(x_next)
        x = x_next
    stack = lambda rows: np.stack(rows, axis=1).reshape(episodes * T, -1)  # noqa: E731 - episode-major
    truncated = np.zeros(episodes * T, dtype=bool)
    truncated[T - 1 :: T] = True
    return Episodes(
        observation=stack(obs),
        action=stack(act),
        reward=np.stack(rew, axis=1).reshape(-1),
        next_observation=stack(nxt),
        terminated=np.zeros(episodes * T, dtype=bool),
        truncated=truncated,
        episode=np.repeat(np.arange(episodes), T),
        time=np.tile(np.arange(T), episodes),
        lengths=np.full(episodes, T),
        returns=np.stack(rew, axis=1).sum(1),
    )


def test_the_reference_gives_the_exact_lqr_gradient_within_its_own_ci():
    """gamma = 1, T = 10: the per-pair reference is grad J / T exactly in expectation (no gamma^t to drop)."""
    task = lqr(n=2, m=1, sigma=0.5, gamma=1.0, horizon=10, seed=3)
    theta = 0.2 * torch.randn(task.n_features, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    exact = task.grad(theta).numpy() / task.horizon
    agent = LinearAgent(LinearGaussian(task.gain(theta), task.sigma))
    rng = np.random.default_rng(11)
    chunks = [
        chunk_gradients(agent, lqr_episodes(task, agent, 400, rng), 1.0, {"reinforce_baseline": None}, 200)
        for _ in range(8)
    ]
    reference, se = measures.standard_error(measures.pool(chunks))
    assert reference.shape == exact.shape
    z = (reference - exact) / se
    assert np.all(np.abs(z) < Z), (reference, exact, se)
    assert np.all(se < 0.2 * np.abs(exact))  # precise enough for the check to mean something


def test_a_deliberately_broken_estimator_fails_the_same_check():
    """The same z test on the reference plus a constant bias of 5 standard errors rejects it."""
    task = lqr(n=2, m=1, sigma=0.5, gamma=1.0, horizon=10, seed=3)
    theta = 0.2 * torch.randn(task.n_features, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    exact = task.grad(theta).numpy() / task.horizon
    agent = LinearAgent(LinearGaussian(task.gain(theta), task.sigma))
    rng = np.random.default_rng(11)
    chunks = [
        chunk_gradients(agent, lqr_episodes(task, agent, 400, rng), 1.0, {"reinforce_baseline": None}, 200)
        for _ in range(8)
    ]
    reference, se = measures.standard_error(measures.pool(chunks))
    broken = reference + 5.0 * se
    # the honest one passed above with |z| < 4; shifted by 5 SE, |z| > 4 needs its own |z| < 1 on a coordinate,
    # so the test asserts the rejection with the chi-square statistic over all coordinates instead
    chi2 = float(np.sum(((broken - exact) / se) ** 2))
    assert stats.chi2.sf(chi2, df=exact.size) < 1e-4
    assert stats.chi2.sf(float(np.sum(((reference - exact) / se) ** 2)), df=exact.size) > 1e-4


def _set_theta(agent, flat: torch.Tensor) -> None:
    with torch.no_grad():
        offset = 0
        for p in agent.theta():
            p.copy_(flat[offset : offset + p.numel()].reshape(p.shape))
            offset += p.numel()


@pytest.mark.slow  # a common-random-numbers central difference on MuJoCo
def test_the_reference_agrees_with_a_crn_central_difference_on_inverted_pendulum():
    """d/dh J(theta + h u) at h = 0 two ways: u . (reference per episode) and (J(+h) - J(-h)) / 2h with common
    random numbers.  gamma = 1 (J the undiscounted return, the reference exact for it); u the direction of an
    independent pilot reference.  Agreement within 4 combined standard errors (false failures ~6e-5)."""
    sim = BatchSimulator(get_task("InvertedPendulum-v5"), 16)
    agent = make_agent(sim.observation_dim, sim.action_dim, seed=5)
    agent.norm.var.fill_(0.01)  # a scale at which the untrained policy's mean reacts to the state
    theta0 = torch.cat([p.detach().reshape(-1) for p in agent.theta()]).clone()

    def reference(seed: int, pairs: int) -> tuple[np.ndarray, np.ndarray]:
        chunks = [
            chunk_gradients(agent, sample_episodes(sim, agent, pairs, seed + i), 1.0, {"reinforce_baseline": None}, 64)
            for i in range(4)
        ]
        p = measures.pool(chunks)
        per_pair, se = measures.standard_error(p)
        episodes_per_pair = sum(len(c.lengths) for c in chunks) / p.steps.sum()
        return per_pair / episodes_per_pair, se / episodes_per_pair  # per episode: grad J

    pilot, _ = reference(100, 512)
    u = pilot / np.linalg.norm(pilot)
    grad, grad_se = reference(200, 1024)
    directional, directional_se = float(u @ grad), float(np.sqrt(np.sum((u * grad_se) ** 2)))
    h = 0.05
    u_t = torch.as_tensor(u, dtype=theta0.dtype)
    _set_theta(agent, theta0 + h * u_t)
    plus = fixed_episode_returns(sim, agent, 1000, seed=9)
    _set_theta(agent, theta0 - h * u_t)
    minus = fixed_episode_returns(sim, agent, 1000, seed=9)
    _set_theta(agent, theta0)
    differences = (plus - minus) / (2 * h)
    fd, fd_se = float(differences.mean()), float(differences.std(ddof=1) / np.sqrt(differences.size))
    assert directional > 4 * directional_se  # there is a slope to compare
    assert abs(directional - fd) < Z * np.hypot(directional_se, fd_se), (directional, directional_se, fd, fd_se)


def test_ppo_surrogate_estimate_is_the_gradient_of_torchrl_clip_ppo_loss_at_theta_old():
    """On one batch: -grad ClipPPOLoss.loss_objective at ratio 1 (advantages normalised over the batch) equals
    measures.estimate's ppo_surrogate from the block sums, to float32 rounding."""
    sim = BatchSimulator(get_task("Hopper-v5"), 8)
    agent = make_agent(sim.observation_dim, sim.action_dim, seed=1)
    episodes = sample_episodes(sim, agent, 512, seed=4)
    chunk = chunk_gradients(agent, episodes, 0.99, {"gae_0.95": None}, 64)
    ours = measures.estimate(measures.pool([chunk]), "ppo_surrogate", slice(None))

    from tensordict import TensorDict

    from pglab.deep.gradients import built_in_signal, step_batch

    loss, _ = make_loss(agent, PPOConfig())
    batch = step_batch(agent, episodes, 0.99)
    advantage = built_in_signal("gae_0.95", agent, batch).float().unsqueeze(-1)
    n = episodes.steps
    td = TensorDict(
        {"observation": batch.observation.float(), "action": batch.action.float(), "advantage": advantage},
        batch_size=[n],
    )
    with torch.no_grad():
        td.set(loss.tensor_keys.sample_log_prob, agent.actor.get_dist(td).log_prob(td["action"]))
    td.set(("next", "reward"), torch.zeros(n, 1))
    td.set("value_target", torch.zeros(n, 1))
    objective = loss(td)["loss_objective"]
    grads = torch.autograd.grad(objective, agent.theta())
    theirs = -torch.cat([g.reshape(-1) for g in grads]).double().numpy()
    np.testing.assert_allclose(ours, theirs, rtol=2e-3, atol=1e-5 * np.abs(theirs).max())
