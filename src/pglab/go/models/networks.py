"""Convolutional networks of AlphaGo (Silver et al. 2016, Methods "Neural network architecture").

``PolicyNet`` is p_sigma (SL) and, with the same architecture, p_rho (RL,
initialised from sigma): a first k x k convolution, (layers - 2) 3 x 3
convolutions with ReLU, and a final 1 x 1 convolution with a bias per point,
then a softmax. On 9x9 the pass move matters, so a pass logit is read from
the globally pooled trunk. ``ValueNet`` v_theta shares the trunk and ends in
a fully connected layer of ``hidden`` units and a single tanh output.

Shapes: input float (B, C, N, N) planes from ``features``; policy logits
(B, N*N + 1), pass last; value (B,) in [-1, 1] from the player to move's view.
"""

from __future__ import annotations

from typing import Any

import torch
from torch import nn


def _check(board_size: int, in_planes: int, filters: int, layers: int, first_kernel: int) -> None:
    if board_size < 2:
        raise ValueError(f"board_size must be >= 2, got {board_size}")
    if in_planes < 1 or filters < 1:
        raise ValueError(f"in_planes and filters must be >= 1, got {in_planes}, {filters}")
    if layers < 2:
        raise ValueError(f"layers must be >= 2 (first conv + output conv), got {layers}")
    if first_kernel < 1 or first_kernel % 2 == 0:
        raise ValueError(f"first_kernel must be odd and >= 1, got {first_kernel}")


