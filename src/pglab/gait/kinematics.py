"""Analytic forward and inverse kinematics of one leg (vectorised, numpy).

Frame: the hip, axes of the torso (x forward, y left, z up).  With the joint
order of model.py (rotator q1 about y, abductor q2 about x, knee q3 about y)

    v = (0, 0, -l1) + R_y(q3) (0, 0, -l2) = (-l2 sin q3, 0, -(l1 + l2 cos q3))
    p = R_y(q1) R_x(q2) v,

where R_y(q)(x, y, z) = (x cos q + z sin q, y, -x sin q + z cos q) and
R_x(q)(x, y, z) = (x, y cos q - z sin q, y sin q + z cos q), MuJoCo's
right-handed hinge convention.

Inverse kinematics, solved in reverse order:

    knee:     |p|^2 = l1^2 + l2^2 + 2 l1 l2 cos q3
              -> q3 = s * arccos((|p|^2 - l1^2 - l2^2) / (2 l1 l2)),  s = knee sign
    abductor: R_x keeps |(y, z)| = h := l1 + l2 cos q3 and p_y = h sin q2
              -> q2 = arcsin(p_y / h)
    rotator:  with w = R_x(q2) v, R_y(q1) rotates (w_z, w_x) into (p_z, p_x)
              -> q1 = atan2(p_x, p_z) - atan2(w_x, w_z).

Unreachable targets are projected onto the workspace (|p| clipped to
[|l1 - l2|, l1 + l2] with a margin, |p_y| < h), so a gait never yields NaN.
"""

from __future__ import annotations

import numpy as np

_MARGIN = 1e-4


def forward_kinematics(q: np.ndarray, l1: float, l2: float) -> np.ndarray:
    """Foot centre relative to the hip for joint angles q[..., 3] = (q1, q2, q3)."""
    q = np.asarray(q, dtype=float)
    if q.shape[-1] != 3:
        raise ValueError(f"q must have a trailing dimension of 3, got shape {q.shape}")
    q_rotator, q_abductor, q_knee = q[..., 0], q[..., 1], q[..., 2]
    v_x = -l2 * np.sin(q_knee)
    v_z = -(l1 + l2 * np.cos(q_knee))
    w_x, w_y, w_z = v_x, -v_z * np.sin(q_abductor), v_z * np.cos(q_abductor)
    p_x = w_x * np.cos(q_rotator) + w_z * np.sin(q_rotator)
    p_z = -w_x * np.sin(q_rotator) + w_z * np.cos(q_rotator)
    return np.stack([p_x, w_y, p_z], axis=-1)


def inverse_kinematics(p: np.ndarray, l1: float, l2: float, knee_sign: float | np.ndarray) -> np.ndarray:
    """Joint angles (q1, q2, q3) placing the foot centre at p[..., 3] (hip frame).

    Args:
        p: foot targets relative to the hip, trailing dimension 3.
        l1, l2: upper and lower leg lengths.
        knee_sign: +1 or -1 (broadcastable to p[..., 0]); picks the knee branch.
    Returns:
        q[..., 3].  FK(IK(p)) = p for every reachable p with h > |p_y|.
    """
    p = np.asarray(p, dtype=float)
    if p.shape[-1] != 3:
        raise ValueError(f"p must have a trailing dimension of 3, got shape {p.shape}")
    if l1 <= 0 or l2 <= 0:
        raise ValueError(f"leg lengths must be positive, got l1={l1}, l2={l2}")
    r = np.linalg.norm(p, axis=-1)
    r_min, r_max = abs(l1 - l2) + _MARGIN, l1 + l2 - _MARGIN
    scale = np.where(r > 0, np.clip(r, r_min, r_max) / np.maximum(r, 1e-12), 1.0)
    p = p * scale[..., None]
    r_squared = np.clip(r, r_min, r_max) ** 2
    cos_q3 = np.clip((r_squared - l1**2 - l2**2) / (2 * l1 * l2), -1.0, 1.0)
    q_knee = np.asarray(knee_sign, dtype=float) * np.arccos(cos_q3)
    yz_radius = l1 + l2 * np.cos(q_knee)
    q_abductor = np.arcsin(np.clip(p[..., 1] / yz_radius, -1.0 + 1e-9, 1.0 - 1e-9))
    w_x = -l2 * np.sin(q_knee)
    w_z = -yz_radius * np.cos(q_abductor)
    q_rotator = np.arctan2(p[..., 0], p[..., 2]) - np.arctan2(w_x, w_z)
    q_rotator = (q_rotator + np.pi) % (2 * np.pi) - np.pi
    return np.stack([q_rotator, q_abductor, q_knee], axis=-1)
