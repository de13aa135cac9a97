"""Checkpoints (an I/O module): one file = {"kind", "config", "state_dict", "meta"}.

Loaded with ``torch.load(weights_only=True)`` (no pickled code runs); a file
that cannot be read or is not a pglab checkpoint raises ValueError naming it.
"""
from __future__ import annotations

import io
import os
from pathlib import Path

import torch
from torch import nn

from pglab.io import atomic_write_bytes

KINDS = ("policy", "value", "rollout")


def save_checkpoint(path: str | os.PathLike, model: nn.Module, meta: dict | None = None) -> Path:
    """Write ``model``'s state_dict and config atomically (temp file + rename)."""
    kind = getattr(model, "kind", None)
    if kind not in KINDS:
        raise ValueError(f"model kind must be one of {KINDS}, got {kind!r}")
    payload = {"kind": kind, "config": dict(model.config), "state_dict": model.state_dict(),
               "meta": dict(meta or {})}
    buf = io.BytesIO()
    torch.save(payload, buf)
    return atomic_write_bytes(path, buf.getvalue())


def load_checkpoint(path: str | os.PathLike, kind: str | None = None) -> dict:
    """The checkpoint dict; ValueError naming the file if missing, corrupt or of another kind."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"checkpoint file {path} does not exist")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises many types for a damaged file
        raise ValueError(f"corrupt checkpoint file {path}: {err}") from err
    if not isinstance(payload, dict) or not {"kind", "config", "state_dict"} <= set(payload):
        raise ValueError(f"corrupt checkpoint file {path}: not a pglab checkpoint")
    if kind is not None and payload["kind"] != kind:
        raise ValueError(f"checkpoint file {path} holds a {payload['kind']!r} model, expected {kind!r}")
    return payload


def load_model(path: str | os.PathLike, kind: str | None = None) -> nn.Module:
    """Rebuild the model stored in ``path`` (PolicyNet, ValueNet or RolloutPolicy), in eval mode."""
    from .networks import PolicyNet, ValueNet
    from .rollout import RolloutPolicy

    payload = load_checkpoint(path, kind)
    cls = {"policy": PolicyNet, "value": ValueNet, "rollout": RolloutPolicy}.get(payload["kind"])
    if cls is None:
        raise ValueError(f"checkpoint file {path}: unknown model kind {payload['kind']!r}")
    try:
        model = cls(**payload["config"])
        model.load_state_dict(payload["state_dict"])
    except (TypeError, RuntimeError) as err:
        raise ValueError(f"corrupt checkpoint file {path}: {err}") from err
    return model.eval()
