"""The Gaussian policy of lecture §9.2 as a TorchRL ``ProbabilisticActor``.

    mu(x) = -K x (the linear controller of :mod:`pglab.mdp.lqr`; theta = vec K),
    u ~ N(mu(x), sigma^2 I),
    grad_K log pi(u|x) = -(u - mu(x)) x^T / sigma^2      (§9.3: (a - mu) phi / sigma^2).

As for the log-linear policy, K may carry leading group dimensions [*G, m, n]
so that one env batch [*G, N] runs |G| copies and one backward pass gives one
gradient per copy.
"""

from __future__ import annotations

import torch
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.modules import IndependentNormal, ProbabilisticActor


class LinearGaussian(nn.Module):
    """observation x [*B, n] -> (loc = -K x [*B, m], scale = sigma)."""

    def __init__(self, K: torch.Tensor, sigma: float):
        super().__init__()
        if sigma <= 0:
            raise ValueError(f"sigma must be > 0, got {sigma}")
        self.K = nn.Parameter(K.detach().clone())
        self.sigma = float(sigma)

    def forward(self, observation: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        K = self.K.to(observation.dtype)
        G, (n_controls, n) = K.shape[:-2], K.shape[-2:]
        if not G:
            loc = -(observation @ K.T)
        elif observation.shape[: len(G)] != G:
            raise ValueError(f"observation {tuple(observation.shape)} does not lead with K's groups {tuple(G)}")
        else:
            # One batched matmul per group, [g, rest, n] @ [g, n, m] (as LogLinear does).
            g = G.numel()
            loc = -torch.bmm(observation.reshape(g, -1, n), K.reshape(g, n_controls, n).transpose(1, 2))
            loc = loc.reshape(*observation.shape[:-1], n_controls)
        return loc, torch.full_like(loc, self.sigma)


def gaussian_actor(K: torch.Tensor, sigma: float, action_spec=None) -> ProbabilisticActor:
    """A ``ProbabilisticActor`` sampling u ~ N(-K x, sigma^2 I) from ``observation``."""
    module = TensorDictModule(LinearGaussian(K, sigma), in_keys=["observation"], out_keys=["loc", "scale"])
    return ProbabilisticActor(
        module,
        in_keys=["loc", "scale"],
        out_keys=["action"],
        distribution_class=IndependentNormal,
        distribution_kwargs={"tanh_loc": False},
        spec=action_spec,
        return_log_prob=False,
    )


def actor_K(actor: ProbabilisticActor) -> nn.Parameter:
    """The K parameter of an actor built by :func:`gaussian_actor`."""
    return actor.module[0].module.K
