"""Regression of the value network v_theta(s) on self-play outcomes (Silver et al. 2016, Eq. 3).

    Delta theta  ∝  (z - v_theta(s)) grad_theta v_theta(s),

i.e. minimising the mean squared error between v_theta(s) in [-1, 1] (tanh)
and the outcome z = ±1 for the player to move in s. AdamW with weight decay,
minibatches under a random one of the 8 board symmetries (as for p_sigma).
Train and test MSE are measured on the whole sets after every epoch, in eval
mode, so the per-epoch curves show the overfitting gap.  The final MSEs get
95% intervals from a standard error clustered by game (``clustered_mse``).

With an ownership head (``ValueNet(ownership_head=True)``) the loss adds
KataGo's auxiliary term (Wu 2019), the mean over the N^2 points of
(o - o_hat)^2 for the final owner o in {-1, 0, 1} from the mover's view,
weighted by ``ownership_weight``: the trunk learns from 81 targets per
position where z gives one. v_theta itself is still fitted to z alone.

Early stopping (``validation_fraction > 0``): a share of the *training* games
is held out (never the test set); after the last epoch the net goes back to
the epoch of the lowest validation MSE.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from typing import Annotated

import numpy as np
import torch
from pydantic import Field
from torch import nn

from pglab.fields import Bool, Float, Int, ParamsModel
from pglab.go.models.networks import ValueNet
from pglab.go.training.sl import apply_symmetry


class ValueParams(ParamsModel):
    """v_theta's training schedule as params.yaml gives it (``go_value.train``; the net's size is
    ``networks.ValueNet``'s)."""

    epochs: Annotated[int, Int(ge=1)] = Field(
        8, description="passes over the training positions (early stopping keeps the best on the validation games)"
    )
    batch_size: Annotated[int, Int(ge=1)] = Field(128, description="positions per minibatch")
    lr: Annotated[float, Float(gt=0.0)] = Field(1e-3, description="AdamW step size")
    weight_decay: Annotated[float, Float(ge=0.0)] = Field(1e-4, description="AdamW weight decay")
    symmetries: Annotated[bool, Bool()] = Field(
        True, description="a random one of the 8 board symmetries per position and batch"
    )
    ownership_weight: Annotated[float, Float(ge=0.0)] = Field(
        1.0,
        description="weight of the ownership head's mean squared error in the loss (ignored by a net without it)",
    )
    validation_fraction: Annotated[float, Float(ge=0.0, le=0.45)] = Field(
        0.0,
        description="share of the training games held out to pick the epoch by early stopping (0: the last epoch; "
        "never the test set)",
    )


class ValueConfig(ValueParams):
    """v_theta's training: the params plus the run's seed."""

    seed: Annotated[int, Int(ge=0)] = Field(0, description="seed of the initialisation, split and minibatches")


def predict(net: nn.Module, x: np.ndarray, batch_size: int = 1024, symmetries: bool = False) -> np.ndarray:
    """v(s) float32 (M,) in eval mode; ``symmetries``: the mean of v over the board's 8 symmetries of s
    (AlphaGo's and KataGo's evaluation: a position's value does not depend on how the board is turned)."""
    net.eval()
    turns = range(8) if symmetries else range(1)

    def value(batch: torch.Tensor) -> torch.Tensor:
        return torch.stack([net(apply_symmetry(batch, k)) for k in turns]).mean(0)

    with torch.inference_mode():
        parts = [value(torch.from_numpy(x[i : i + batch_size]).float()) for i in range(0, len(x), batch_size)]
    return torch.cat(parts).numpy() if parts else np.zeros(0, np.float32)


def mse(net: nn.Module, x: np.ndarray, z: np.ndarray, batch_size: int = 1024) -> float:
    """Mean of (z - v(s))^2 over the set."""
    v = predict(net, x, batch_size).astype(np.float64)
    return float(((np.asarray(z, np.float64) - v) ** 2).sum() / max(1, len(z)))


