"""A :class:`~pglab.mdp.tabular.TabularMDP` as a ``.npz`` file of its arrays (docs/DESIGN.md, *MDP files*).

``load_npz(path)`` checks every array before building the MDP, and every error
names the file and the array: ``chain.npz: P has shape (3, 2, 4); expected
(S, A, S) = (3, 2, 3)``, ``chain.npz: P[1, 0] sums to 0.7, not 1``.
``save_npz(mdp, path)`` writes the file ``load_npz`` reads (atomically).

Arrays (S states, A actions, d features):

============  ===============  ========  ==============================================
array         shape            dtype     constraint
============  ===============  ========  ==============================================
P             (S, A, S)        float     >= 0, every P[s, a] sums to 1 (within 1e-9)
r             (S, A) or        float     finite; r[s, a] or r[s, a, s']
              (S, A, S)
rho0          (S,)             float     >= 0, sums to 1, no mass on a terminal state
terminal      (S,)             bool      (or 0/1 integers) absorbing states
phi           (S, A, d)        float     finite; d >= 1
gamma         ()               float     0 < gamma <= 1
horizon       ()               int       optional; >= 1 (absent: until termination)
name          ()               str       optional
state_names   (S,)             str       optional
action_names  (A,)             str       optional
============  ===============  ========  ==============================================

Without a horizon an undiscounted MDP needs terminal states.  The file is read
with ``allow_pickle=False``: object arrays are refused.
"""

from __future__ import annotations

import io
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import torch

from pglab.errors import UserError, one_line
from pglab.mdp.tabular import TabularMDP

REQUIRED = ("P", "r", "rho0", "terminal", "phi", "gamma")
OPTIONAL = ("horizon", "name", "state_names", "action_names")
TOLERANCE = 1e-9


def _fail(path: Path, message: str) -> None:
    raise UserError(message, path=path, fix="fix the array, or rewrite the file with pglab.mdp.save_npz")


def _real(path: Path, name: str, a: np.ndarray) -> np.ndarray:
    if a.dtype.kind not in "fiu" or a.dtype.kind == "b":
        _fail(path, f"{name} has dtype {a.dtype}; expected a real number type (float64)")
    a = a.astype(np.float64)
    if not np.isfinite(a).all():
        idx = tuple(int(i) for i in np.argwhere(~np.isfinite(a))[0])
        _fail(path, f"{name}{list(idx)} is {a[idx]}; every entry must be finite")
    return a


def _shape(path: Path, name: str, a: np.ndarray, expected: tuple, spelled: str) -> None:
    if a.shape != expected:
        _fail(path, f"{name} has shape {a.shape}; expected {spelled} = {expected}")


def _scalar(path: Path, name: str, a: np.ndarray) -> float:
    if a.shape != ():
        _fail(path, f"{name} has shape {a.shape}; expected a scalar ()")
    return float(_real(path, name, a))


def _strings(path: Path, name: str, a: np.ndarray, n: int, spelled: str) -> tuple[str, ...]:
    if a.dtype.kind != "U":
        _fail(path, f"{name} has dtype {a.dtype}; expected strings")
    _shape(path, name, a, (n,), spelled)
    return tuple(str(x) for x in a)


