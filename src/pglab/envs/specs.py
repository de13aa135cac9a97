"""Specs shared by pglab's batched environments."""

from __future__ import annotations

import torch
from torchrl.data import Categorical, Composite


def done_spec(batch_size: torch.Size | tuple[int, ...]) -> Composite:
    """done / terminated / truncated flags of shape [*B, 1] (bool: TorchRL's default would be int)."""

    def flag() -> Categorical:
        return Categorical(2, shape=(*batch_size, 1), dtype=torch.bool)

    return Composite(done=flag(), terminated=flag(), truncated=flag(), shape=batch_size)
