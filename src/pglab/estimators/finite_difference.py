"""Finite-difference gradient estimators (lecture §9.2.1 and §9.5.1).

Every estimator works on a *batched* objective

    J(thetas: Tensor[n, d]) -> Tensor[n]

that returns one (possibly noisy, unbiased) estimate Ĵ per row, so all the
perturbed policies of one estimate can be evaluated in parallel.  Nothing
here knows what J is: a rollout return, an exact tabular J, a robot's speed.
Randomness (directions, perturbation signs) comes from the torch.Generator
passed in; the noise of Ĵ itself lives inside J.

Each function returns an `FDEstimate`: the gradient estimate ĝ ≈ ∇J(θ), the
number of rows J was evaluated on (`evaluations`), and method-specific
extras (e.g. the value estimate Ĵ(θ), Kohl & Stone's A vector).

Error of the noiseless estimates (Taylor; used by the tests):
    forward   ĝ_i - ∂_i J = (δ_i / 2) ∂²_i J(ξ)            = O(δ)
    central   ĝ_i - ∂_i J = (δ_i² / 6) ∂³_i J(ξ)           = O(δ²)
    lstsq     ĝ - ∇J = [ΔΘ]⁺ r,  r_k = ½ Δθ_kᵀ ∇²J(ξ_k) Δθ_k = O(δ)
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import torch
from torch import Tensor

Objective = Callable[[Tensor], Tensor]
"""J(thetas[n, d]) -> values[n]."""


class FDEstimate(NamedTuple):
    """A finite-difference estimate of ∇J(θ)."""

    gradient: Tensor
    """ĝ [d]."""
    evaluations: int
    """Rows of J evaluated (policies run)."""
    value: Tensor | None = None
    """Ĵ(θ) where the method estimates it, else None."""
    extras: dict | None = None
    """Method-specific quantities (see each function)."""


def _check_theta(theta: Tensor, batch: bool = False) -> Tensor:
    ndims = (1, 2) if batch else (1,)
    if not isinstance(theta, Tensor) or theta.ndim not in ndims or theta.numel() == 0:
        what = "a non-empty 1-D tensor" + (" or a [K, d] batch" if batch else "")
        raise ValueError(f"theta must be {what}, got {getattr(theta, 'shape', type(theta))}")
    if not torch.is_floating_point(theta):
        raise ValueError(f"theta must be floating point, got {theta.dtype}")
    return theta


def _per_coordinate(step: float | Tensor, theta: Tensor, name: str) -> Tensor:
    """A positive step per coordinate [d] from a scalar or a [d] tensor."""
    s = torch.as_tensor(step, dtype=theta.dtype, device=theta.device)
    if s.ndim == 0:
        s = s.expand(theta.shape[0]).clone()
    if s.shape != theta.shape:
        raise ValueError(f"{name} must be a scalar or have shape {tuple(theta.shape)}, got {tuple(s.shape)}")
    if not torch.all(s > 0):
        raise ValueError(f"{name} must be > 0 in every coordinate, got {s.tolist()}")
    return s


def _call(J: Objective, thetas: Tensor) -> Tensor:
    values = torch.as_tensor(J(thetas))
    if values.shape != (thetas.shape[0],):
        raise ValueError(
            f"J must return shape ({thetas.shape[0]},) for {thetas.shape[0]} rows, got {tuple(values.shape)}"
        )
    return values.to(thetas.dtype)


def fd_forward(J: Objective, theta: Tensor, delta: float | Tensor) -> FDEstimate:
    """Forward differences, one coordinate at a time:

        ∂J/∂θ_i ≈ (Ĵ(θ + δ_i e_i) - Ĵ(θ)) / δ_i.

    Args:
        J: batched objective.
        theta: [d] point, or a [K, d] batch of points estimated in one call of J
            (the perturbations do not depend on chance, so K estimates batch freely).
        delta: δ (scalar or per-coordinate [d], > 0).
    Returns:
        ĝ [d] (or [K, d]); d + 1 evaluations per point; value = Ĵ(θ).
    """
    theta = _check_theta(theta, batch=True)
    points = theta.reshape(-1, theta.shape[-1])  # [K, d]
    delta = _per_coordinate(delta, points[0], "delta")
    K, dim = points.shape
    rows = torch.cat([points[:, None], points[:, None] + torch.diag(delta)], 1)  # [K, d + 1, d]
    values = _call(J, rows.reshape(-1, dim)).reshape(K, dim + 1)
    g = (values[:, 1:] - values[:, :1]) / delta
    return FDEstimate(g.reshape(theta.shape), dim + 1, values[:, 0].reshape(theta.shape[:-1]))


def fd_central(J: Objective, theta: Tensor, delta: float | Tensor) -> FDEstimate:
    """Central (symmetric) differences:

        ∂J/∂θ_i ≈ (Ĵ(θ + δ_i e_i) - Ĵ(θ - δ_i e_i)) / (2 δ_i).

    theta is a [d] point or a [K, d] batch of points (one call of J for all).

    Returns:
        ĝ [d] (or [K, d]); 2d evaluations per point.
    """
    theta = _check_theta(theta, batch=True)
    points = theta.reshape(-1, theta.shape[-1])  # [K, d]
    delta = _per_coordinate(delta, points[0], "delta")
    K, dim = points.shape
    step = torch.diag(delta)
    rows = torch.cat([points[:, None] + step, points[:, None] - step], 1)  # [K, 2d, d]
    values = _call(J, rows.reshape(-1, dim)).reshape(K, 2 * dim)
    g = (values[:, :dim] - values[:, dim:]) / (2 * delta)
    return FDEstimate(g.reshape(theta.shape), 2 * dim)


def random_directions(n: int, d: int, generator: torch.Generator | None, dtype=torch.float64) -> Tensor:
    """n directions u_k ~ N(0, I_d) [n, d]."""
    if n < 1 or d < 1:
        raise ValueError(f"need n >= 1 and d >= 1, got n={n}, d={d}")
    return torch.randn(n, d, generator=generator, dtype=dtype)


def fd_lstsq(
    J: Objective,
    theta: Tensor,
    delta: float | Tensor,
    n_directions: int,
    generator: torch.Generator | None = None,
    n_value: int = 1,
    directions: Tensor | None = None,
) -> FDEstimate:
    """Least squares over random directions, Ĵ(θ) from a separate estimate:

        Δθ_k = δ ⊙ u_k,   ΔJ_k = Ĵ(θ + Δθ_k) - Ĵ(θ),
        G = argmin_x Σ_k (ΔJ_k - Δθ_kᵀ x)² = ([ΔΘ]ᵀ[ΔΘ])⁻¹ [ΔΘ]ᵀ ΔJ,

    with Ĵ(θ) the mean of `n_value` evaluations at θ.

    Args:
        n_directions: number of perturbations (>= d for a unique solution).
        generator: draws u_k ~ N(0, I) unless `directions` [n, d] is given.
    Returns:
        ĝ [d]; n_directions + n_value evaluations; value = Ĵ(θ);
        extras: {"delta_theta": [ΔΘ]}.
    """
    theta = _check_theta(theta)
    delta = _per_coordinate(delta, theta, "delta")
    dim = theta.shape[0]
    if n_value < 1:
        raise ValueError(f"n_value must be >= 1, got {n_value}")
    u = _directions(directions, n_directions, dim, generator, theta)
    if u.shape[0] < dim:
        raise ValueError(f"fd_lstsq needs n_directions >= d = {dim}, got {u.shape[0]}")
    delta_theta = u * delta
    values = _call(J, torch.cat([theta[None].expand(n_value, dim), theta[None] + delta_theta]))
    j_theta = values[:n_value].mean()
    delta_j = values[n_value:] - j_theta
    g = _lstsq(delta_theta, delta_j)
    return FDEstimate(g, n_value + u.shape[0], j_theta, {"delta_theta": delta_theta})


def fd_lstsq_joint(
    J: Objective,
    theta: Tensor,
    delta: float | Tensor,
    n_directions: int,
    generator: torch.Generator | None = None,
    directions: Tensor | None = None,
) -> FDEstimate:
    """Least squares for [J(θ), ∇J(θ)] jointly (the lecture's last form):

        M = [1, [ΔΘ]],  z_k = Ĵ(θ + Δθ_k),  x = [J(θ), ∇J(θ)],
        x̂ = argmin_x ‖z - M x‖² = (MᵀM)⁻¹ Mᵀ z.

    Args:
        n_directions: number of perturbations (>= d + 1).
    Returns:
        ĝ = x̂[1:]; n_directions evaluations; value = x̂[0];
        extras: {"delta_theta": [ΔΘ]}.
    """
    theta = _check_theta(theta)
    delta = _per_coordinate(delta, theta, "delta")
    dim = theta.shape[0]
    u = _directions(directions, n_directions, dim, generator, theta)
    if u.shape[0] < dim + 1:
        raise ValueError(f"fd_lstsq_joint needs n_directions >= d + 1 = {dim + 1}, got {u.shape[0]}")
    delta_theta = u * delta
    z = _call(J, theta[None] + delta_theta)
    design = torch.cat([torch.ones(u.shape[0], 1, dtype=theta.dtype), delta_theta], dim=1)
    x = _lstsq(design, z)
    return FDEstimate(x[1:], u.shape[0], x[0], {"delta_theta": delta_theta})


def _lstsq(A: Tensor, b: Tensor) -> Tensor:
    """argmin_x ‖A x - b‖ by SVD (gelsd).

    MKL's default gelsy is not bitwise reproducible between calls on the same
    input, which would break exact resume of a search; gelsd is.
    """
    driver = "gelsd" if A.device.type == "cpu" else None
    return torch.linalg.lstsq(A, b[:, None], driver=driver).solution[:, 0]


def _directions(directions: Tensor | None, n: int, d: int, generator, theta: Tensor) -> Tensor:
    if directions is None:
        return random_directions(n, d, generator, theta.dtype)
    u = torch.as_tensor(directions, dtype=theta.dtype)
    if u.ndim != 2 or u.shape[1] != d:
        raise ValueError(f"directions must have shape [n, {d}], got {tuple(u.shape)}")
    return u


def kohl_stone_signs(n_policies: int, d: int, generator: torch.Generator | None) -> Tensor:
    """Perturbation signs z_ki uniform on {-1, 0, +1} [n_policies, d]."""
    if n_policies < 1 or d < 1:
        raise ValueError(f"need n_policies >= 1 and d >= 1, got {n_policies}, {d}")
    return torch.randint(0, 3, (n_policies, d), generator=generator).to(torch.float64) - 1.0


def fd_kohl_stone(
    J: Objective,
    theta: Tensor,
    epsilon: float | Tensor,
    n_policies: int = 15,
    generator: torch.Generator | None = None,
    signs: Tensor | None = None,
) -> FDEstimate:
    """Kohl & Stone's (2004) estimate (lecture §9.5.1).

    Policy k runs θ + z_k ⊙ ε with z_ki drawn uniformly from {-1, 0, +1}.
    For each coordinate i, the policies are split by z_ki into three groups
    with average scores avg_i(-ε_i), avg_i(0), avg_i(+ε_i), and

        A_i = 0                              if avg_i(0) is the largest,
        A_i = avg_i(+ε_i) - avg_i(-ε_i)      otherwise.

    The update (see `normalised_step`) is θ ← θ + η A / ‖A‖.  An empty group
    has no average: A_i = 0 when the +ε or the -ε group is empty (no
    contrast), and an empty 0-group cannot be "best".  To first order
    avg(+ε_i) - avg(-ε_i) ≈ 2 ε_i ∂J/∂θ_i, so the returned gradient is
    A_i / (2 ε_i).

    Args:
        J: batched objective.
        theta: [d] current policy parameters.
        epsilon: ε (scalar or per-parameter [d], > 0).
        n_policies: t, perturbed policies per estimate.
        generator: draws the signs unless `signs` [t, d] in {-1, 0, 1} is given.
    Returns:
        ĝ = A / (2ε) [d]; t evaluations; extras: {"A", "signs", "scores",
        "avg_minus", "avg_zero", "avg_plus"} (empty-group averages are NaN).
    """
    theta = _check_theta(theta)
    epsilon = _per_coordinate(epsilon, theta, "epsilon")
    dim = theta.shape[0]
    if signs is None:
        z = kohl_stone_signs(n_policies, dim, generator).to(theta.dtype)
    else:
        z = torch.as_tensor(signs, dtype=theta.dtype)
        if z.ndim != 2 or z.shape[1] != dim or not torch.all((z == -1) | (z == 0) | (z == 1)):
            raise ValueError(f"signs must be a [t, {dim}] tensor with entries in {{-1, 0, 1}}")
    scores = _call(J, theta[None] + z * epsilon)

    def group_mean(level: float) -> Tensor:
        mask = (z == level).to(theta.dtype)
        count = mask.sum(0)
        total = (mask * scores[:, None]).sum(0)
        return torch.where(count > 0, total / count.clamp(min=1), torch.full_like(count, float("nan")))

    avg_minus, avg_zero, avg_plus = group_mean(-1.0), group_mean(0.0), group_mean(1.0)
    contrast = avg_plus - avg_minus
    zero_best = (avg_zero > avg_plus) & (avg_zero > avg_minus)
    A = torch.where(zero_best | torch.isnan(contrast), torch.zeros_like(contrast), contrast)
    extras = {"A": A, "signs": z, "scores": scores, "avg_minus": avg_minus, "avg_zero": avg_zero, "avg_plus": avg_plus}
    return FDEstimate(A / (2 * epsilon), z.shape[0], None, extras)


def normalised_step(theta: Tensor, direction: Tensor, eta: float, scale: float | Tensor = 1.0) -> Tensor:
    """θ + η · scale ⊙ direction / ‖direction‖ (θ unchanged if direction = 0).

    With scale = 1 this is the lecture's θ ← θ + α A/‖A‖.  With scale = ε the
    step is taken in ε-units (coordinates θ_i / ε_i), which makes η
    meaningful when the parameters have different units.
    """
    theta = _check_theta(theta)
    if eta < 0:
        raise ValueError(f"eta must be >= 0, got {eta}")
    norm = torch.linalg.vector_norm(direction)
    if norm == 0:
        return theta.clone()
    return theta + eta * torch.as_tensor(scale, dtype=theta.dtype) * direction / norm


__all__ = [
    "FDEstimate",
    "Objective",
    "fd_central",
    "fd_forward",
    "fd_kohl_stone",
    "fd_lstsq",
    "fd_lstsq_joint",
    "kohl_stone_signs",
    "normalised_step",
    "random_directions",
]