def load_npz(path: str | Path) -> TabularMDP:
    """The TabularMDP stored in ``path``; any problem is a UserError naming the file and the array."""
    path = Path(path)
    if not path.is_file():
        raise UserError("no such MDP file", path=path, fix="pass the path of a .npz written by save_npz")
    try:
        with np.load(path, allow_pickle=False) as archive:
            arrays = {k: archive[k] for k in archive.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as e:
        raise UserError(
            f"not a readable .npz of MDP arrays ({one_line(e)})",
            path=path,
            fix="rewrite it with pglab.mdp.save_npz",
        ) from None
    missing = [k for k in REQUIRED if k not in arrays]
    if missing:
        _fail(path, f"missing array {missing[0]!r}; an MDP file holds {', '.join(REQUIRED)} (+ {', '.join(OPTIONAL)})")
    unknown = sorted(set(arrays) - set(REQUIRED) - set(OPTIONAL))
    if unknown:
        _fail(path, f"unknown array {unknown[0]!r}; an MDP file holds {', '.join(REQUIRED + OPTIONAL)}")

    P = _real(path, "P", arrays["P"])
    if P.ndim != 3:
        _fail(path, f"P has shape {P.shape}; expected (S, A, S)")
    S, A = P.shape[:2]
    _shape(path, "P", P, (S, A, S), "(S, A, S)")
    if (P < 0).any():
        s, a, next_s = (int(i) for i in np.argwhere(P < 0)[0])
        _fail(path, f"P[{s}, {a}, {next_s}] is {P[s, a, next_s]:g}; probabilities must be >= 0")
    sums = P.sum(-1)
    bad = np.argwhere(np.abs(sums - 1) > TOLERANCE)
    if len(bad):
        s, a = (int(i) for i in bad[0])
        _fail(path, f"P[{s}, {a}] sums to {sums[s, a]:.6g}, not 1")

    r = _real(path, "r", arrays["r"])
    if r.shape not in ((S, A), (S, A, S)):
        _fail(path, f"r has shape {r.shape}; expected (S, A) = {(S, A)} or (S, A, S) = {(S, A, S)}")
    rho0 = _real(path, "rho0", arrays["rho0"])
    _shape(path, "rho0", rho0, (S,), "(S,)")
    terminal = arrays["terminal"]
    if terminal.dtype.kind == "b":
        pass
    elif terminal.dtype.kind in "iu" and np.isin(terminal, (0, 1)).all():
        terminal = terminal.astype(bool)
    else:
        _fail(path, f"terminal has dtype {terminal.dtype}; expected bool (or 0/1 integers)")
    _shape(path, "terminal", terminal, (S,), "(S,)")
    if (rho0 < 0).any() or abs(rho0.sum() - 1) > TOLERANCE:
        _fail(path, f"rho0 sums to {rho0.sum():.6g} with min {rho0.min():g}; expected a distribution (>= 0, sums to 1)")
    if (rho0[terminal] > 0).any():
        s = int(np.argwhere(terminal & (rho0 > 0))[0, 0])
        _fail(path, f"rho0[{s}] = {rho0[s]:g} on a terminal state; episodes must start alive")
    phi = _real(path, "phi", arrays["phi"])
    if phi.ndim != 3 or phi.shape[:2] != (S, A) or phi.shape[2] < 1:
        _fail(path, f"phi has shape {phi.shape}; expected (S, A, d) = ({S}, {A}, d) with d >= 1")
    gamma = _scalar(path, "gamma", arrays["gamma"])
    if not 0.0 < gamma <= 1.0:
        _fail(path, f"gamma is {gamma:g}; expected 0 < gamma <= 1")
    horizon = None
    if "horizon" in arrays:
        horizon_array = arrays["horizon"]
        if horizon_array.shape != () or horizon_array.dtype.kind not in "iu" or int(horizon_array) < 1:
            _fail(path, f"horizon is {horizon_array!r}; expected an integer scalar >= 1 (or no horizon array)")
        horizon = int(horizon_array)
    if horizon is None and gamma == 1.0 and not terminal.any():
        _fail(path, "no horizon, gamma = 1 and no terminal state: episodes never end")
    name = path.stem
    if "name" in arrays:
        if arrays["name"].shape != () or arrays["name"].dtype.kind != "U":
            _fail(path, f"name has dtype {arrays['name'].dtype} and shape {arrays['name'].shape}; expected a string")
        name = str(arrays["name"])
    state_names = _strings(path, "state_names", arrays["state_names"], S, "(S,)") if "state_names" in arrays else None
    action_names = (
        _strings(path, "action_names", arrays["action_names"], A, "(A,)") if "action_names" in arrays else None
    )
    f64 = torch.float64
    return TabularMDP(
        torch.from_numpy(P).to(f64),
        torch.from_numpy(r).to(f64),
        torch.from_numpy(rho0).to(f64),
        torch.from_numpy(terminal.copy()),
        torch.from_numpy(phi).to(f64),
        gamma=gamma,
        horizon=horizon,
        name=name,
        state_names=state_names,
        action_names=action_names,
    )


def arrays_of(mdp: TabularMDP) -> dict[str, Any]:
    """The arrays of ``mdp`` as :func:`load_npz` reads them."""
    out = {
        "P": mdp.P.detach().to(torch.float64).numpy(),
        "r": mdp.r.detach().to(torch.float64).numpy(),
        "rho0": mdp.rho0.detach().to(torch.float64).numpy(),
        "terminal": mdp.terminal.detach().numpy().astype(bool),
        "phi": mdp.phi.detach().to(torch.float64).numpy(),
        "gamma": np.float64(mdp.gamma),
        "name": np.str_(mdp.name),
    }
    if mdp.horizon is not None:
        out["horizon"] = np.int64(mdp.horizon)
    if mdp.state_names is not None:
        out["state_names"] = np.array(mdp.state_names, dtype=str)
    if mdp.action_names is not None:
        out["action_names"] = np.array(mdp.action_names, dtype=str)
    return out


def save_npz(mdp: TabularMDP, path: str | Path) -> Path:
    """Write ``mdp`` to ``path`` (a .npz :func:`load_npz` reads back to the same arrays), atomically."""
    from pglab.io import atomic_write_bytes

    if not isinstance(mdp, TabularMDP):
        raise TypeError(f"save_npz writes a TabularMDP, got {type(mdp).__name__}")
    buf = io.BytesIO()
    np.savez(buf, **arrays_of(mdp))
    return Path(atomic_write_bytes(Path(path), buf.getvalue()))
