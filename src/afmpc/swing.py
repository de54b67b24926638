"""Swing leg: foothold policy (eq. 6g), swing trajectory, Cartesian PD mapped with J^T (eq. 15-16).

The swing trajectory is a Bezier curve from the lift-off point to the touchdown target: horizontal
motion is a cubic with zero velocity at both ends; height rises to an apex and comes down, each half
a cubic with zero end velocities, so the foot leaves and meets the ground at rest relative to it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from afmpc.errors import ConfigError


@dataclass(frozen=True)
class SwingConfig:
    """Swing-leg settings.

    Attributes:
        apex_m: swing height above the higher of lift-off and touchdown points [m].
        vertical_fraction: share of the swing at each end with vertical motion only.
        kp: Cartesian stiffness of eq. 16 (x, y, z) [N/m].
        kd: Cartesian damping of eq. 16 (x, y, z) [N s/m].
        kp_foot: stiffness keeping the foot (roll, pitch, yaw) level and heading along the course
            [N m/rad]; roll is not controllable with 5 joints and is left free. Yaw is stiffer: the
            Cartesian force of eq. 16 also turns the hip-yaw joint, and a leg that yaws during its
            swing throws the trunk's yaw.
        kd_foot: damping of the foot orientation (roll, pitch, yaw) [N m s/rad].
        feedback_gain_s: velocity feedback of the foothold policy [s] (robot.md: 0.03).
        descend_mps: speed at which a late foot keeps descending to find its stone [m/s].
    """

    apex_m: float = 0.10
    vertical_fraction: float = 0.25
    kp: tuple[float, float, float] = (700.0, 700.0, 700.0)
    kd: tuple[float, float, float] = (20.0, 20.0, 20.0)
    kp_foot: tuple[float, float, float] = (0.0, 8.0, 30.0)
    kd_foot: tuple[float, float, float] = (0.0, 0.3, 1.0)
    feedback_gain_s: float = 0.03
    descend_mps: float = 0.5

    def __post_init__(self) -> None:
        if not 0.0 < self.apex_m <= 0.3:
            raise ConfigError(f"swing apex_m must be in (0, 0.3] m, got {self.apex_m}")
        if not 0.0 <= self.vertical_fraction < 0.5:
            raise ConfigError(f"swing vertical_fraction must be in [0, 0.5), got {self.vertical_fraction}")
        if min(self.kp) < 0.0 or min(self.kd) < 0.0:
            raise ConfigError("swing gains must be non-negative")


def foothold(
    p_hip: np.ndarray,
    v: np.ndarray,
    v_des: np.ndarray,
    t_stance_s: float,
    t_stance_prev_s: float | None = None,
    feedback_gain_s: float = 0.03,
) -> np.ndarray:
    """Touchdown point (x, y) of the inverted-pendulum policy (eq. 6g plus velocity feedback).

    p = p_hip + (T_now + T_prev)/2 * v / 2 + k (v - v_des); with T_prev = T_now this is eq. 6g's
    p_hip + T_stance/2 * v. Only x and y are returned: the height comes from the terrain.
    """
    t_prev = t_stance_s if t_stance_prev_s is None else t_stance_prev_s
    v = np.asarray(v)[:2]
    return (
        np.asarray(p_hip)[:2]
        + 0.5 * (t_stance_s + t_prev) * v / 2.0
        + feedback_gain_s * (v - np.asarray(v_des)[:2])
    )


def _cubic(s: float) -> tuple[float, float, float]:
    """Smoothstep 3s^2 - 2s^3 (a cubic Bezier with control points 0, 0, 1, 1) and derivatives."""
    return 3 * s**2 - 2 * s**3, 6 * s - 6 * s**2, 6 - 12 * s


def swing_trajectory(
    p0: np.ndarray,
    p1: np.ndarray,
    duration_s: float,
    s: float,
    apex_m: float,
    vertical_fraction: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Foot position, velocity and acceleration at phase s in [0, 1] of a swing from p0 to p1.

    Args:
        p0: lift-off point (3,) [m]; p1: touchdown point (3,) [m].
        duration_s: swing duration [s].
        s: phase of the swing, clipped to [0, 1].
        apex_m: apex height above max(p0_z, p1_z) [m].
        vertical_fraction: share of the swing at each end during which the foot only rises (or
            descends), so that its toe clears the edge of the stone ahead; the horizontal motion
            happens in between.
    """
    s = min(max(s, 0.0), 1.0)
    T = duration_s
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    span = 1.0 - 2.0 * vertical_fraction
    sh = min(max((s - vertical_fraction) / span, 0.0), 1.0)
    b, db, ddb = _cubic(sh)
    p = p0 + (p1 - p0) * b
    v = (p1 - p0) * db / (T * span)
    a = (p1 - p0) * ddb / (T * span) ** 2
    top = max(p0[2], p1[2]) + apex_m
    if s < 0.5:
        z0, z1, sz = p0[2], top, 2.0 * s
    else:
        z0, z1, sz = top, p1[2], 2.0 * s - 1.0
    bz, dbz, ddbz = _cubic(sz)
    p[2] = z0 + (z1 - z0) * bz
    v[2] = (z1 - z0) * dbz * 2.0 / T
    a[2] = (z1 - z0) * ddbz * 4.0 / T**2
    return p, v, a


def swing_force(
    config: SwingConfig,
    p_des: np.ndarray,
    v_des: np.ndarray,
    p: np.ndarray,
    v: np.ndarray,
) -> np.ndarray:
    """Eq. 16: Cartesian PD force (3,) [N] on the swing foot."""
    return np.asarray(config.kp) * (p_des - p) + np.asarray(config.kd) * (v_des - v)
