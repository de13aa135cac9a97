"""Checkpoints (an I/O module): one file = {"kind", "config", "state_dict", "meta", "sha256"}.

Loaded with ``torch.load(weights_only=True)`` (no pickled code runs).  torch
does not verify the zip's CRCs, so most bit flips in a checkpoint load
without complaint into silently different weights: ``sha256`` is a digest of
the rest of the payload (kind, config, meta and every tensor's dtype, shape
and bytes), recomputed on load.  A file that is missing, truncated,
bit-flipped, not a pglab checkpoint, of another kind than the caller needs, or
whose weights do not fit its network raises :class:`pglab.errors.UserError`
(a ValueError) naming the file and what to do.  Files written before the
digest existed load unchecked.
"""

from __future__ import annotations

import hashlib
import io
import os
import warnings
import zipfile
from pathlib import Path

import torch
from torch import nn

from pglab.errors import UserError, corrupt, one_line
from pglab.go.models.networks import net_config
from pglab.io import atomic_write_bytes

KINDS = ("policy", "value", "rollout")
PRODUCERS = {"policy": "go_sl or go_rl", "value": "go_value", "rollout": "go_rollout"}
"""The stage that writes each kind of checkpoint (what to rerun when one is damaged)."""


def _fix(kind: str | None) -> str:
    """What to do about a damaged checkpoint of ``kind``: rerun the stage that writes it."""
    stage = PRODUCERS.get(kind or "")
    if stage is None:
        return "delete it and write it again with the stage that made it (dvc repro)"
    return f"delete it and run {stage} again (dvc repro {stage.split(' or ')[0]}" + (
        ", or the other)" if " or " in stage else ")"
    )


def payload_digest(payload: dict) -> str:
    """SHA-256 of a checkpoint payload's kind, config, meta and tensors (the ``sha256`` it stores).

    Tensors enter as dtype, shape and raw bytes in sorted key order; the
    rest as its ``repr`` (``torch.load`` restores dicts in their saved order
    and floats exactly, so an intact file gives back the same text).
    """
    digest = hashlib.sha256()
    head = {key: payload.get(key) for key in ("kind", "config", "meta")}
    digest.update(repr(head).encode())
    for name in sorted(payload["state_dict"]):
        tensor = payload["state_dict"][name].detach().cpu().contiguous()
        digest.update(f"\0{name}\0{tensor.dtype}\0{tuple(tensor.shape)}\0".encode())
        digest.update(tensor.reshape(-1).view(torch.uint8).numpy().tobytes())
    return digest.hexdigest()


def save_checkpoint(path: str | os.PathLike, model: nn.Module, meta: dict | None = None) -> Path:
    """Write ``model``'s state_dict, config and their digest atomically (temp file + rename)."""
    kind = getattr(model, "kind", None)
    if kind not in KINDS:
        raise ValueError(f"model kind must be one of {KINDS}, got {kind!r}")
    payload = {
        "kind": kind,
        "config": dict(net_config(model)),
        "state_dict": model.state_dict(),
        "meta": dict(meta or {}),
    }
    payload["sha256"] = payload_digest(payload)
    buf = io.BytesIO()
    torch.save(payload, buf)
    return atomic_write_bytes(path, buf.getvalue())


def _check_payload(path: Path, payload: object, kind: str | None) -> dict:
    """``payload`` if it is an intact pglab checkpoint, else the UserError saying why."""
    if not isinstance(payload, dict) or not {"kind", "config", "state_dict"} <= set(payload):
        raise corrupt("checkpoint file", path, "not a pglab checkpoint", _fix(kind))
    if (
        not isinstance(payload["config"], dict)
        or not isinstance(payload["state_dict"], dict)
        or not all(isinstance(t, torch.Tensor) for t in payload["state_dict"].values())
    ):
        raise corrupt("checkpoint file", path, "its config or weights are not what pglab writes", _fix(kind))
    try:
        intact = "sha256" not in payload or payload["sha256"] == payload_digest(payload)
    except Exception as err:  # a flipped stride or size in the pickle makes a tensor torch cannot even view
        raise corrupt("checkpoint file", path, f"a tensor is malformed ({one_line(err, 80)})", _fix(kind)) from None
    if not intact:
        raise corrupt(
            "checkpoint file",
            path,
            "its content does not match its SHA-256 (bit flip or truncation)",
            _fix(payload["kind"] if payload["kind"] in KINDS else kind),
        )
    if kind is not None and payload["kind"] != kind:
        raise UserError(
            f"checkpoint file {path} holds a {payload['kind']!r} model, expected {kind!r}",
            path,
            f"pass a {kind} checkpoint (written by {PRODUCERS.get(kind, 'its stage')})",
        )
    return payload


def _torch_reason(path: Path, err: Exception) -> str:
    """Why ``torch.load`` refused a file, in a few words (its own messages run to pages)."""
    if not zipfile.is_zipfile(path):  # torch.save writes a zip, whose directory is at the end
        return "it is cut short or not a torch file (no zip directory at its end)"
    text = one_line(err, 100)
    if text.startswith("Weights only load failed"):
        # its advice (weights_only=False) would run arbitrary pickled code from a damaged file
        return "torch.load found data a checkpoint never holds (damaged pickle)"
    return f"torch.load cannot read it ({type(err).__name__}: {text})"


def load_checkpoint(path: str | os.PathLike, kind: str | None = None) -> dict:
    """The checkpoint dict; UserError naming the file if missing, corrupt or of another kind."""
    path = Path(path)
    if not path.is_file():
        raise UserError(
            f"checkpoint file {path} does not exist",
            path,
            "check the path, or " + _fix(kind).replace("delete it and ", ""),
        )
    try:
        with warnings.catch_warnings():  # a damaged file adds torch's warnings to its error
            warnings.simplefilter("ignore")
            payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises many types (RuntimeError, UnpicklingError, EOFError...) for a damaged file
        raise corrupt("checkpoint file", path, _torch_reason(path, err), _fix(kind)) from None
    return _check_payload(path, payload, kind)


def load_model(path: str | os.PathLike, kind: str | None = None) -> nn.Module:
    """Rebuild the model stored in ``path`` (PolicyNet, ValueNet or RolloutPolicy), in eval mode."""
    from pglab.go.models.networks import PolicyNet, ValueNet
    from pglab.go.models.rollout_numpy import RolloutPolicy

    payload = load_checkpoint(path, kind)
    cls = {"policy": PolicyNet, "value": ValueNet, "rollout": RolloutPolicy}.get(payload["kind"])
    if cls is None:
        raise corrupt("checkpoint file", path, f"unknown model kind {payload['kind']!r}", _fix(kind))
    try:
        model = cls(**payload["config"])
        model.load_state_dict(payload["state_dict"])
    except Exception as err:  # wrong keys or shapes (TypeError, RuntimeError), or a config no network accepts
        raise corrupt(
            "checkpoint file", path, f"its weights do not fit a {payload['kind']} network: {err}", _fix(payload["kind"])
        ) from None
    return model.eval()
