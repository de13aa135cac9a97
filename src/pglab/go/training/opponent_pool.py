"""The opponent pool of AlphaGo's policy-gradient phase (Silver et al. 2016, Methods).

"Each iteration consisted of a mini-batch of n games played in parallel, between
the current policy network p_rho that is being trained, and an opponent p_rho-
that uses parameters rho- from a previous iteration, randomly sampled from a pool
of opponents ... Every 500 iterations, we added the current parameters rho to
the opponent pool." Sampling uniformly from all earlier snapshots stops p_rho
from overfitting to (and cycling against) its latest self.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn


class OpponentPool:
    """Frozen snapshots rho_0 = sigma, rho_k, rho_2k, ...; ``sample`` draws one uniformly."""

    def __init__(self):
        self.snapshots: list[dict[str, torch.Tensor]] = []
        self.iterations: list[int] = []

    def __len__(self) -> int:
        return len(self.snapshots)

    def add(self, net: nn.Module, iteration: int) -> None:
        """Store a copy of ``net``'s parameters (taken at ``iteration``)."""
        self.add_weights({key: value.detach().clone() for key, value in net.state_dict().items()}, iteration)

    def add_weights(self, weights: dict, iteration: int) -> None:
        """Store ``weights`` (a state dict the caller no longer changes) as the snapshot of ``iteration``."""
        self.snapshots.append(weights)
        self.iterations.append(int(iteration))

    def sample(self, rng: np.random.Generator) -> int:
        """An index uniform over the pool (ValueError if it is empty)."""
        if not self.snapshots:
            raise ValueError("the opponent pool is empty")
        return int(rng.integers(len(self.snapshots)))

    def load_into(self, index: int, net: nn.Module) -> nn.Module:
        net.load_state_dict(self.snapshots[index])
        return net.eval()

    def state_dict(self) -> dict:
        return {"snapshots": list(self.snapshots), "iterations": list(self.iterations)}

    def load_state_dict(self, state: dict) -> None:
        if len(state["snapshots"]) != len(state["iterations"]):
            raise ValueError("corrupt pool state: snapshots and iterations differ in length")
        self.snapshots = [dict(s) for s in state["snapshots"]]
        self.iterations = [int(i) for i in state["iterations"]]
