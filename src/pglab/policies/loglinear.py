"""The log-linear (softmax) policy of lecture §9.2 as a TorchRL ``ProbabilisticActor``.

    mu(s, a) = phi(s, a)^T theta,   pi(a|s; theta) = exp(mu(s, a)) / sum_b exp(mu(s, b)),
    grad log pi(a|s) = phi(s, a) - sum_b pi(b|s) phi(s, b).

``theta`` may carry leading *group* dimensions G (shape [*G, d]): the env batch
[*G, N] then runs |G| independent copies of the same policy, and one backward
pass through a summed loss yields one gradient per copy in ``theta.grad``.
That is how K repeated estimates share one Collector batch.
"""

from __future__ import annotations

import torch
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.modules import ProbabilisticActor, ValueOperator


def _broadcast(weights: torch.Tensor, batch_ndim: int) -> torch.Tensor:
    """View [*G, p] weights so they broadcast against a [*G, *rest] batch."""
    G = weights.shape[:-1]
    return weights.reshape(*G, *([1] * (batch_ndim - len(G))), weights.shape[-1])


class LogLinear(nn.Module):
    """observation [*B, A, d] -> logits [*B, A] = phi . theta."""

    def __init__(self, theta: torch.Tensor):
        super().__init__()
        self.theta = nn.Parameter(theta.detach().clone())

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        theta = self.theta.to(observation.dtype)
        G, n_features = theta.shape[:-1], theta.shape[-1]
        if not G:
            return observation @ theta
        if observation.shape[: len(G)] != G:
            raise ValueError(f"observation {tuple(observation.shape)} does not lead with theta's groups {tuple(G)}")
        # One batched matmul per group: [g, rest*A, d] @ [g, d, 1]; ~2x faster
        # than the broadcasting einsum on [K, N, A, d] batches (and ~10x faster
        # than a broadcast product and sum).
        g = G.numel()
        logits = torch.bmm(observation.reshape(g, -1, n_features), theta.reshape(g, n_features, 1))
        return logits.reshape(observation.shape[:-1])


def softmax_last(logits: torch.Tensor) -> torch.Tensor:
    """softmax over the last dim, computed in an actions-first layout.

    torch's CPU softmax over a short contiguous last dim (A = 2..4 actions) is
    3-10x slower than over a leading dim of the same tensor; the values agree
    to float rounding (~3e-8).  For sampling and for the critics' pi (no autograd:
    the loss's log_prob keeps torch's own path).
    """
    return torch.softmax(logits.movedim(-1, 0).contiguous(), 0).movedim(0, -1).contiguous()


# Categorical.sample's default: one draw of the batch shape (torch.Size is an immutable tuple).
NO_SAMPLE_SHAPE = torch.Size()


class FastCategorical(torch.distributions.Categorical):
    """Categorical with inverse-CDF sampling: one uniform per draw (~4x faster than multinomial here).

    Without autograd (the Collector's sampling) it is built from softmax(logits)
    once, skipping the logsumexp normalisation and argument validation; with
    autograd (the loss's log_prob) it keeps the exact logits path.
    """

    def __init__(self, logits=None, probs=None, validate_args=None):
        if logits is not None and probs is None and not torch.is_grad_enabled():
            # Sampling only needs probs: set them directly rather than through
            # Categorical.__init__, whose renormalisation and logits bookkeeping
            # cost as much as the softmax itself on [K*N, A] batches.
            probs = softmax_last(logits)
            self.probs = probs
            self._param = probs
            self._num_events = probs.shape[-1]
            torch.distributions.Distribution.__init__(self, probs.shape[:-1], validate_args=False)
        else:
            super().__init__(logits=logits, probs=probs, validate_args=validate_args)

    def sample(self, sample_shape: torch.Size | list[int] | tuple[int, ...] = NO_SAMPLE_SHAPE) -> torch.Tensor:
        cdf = self.probs.cumsum(-1)
        u = torch.rand(*sample_shape, *cdf.shape[:-1], 1, dtype=cdf.dtype, device=cdf.device)
        return (
            torch.searchsorted(cdf.expand(*sample_shape, *cdf.shape).contiguous(), u)
            .squeeze(-1)
            .clamp_max(cdf.shape[-1] - 1)
        )

    @property
    def deterministic_sample(self) -> torch.Tensor:
        return self.probs.argmax(-1)


