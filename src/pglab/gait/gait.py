"""The 12-parameter trot of Kohl & Stone (2004), mapped to joint targets.

Parameters theta (lecture §9.5.1, in this order; SI units: m, s):

    0 front_locus_height   1 front_locus_x   2 front_locus_y
    3 rear_locus_height    4 rear_locus_x    5 rear_locus_y
    6 locus_length         7 skew_multiplier
    8 front_body_height    9 rear_body_height
    10 cycle_time          11 ground_fraction

Each foot moves on a half-ellipse in its hip frame: with phase
phi = (t / T + o_leg) mod 1 (trot: o = 0 for FL, RR and 1/2 for FR, RL),
beta = ground_fraction, L = locus_length, h = locus height of the leg's pair,

    ground (phi < beta):  u = phi / beta,            dx = L/2 - L u,       lift = 0
    air    (phi >= beta): u = (phi - beta)/(1-beta), dx = -L/2 cos(pi u),  lift = h sin(pi u)

and the target is p = (x_c + dx + skew * lift, side * y_c, -H + lift) where
(x_c, y_c) is the pair's locus offset (y measured outwards), H its body
height (hip above the foot-centre ground line) and side = +1 left, -1 right.
The skew multiplier shears the locus: the foot reaches forward as it lifts.
A foot on the ground moves back by L in beta*T, so a rigid, slip-free trot
walks at L / (beta T); the simulated robot slips, pitches and bounces.

Targets go through analytic inverse kinematics (kinematics.py).  `amplitude`
scales L and h (0 = stand on the locus centres), which lets an evaluation
start from standing and ramp the gait up.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pglab.gait.kinematics import inverse_kinematics
from pglab.gait.model import LEGS, AiboGeometry

PARAM_NAMES = (
    "front_locus_height",
    "front_locus_x",
    "front_locus_y",
    "rear_locus_height",
    "rear_locus_x",
    "rear_locus_y",
    "locus_length",
    "skew_multiplier",
    "front_body_height",
    "rear_body_height",
    "cycle_time",
    "ground_fraction",
)
"""The lecture's 12 gait parameters, in theta's order."""

N_PARAMS = len(PARAM_NAMES)

LOWER = np.array([0.004, -0.04, -0.02, 0.004, -0.04, -0.02, 0.0, -1.0, 0.07, 0.07, 0.25, 0.35])
"""Lower bounds of theta."""
UPPER = np.array([0.040, 0.04, 0.04, 0.040, 0.04, 0.04, 0.10, 1.0, 0.135, 0.135, 1.0, 0.85])
"""Upper bounds of theta."""

START_THETA = np.array([0.012, 0.0, 0.0, 0.012, 0.0, 0.0, 0.025, 0.0, 0.10, 0.10, 0.6, 0.6])
"""A slow, stable start gait (a hand-tuned walk, like the paper's start)."""

EPSILON = np.array([0.002, 0.004, 0.003, 0.002, 0.004, 0.003, 0.005, 0.1, 0.004, 0.004, 0.04, 0.03])
"""Per-parameter perturbation sizes epsilon_i (about 5% of each range)."""

PHASE_OFFSET = {"FL": 0.0, "RR": 0.0, "FR": 0.5, "RL": 0.5}
"""Trot: diagonal legs in phase."""


@dataclass(frozen=True)
class GaitParams:
    """theta unpacked by name (broadcast over any leading batch shape)."""

    theta: np.ndarray

    def __getattr__(self, name: str) -> np.ndarray:
        if name in PARAM_NAMES:
            return self.theta[..., PARAM_NAMES.index(name)]
        raise AttributeError(name)


def check_theta(theta: np.ndarray) -> np.ndarray:
    """theta as a float array [n, 12]; ValueError on the wrong shape or NaN."""
    theta = np.asarray(theta, dtype=float)
    if theta.ndim == 1:
        theta = theta[None]
    if theta.ndim != 2 or theta.shape[1] != N_PARAMS:
        raise ValueError(f"theta must have shape [n, {N_PARAMS}] or [{N_PARAMS}], got {theta.shape}")
    if not np.all(np.isfinite(theta)):
        raise ValueError("theta contains NaN or inf")
    return theta


def clip_theta(theta: np.ndarray) -> np.ndarray:
    """Project theta onto the box [LOWER, UPPER]."""
    return np.clip(check_theta(theta), LOWER, UPPER)


def foot_targets(theta: np.ndarray, t: np.ndarray, amplitude: np.ndarray | float = 1.0) -> np.ndarray:
    """Foot-centre targets in each hip frame.

    Args:
        theta: [n, 12] gait parameters (clipped to the bounds).
        t: [T] times (s).
        amplitude: scale of L and h, broadcastable to [T] (0 = stand).
    Returns:
        [n, T, 4, 3] targets for legs in `LEGS` order.
    """
    g = GaitParams(clip_theta(theta)[:, None, :])
    t = np.asarray(t, dtype=float)[None, :]
    amp = np.broadcast_to(np.asarray(amplitude, dtype=float), t.shape[1:])[None, :]
    beta = g.ground_fraction
    length = g.locus_length * amp
    out = np.empty((g.theta.shape[0], t.shape[1], len(LEGS), 3))
    for k, leg in enumerate(LEGS):
        front = leg[0] == "F"
        locus_height = (g.front_locus_height if front else g.rear_locus_height) * amp
        locus_x = g.front_locus_x if front else g.rear_locus_x
        locus_y = g.front_locus_y if front else g.rear_locus_y
        body_h = g.front_body_height if front else g.rear_body_height
        side = 1.0 if leg[1] == "L" else -1.0
        phi = np.mod(t / g.cycle_time + PHASE_OFFSET[leg], 1.0)
        on_ground = phi < beta
        u_ground = phi / beta
        u_air = np.clip((phi - beta) / (1.0 - beta), 0.0, 1.0)
        stride_x = np.where(on_ground, length / 2 - length * u_ground, -length / 2 * np.cos(np.pi * u_air))
        lift = np.where(on_ground, 0.0, locus_height * np.sin(np.pi * u_air))
        out[..., k, 0] = locus_x + stride_x + g.skew_multiplier * lift
        out[..., k, 1] = side * locus_y
        out[..., k, 2] = -body_h + lift
    return out


def joint_targets(
    theta: np.ndarray,
    t: np.ndarray,
    geometry: AiboGeometry | None = None,
    amplitude: np.ndarray | float = 1.0,
) -> np.ndarray:
    """Servo targets [n, T, 12] (legs in `LEGS` order, joints rotator/abductor/knee)."""
    geo = geometry or AiboGeometry()
    p = foot_targets(theta, t, amplitude)
    sign = np.array([geo.knee_sign(leg) for leg in LEGS])
    q = inverse_kinematics(p, geo.upper_leg, geo.lower_leg, sign[None, None, :])
    return q.reshape(q.shape[0], q.shape[1], 3 * len(LEGS))


def nominal_speed(theta: np.ndarray) -> np.ndarray:
    """Slip-free trot speed L / (beta T) in mm/s, a sanity reference."""
    g = GaitParams(clip_theta(theta))
    return 1000.0 * g.locus_length / (g.ground_fraction * g.cycle_time)