class Trunk(nn.Module):
    """First k x k conv + (convs - 1) 3 x 3 convs, ReLU, 'same' padding."""

    def __init__(self, in_planes: int, filters: int, convs: int, first_kernel: int):
        super().__init__()
        layers = [nn.Conv2d(in_planes, filters, first_kernel, padding=first_kernel // 2)]
        layers += [nn.Conv2d(filters, filters, 3, padding=1) for _ in range(convs - 1)]
        self.convs = nn.ModuleList(layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        for conv in self.convs:
            x = torch.relu(conv(x))
        return x


class PolicyNet(nn.Module):
    """p(a | s): logits over the N*N points and pass (apply a legality mask before sampling)."""

    kind = "policy"

    def __init__(
        self, board_size: int = 9, in_planes: int = 25, filters: int = 64, layers: int = 6, first_kernel: int = 5
    ):
        super().__init__()
        _check(board_size, in_planes, filters, layers, first_kernel)
        self.config = dict(
            board_size=board_size, in_planes=in_planes, filters=filters, layers=layers, first_kernel=first_kernel
        )
        self.board_size = board_size
        self.trunk = Trunk(in_planes, filters, layers - 1, first_kernel)
        self.head = nn.Conv2d(filters, 1, 1, bias=False)
        self.point_bias = nn.Parameter(torch.zeros(board_size * board_size))
        self.pass_head = nn.Linear(filters, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        trunk_out = self.trunk(x)
        points = self.head(trunk_out).flatten(1) + self.point_bias
        passes = self.pass_head(trunk_out.mean(dim=(2, 3)))
        return torch.cat([points, passes], dim=1)


class ValueNet(nn.Module):
    """v(s) in [-1, 1]: the trunk, a 1 x 1 conv, ``hidden`` ReLU units, tanh.

    ``in_planes`` counts the feature planes of ``features.encode_batch(bins)``
    (as for the policy net); ``colour_plane`` adds one input plane, the
    colour to play (``encode_batch(..., colour=True)``, last), so the input is
    (B, in_planes + colour_plane, N, N). It is part of ``config``: a
    checkpoint rebuilds the same net, and one saved before the flag existed
    loads with ``colour_plane=False``.

    ``bottleneck_relu`` (True in checkpoints written before the flag existed):
    a ReLU after the single-channel 1 x 1 conv. That one channel can die (all
    points <= 0 for every input) and leave a constant v; without it the 1 x 1
    conv is linear and the fully connected ReLU layer does the non-linearity.

    ``ownership_head``: a second 1 x 1 conv on the trunk, tanh, the predicted
    final owner of every point from the mover's view (KataGo's auxiliary
    target, Wu 2019). Only training reads it (``heads``); ``forward`` is v
    alone, so search and the registry see the same v_theta with or without it.
    """

    kind = "value"

    def __init__(
        self,
        board_size: int = 9,
        in_planes: int = 25,
        filters: int = 64,
        layers: int = 6,
        first_kernel: int = 5,
        hidden: int = 256,
        colour_plane: bool = False,
        bottleneck_relu: bool = True,
        ownership_head: bool = False,
    ):
        super().__init__()
        _check(board_size, in_planes, filters, layers, first_kernel)
        if hidden < 1:
            raise ValueError(f"hidden must be >= 1, got {hidden}")
        self.colour_plane, self.bottleneck_relu = bool(colour_plane), bool(bottleneck_relu)
        self.ownership_head = bool(ownership_head)
        self.config = dict(
            board_size=board_size,
            in_planes=in_planes,
            filters=filters,
            layers=layers,
            first_kernel=first_kernel,
            hidden=hidden,
            colour_plane=self.colour_plane,
            bottleneck_relu=self.bottleneck_relu,
            ownership_head=self.ownership_head,
        )
        self.trunk = Trunk(in_planes + int(self.colour_plane), filters, layers - 1, first_kernel)
        self.reduce = nn.Conv2d(filters, 1, 1)
        self.fc = nn.Linear(board_size * board_size, hidden)
        self.out = nn.Linear(hidden, 1)
        if self.ownership_head:
            self.owner = nn.Conv2d(filters, 1, 1)

    def _value(self, features: torch.Tensor) -> torch.Tensor:
        reduced = self.reduce(features)
        reduced = (torch.relu(reduced) if self.bottleneck_relu else reduced).flatten(1)
        return torch.tanh(self.out(torch.relu(self.fc(reduced)))).squeeze(1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self._value(self.trunk(x))

    def heads(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        """(v (B,), predicted ownership (B, N, N) in [-1, 1], or None without the head) from one trunk pass."""
        features = self.trunk(x)
        owner = torch.tanh(self.owner(features)).squeeze(1) if self.ownership_head else None
        return self._value(features), owner


def copy_trunk(value_net: ValueNet, policy_net: PolicyNet) -> ValueNet:
    """Start ``value_net``'s convolutions from ``policy_net``'s (transfer from p_sigma; docs/DESIGN.md, phase 3).

    The policy net's trunk already maps a position to features of where
    to play, learnt from every expert position; the value net has one
    position per game to learn from. The colour-to-play plane, which the
    policy net lacks, gets zero weights, so at the start the value net sees
    exactly p_sigma's features. Both trunks must have the same shape.
    """
    value_convs = [conv for conv in value_net.trunk.convs if isinstance(conv, nn.Conv2d)]
    policy_convs = [conv for conv in policy_net.trunk.convs if isinstance(conv, nn.Conv2d)]
    planes = policy_net.config["in_planes"]
    if len(value_convs) != len(policy_convs) or value_net.config["in_planes"] != planes:
        raise ValueError("the value net's trunk must have the policy net's layers and input planes")
    with torch.no_grad():
        for layer, (target, source) in enumerate(zip(value_convs, policy_convs, strict=True)):
            extra_inputs = target.weight.shape[1] - source.weight.shape[1]
            most_extra = 1 if layer == 0 else 0  # the colour plane, an input of the first layer only
            same_outputs = target.weight.shape[0] == source.weight.shape[0]
            same_kernel = target.weight.shape[2:] == source.weight.shape[2:]
            if not (same_outputs and same_kernel and 0 <= extra_inputs <= most_extra):
                raise ValueError(
                    f"trunk shapes differ: {tuple(target.weight.shape)} vs {tuple(source.weight.shape)} "
                    "(filters and first_kernel must be the policy net's)"
                )
            target.weight.zero_()
            target.weight[:, : source.weight.shape[1]].copy_(source.weight)
            if target.bias is not None and source.bias is not None:  # Trunk's convolutions have biases
                target.bias.copy_(source.bias)
    return value_net


def net_config(net: nn.Module) -> dict[str, Any]:
    """The constructor arguments a pglab network keeps in ``config`` (board size, planes, ...)."""
    config = getattr(net, "config", None)
    if not isinstance(config, dict):
        raise TypeError(f"{type(net).__name__} is not a pglab Go network: it has no config")
    return config


def masked_logits(logits: torch.Tensor, legal: torch.Tensor) -> torch.Tensor:
    """Set the logits of illegal actions to -inf (legal: bool, same shape)."""
    return logits.masked_fill(~legal, float("-inf"))