def _augment(x: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
    symmetries = torch.randint(0, 8, (x.shape[0],), generator=generator)
    out = torch.empty_like(x)
    for k in range(8):
        idx = (symmetries == k).nonzero().squeeze(1)
        if len(idx):
            out[idx] = apply_symmetry(x[idx], k)
    return out


def augment_with_owners(
    x: torch.Tensor, owners: torch.Tensor, generator: torch.Generator, symmetries: bool = True
) -> tuple[torch.Tensor, torch.Tensor]:
    """Planes (B, C, N, N) and owners (B, 1, N, N) under one random symmetry per position: the owners turn with
    the board. Returns (planes, owners (B, N, N)); draws from ``generator`` as ``_augment`` does on the planes alone."""
    joined = torch.cat([x, owners], 1)
    if symmetries:
        joined = _augment(joined, generator)
    return joined[:, :-1], joined[:, -1]


def fit_value(
    net: nn.Module,
    x_train: np.ndarray,
    z_train: np.ndarray,
    x_test: np.ndarray,
    z_test: np.ndarray,
    config: ValueConfig,
    x_val: np.ndarray | None = None,
    z_val: np.ndarray | None = None,
    ownership_train: np.ndarray | None = None,
) -> Iterator[dict]:
    """Train ``net`` in place; yield {epoch, train_mse, test_mse, seconds} (+ val_mse) after every epoch.

    With a validation set, the net ends with the weights of the epoch of the
    lowest validation MSE (early stopping on v's MSE; the test set plays no part).
    ``ownership_train`` int8 (M, N, N): the final owners, needed by a net with an ownership head.
    """
    if len(z_train) == 0 or len(z_test) == 0:
        raise ValueError("need non-empty train and test sets")
    headed = net if isinstance(net, ValueNet) and net.ownership_head else None
    if headed is not None and (ownership_train is None or len(ownership_train) != len(z_train)):
        raise ValueError("a net with an ownership head needs the training positions' final owners")
    best: tuple[float, dict[str, torch.Tensor] | None] = (float("inf"), None)
    gen = torch.Generator().manual_seed(config.seed)
    x_tensor, z_tensor = (
        torch.from_numpy(np.ascontiguousarray(x_train)),
        torch.from_numpy(np.asarray(z_train, np.float32)),
    )
    owner_tensor = None if headed is None else torch.from_numpy(np.asarray(ownership_train, np.float32)).unsqueeze(1)
    opt = torch.optim.AdamW(net.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    start = time.perf_counter()
    for epoch in range(1, config.epochs + 1):
        net.train()
        for idx in torch.randperm(len(z_tensor), generator=gen).split(config.batch_size):
            x_batch = x_tensor[idx].float()
            if headed is not None and owner_tensor is not None:
                x_batch, owner_batch = augment_with_owners(x_batch, owner_tensor[idx], gen, config.symmetries)
                v_batch, owner_hat = headed.heads(x_batch)
                assert owner_hat is not None  # headed.ownership_head: the head exists
                loss = ((z_tensor[idx] - v_batch) ** 2).mean()
                loss = loss + config.ownership_weight * ((owner_batch - owner_hat) ** 2).mean()
            else:
                loss = ((z_tensor[idx] - net(x_batch)) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
        record = {
            "epoch": epoch,
            "train_mse": mse(net, x_train, z_train),
            "test_mse": mse(net, x_test, z_test),
            "seconds": time.perf_counter() - start,
        }
        if z_val is not None and len(z_val):
            if x_val is None:
                raise ValueError("a validation set needs both x_val and z_val")
            record["val_mse"] = mse(net, x_val, z_val)
            if record["val_mse"] < best[0]:
                best = (record["val_mse"], {key: value.detach().clone() for key, value in net.state_dict().items()})
        if epoch == config.epochs and best[1] is not None:
            net.load_state_dict(best[1])
        yield record


def clustered_mse(net: nn.Module, planes: np.ndarray, z: np.ndarray, game: np.ndarray, batch_size: int = 1024) -> dict:
    """MSE with a 95% CI from the game-clustered standard error.

    Positions of one game share its outcome, so their squared errors e_j are
    not independent; with G games, S_g the sum of e_j over game g, n_g its
    positions and m the mean over all n positions, the cluster-robust standard
    error of m is  sqrt(G / (G - 1) * sum_g (S_g - m n_g)^2) / n  (NaN for G = 1).
    """
    v = predict(net, planes, batch_size).astype(np.float64)
    return clustered_mean((np.asarray(z, np.float64) - v) ** 2, game)


def clustered_mean(values: np.ndarray, game: np.ndarray) -> dict:
    """Mean of per-position terms with a 95% CI from the game-clustered standard error (``clustered_mse``)."""
    err = np.asarray(values, dtype=np.float64)
    if len(err) == 0:
        raise ValueError("no positions to average")
    mean = float(err.mean())
    games, inv = np.unique(game, return_inverse=True)
    g = len(games)
    sums = np.bincount(inv, weights=err)
    sizes = np.bincount(inv).astype(np.float64)
    std_error = (
        float(np.sqrt(g / max(1, g - 1) * np.sum((sums - mean * sizes) ** 2)) / len(err)) if g > 1 else float("nan")
    )
    return {
        "value": mean,
        "lo": mean - 1.96 * std_error,
        "hi": mean + 1.96 * std_error,
        "se": std_error,
        "positions": len(err),
        "games": g,
    }


def constant_predictor(z_train: np.ndarray) -> float:
    """The best constant v = c on the training outcomes: argmin_c mean (z - c)^2 = mean z."""
    if len(z_train) == 0:
        raise ValueError("need training outcomes")
    return float(np.mean(np.asarray(z_train, np.float64)))