def loglinear_actor(theta: torch.Tensor, action_spec=None) -> ProbabilisticActor:
    """A ``ProbabilisticActor`` sampling a ~ pi(.|s; theta) from ``observation``."""
    module = TensorDictModule(LogLinear(theta), in_keys=["observation"], out_keys=["logits"])
    return ProbabilisticActor(
        module,
        in_keys=["logits"],
        out_keys=["action"],
        distribution_class=FastCategorical,
        spec=action_spec,
        return_log_prob=False,
    )


def actor_theta(actor: ProbabilisticActor) -> nn.Parameter:
    """The theta parameter of an actor built by :func:`loglinear_actor`."""
    return actor.module[0].module.theta


class LinearStateValue(nn.Module):
    """state_features x(s) -> V(s; w) = x(s)^T w, with per-group weights w of shape [*G, p].

    x(s) = [mean_a phi(s, a), 1] comes from the observation only (see
    :mod:`pglab.envs.tabular`), so aliased states get the same baseline.
    """

    def __init__(self, w: torch.Tensor):
        super().__init__()
        self.w = nn.Parameter(w.detach().clone(), requires_grad=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        weights = self.w.to(x.dtype)
        G, p = weights.shape[:-1], weights.shape[-1]
        if G and x.shape[: len(G)] == G:
            # w has one row per leading batch element: one bmm, ~2x faster than einsum.
            g = G.numel()
            return torch.bmm(x.reshape(g, -1, p), weights.reshape(g, p, 1)).reshape(*x.shape[:-1], 1)
        return torch.einsum("...p,...p->...", x, _broadcast(weights, x.ndim - 1)).unsqueeze(-1)


def linear_value_operator(w: torch.Tensor) -> ValueOperator:
    """A TorchRL ``ValueOperator`` writing ``state_value`` = x(s)^T w (w is frozen)."""
    return ValueOperator(LinearStateValue(w), in_keys=["state_features"])


class ConstantStateValue(nn.Module):
    """V(s) = c for every state; c = 0 makes TD(lambda = 1)'s advantage the bare return G_t.

    It reads ``done`` only for the batch shape: a constant needs no features, and
    ``done`` is present at every step and its successor, so evaluating it costs
    nothing next to a linear critic over ``state_features``.
    """

    def __init__(self, value: float = 0.0):
        super().__init__()
        self.value = float(value)

    def forward(self, done: torch.Tensor) -> torch.Tensor:
        return torch.full(done.shape, self.value, dtype=torch.float32)


def constant_value_operator(value: float = 0.0) -> ValueOperator:
    """A TorchRL ``ValueOperator`` writing ``state_value`` = value (no baseline for value = 0)."""
    return ValueOperator(ConstantStateValue(value), in_keys=["done"])


class TabularStateValue(nn.Module):
    """state index -> b[s]: a fixed table (the exact optimal baseline reads the true state).

    b is [S] (shared) or [*G, S] (one table per group, e.g. per repetition's theta).
    """

    b: torch.Tensor  # the baseline table, a buffer

    def __init__(self, b: torch.Tensor):
        super().__init__()
        self.register_buffer("b", b.detach().clone())

    def forward(self, state: torch.Tensor) -> torch.Tensor:
        b = self.b.to(torch.float32)
        if b.ndim == 1:
            return b[state].unsqueeze(-1)
        table = _broadcast(b, state.ndim)  # [*G, 1, ..., S]
        return torch.take_along_dim(table, state.unsqueeze(-1), dim=-1)


def tabular_value_operator(b: torch.Tensor) -> ValueOperator:
    """A TorchRL ``ValueOperator`` writing ``state_value`` = b[state]."""
    return ValueOperator(TabularStateValue(b), in_keys=["state"])
