"""Swing leg: foothold policy (eq. 6g), swing trajectory, Cartesian PD mapped with J^T (eq. 15-16).

The swing trajectory goes from the lift-off point to the touchdown target: the horizontal motion is
one segment over the middle of the swing; the height rises to the apex, holds it and comes down, each
segment a smoothstep (cubic) or smootherstep (quintic) with zero end velocities, so the foot leaves
and meets the ground at rest relative to it. The default (quintic, apex reached at s = 0.4 and kept
until s = 0.6, at least 0.05 m above the nominal top) lifts the foot over the unknown +-5 cm stone
between lift-off and touchdown early in the swing, when the toe is still near the stone it leaves.

On a course whose nominal map the controller knows, :func:`afmpc.clearance.clearance_shape` can
pick each swing's apex and the phases at which the foot reaches and leaves it from the stones in its
way instead: the sole's toe and heel points keep a margin above the highest top (nominal + unknown
error) of every stone they pass over while the foot moves forward, with the gentlest vertical motion.
"""

from __future__ import annotations

import math

import numpy as np

from afmpc.errors import ConfigError
from afmpc.swing_config import SwingConfig  # also imported from here, beside the functions it sets
from afmpc.terrain import Terrain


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
    half = 0.5 * (t_stance_s + t_prev)
    # x and y on Python floats, each with the operations (and so the rounding) of the array
    # expression p + half v / 2 + k (v - v_des), at a fraction of its per-call cost (every tick)
    return np.array([p + half * vi / 2.0 + feedback_gain_s * (vi - vd)
                     for p, vi, vd in zip(_xy(p_hip), _xy(v), _xy(v_des), strict=True)])


def _xy(a: np.ndarray) -> list[float]:
    """The first two entries of a vector as Python floats."""
    return np.asarray(a, float)[:2].tolist()


#: Peak |second derivative| of the unit smootherstep (quintic) and smoothstep (cubic) segments.
PEAK_ACCELERATION = {True: 10.0 / np.sqrt(3.0), False: 6.0}
#: Smallest vertical-only share a swing keeps (liftoff_back_m moves the foot back in it).
MIN_VERTICAL_FRACTION = 0.05


def vertical_fraction_for(
    distance_m: float,
    duration_s: float,
    vertical_fraction: float,
    accel_max_mps2: float,
    quintic: bool = True,
) -> float:
    """The largest vertical-only share <= ``vertical_fraction`` at which the horizontal segment of a
    swing over ``distance_m`` in ``duration_s`` peaks at no more than ``accel_max_mps2``:
    peak = c D / ((1 - 2 f) T)^2 with c = 5.77 (quintic) or 6 (cubic)."""
    h = np.sqrt(PEAK_ACCELERATION[quintic] * max(distance_m, 0.0) / accel_max_mps2) / max(duration_s, 1e-6)
    return float(np.clip(0.5 * (1.0 - h), MIN_VERTICAL_FRACTION, vertical_fraction))


def swing_shape(config: SwingConfig, distance_m: float, duration_s: float) -> tuple[float, float, float]:
    """(vertical_fraction, rise_end, descend_start) of a swing over ``distance_m`` lasting
    ``duration_s``: the config's, except that a swing longer than ``config.shape_period_s`` keeps
    the durations [s] its vertical-only, rising and descending parts have in a swing of that period
    (the horizontal travel gets the extra time), and the vertical-only share shrinks to keep the
    horizontal acceleration within ``accel_max_mps2`` (:func:`vertical_fraction_for`)."""
    scale = _shape_scale(config, duration_s)
    vf = config.vertical_fraction * scale
    if config.accel_max_mps2 is not None:
        vf = vertical_fraction_for(distance_m, duration_s, vf, config.accel_max_mps2, config.quintic)
    return vf, config.rise_end * scale, 1.0 - (1.0 - config.descend_start) * scale


def _shape_scale(config: SwingConfig, duration_s: float) -> float:
    """How much of its duration a swing's vertical-only, rising and descending shares scale by
    (``shape_period_s``: a long swing keeps the absolute times of a swing of that period)."""
    if config.shape_period_s is not None and duration_s > config.shape_period_s:
        return config.shape_period_s / duration_s
    return 1.0


def liftoff_duration(
    config: SwingConfig,
    distance_m: float,
    t_start_s: float,
    t_lift_s: float,
    t_end_s: float,
    longest_s: float | None = None,
) -> float | None:
    """The duration [s] of a swing timed from its lift-off at ``t_lift_s`` to its step's end (the
    step spans ``t_start_s``-``t_end_s``); None: by the step (the option off, a lift-off within the
    step-timed swing's vertical-only share, no time left, or too short, :func:`swing_fits`). With
    ``config.liftoff_extends`` and ``longest_s`` (the longest the swing may last from its lift-off), a
    swing that would have fitted its whole step but is too short to fit from its lift-off gets the
    shortest duration that fits instead (None if none up to ``longest_s`` does): the step is to be
    lengthened to it. (A swing that does not fit even its whole step, as the 0.1 s steps of
    1.5-2.0 m/s, keeps its step's clock.)"""
    step_s, duration = t_end_s - t_start_s, t_end_s - t_lift_s
    if not config.from_liftoff or step_s <= 0.0:
        return None
    if (t_lift_s - t_start_s) / step_s <= swing_shape(config, distance_m, step_s)[0]:
        return None
    if duration > 0.0 and swing_fits(config, distance_m, duration):
        return duration
    if config.liftoff_extends and longest_s is not None and swing_fits(config, distance_m, step_s):
        return shortest_fitting_s(config, distance_m, max(duration, 0.0), longest_s)
    return None


def shortest_fitting_s(config: SwingConfig, distance_m: float, lo_s: float, hi_s: float) -> float | None:
    """The shortest duration in [lo_s, hi_s] [s] in which a swing over ``distance_m`` fits
    (:func:`swing_fits`, monotone in the duration), to 0.1 ms; None if it does not fit in hi_s."""
    if hi_s <= 0.0 or not swing_fits(config, distance_m, hi_s):
        return None
    while hi_s - lo_s > 1e-4:  # bisection: a few dozen cheap tests, once per swing
        mid = 0.5 * (lo_s + hi_s)
        lo_s, hi_s = (lo_s, mid) if swing_fits(config, distance_m, mid) else (mid, hi_s)
    return hi_s


def swing_fits(config: SwingConfig, distance_m: float, duration_s: float) -> bool:
    """Whether a swing over ``distance_m`` in ``duration_s`` keeps its vertical-only share within
    ``accel_max_mps2`` (:func:`swing_shape` need not shrink it to keep the leg's acceleration)."""
    if config.accel_max_mps2 is None:
        return True
    vf = config.vertical_fraction * _shape_scale(config, duration_s)
    bound = vertical_fraction_for(distance_m, duration_s, vf, config.accel_max_mps2, config.quintic)
    return bound >= vf


def smoothstep(s: float) -> tuple[float, float, float]:
    """Smoothstep 3s^2 - 2s^3 (a cubic Bezier with control points 0, 0, 1, 1) and derivatives."""
    return 3 * s**2 - 2 * s**3, 6 * s - 6 * s**2, 6 - 12 * s


def smootherstep(s: float) -> tuple[float, float, float]:
    """Smootherstep 6s^5 - 15s^4 + 10s^3 (zero velocity and acceleration at both ends) and derivatives."""
    return (
        s**3 * (10 - 15 * s + 6 * s**2),
        30 * s**2 * (1 - s) ** 2,
        60 * s * (1 - s) * (1 - 2 * s),
    )


def _profile(a: float, b: float, s: float, T: float, step) -> tuple[float, float, float, float]:
    """The ``step`` profile of a segment from phase a to phase b at phase s (flat outside):
    (f, df, ddf, w) with w its duration [s]."""
    u = (s - a) / (b - a)
    if not 0.0 < u < 1.0:  # at rest outside (a smoothstep's end acceleration is not 0)
        return (0.0 if u <= 0.0 else 1.0), 0.0, 0.0, T * (b - a)
    f, df, ddf = step(u)
    return f, df, ddf, T * (b - a)


def _on(x0: float, x1: float, profile: tuple[float, float, float, float]) -> tuple[float, float, float]:
    """Position, velocity and acceleration going from x0 to x1 along a segment's profile."""
    f, df, ddf, w = profile
    return x0 + (x1 - x0) * f, (x1 - x0) * df / w, (x1 - x0) * ddf / w**2


def _segment(x0: float, x1: float, a: float, b: float, s: float, T: float, step) -> tuple[float, ...]:
    """x(s) going from x0 at phase a to x1 at phase b with the ``step`` profile (flat outside)."""
    return _on(x0, x1, _profile(a, b, s, T, step))


def swing_trajectory(
    p0: np.ndarray,
    p1: np.ndarray,
    duration_s: float,
    s: float,
    apex_m: float,
    vertical_fraction: float = 0.0,
    rise_end: float = 0.5,
    descend_start: float = 0.5,
    quintic: bool = False,
    clear_z: float = -np.inf,
    back_m: float = 0.0,
    band_m: float = 0.0,
    band_s: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Foot position, velocity and acceleration at phase s in [0, 1] of a swing from p0 to p1.

    Args:
        p0: lift-off point (3,) [m]; p1: touchdown point (3,) [m].
        duration_s: swing duration [s].
        s: phase of the swing, clipped to [0, 1].
        apex_m: apex height above max(p0_z, p1_z, clear_z) [m].
        vertical_fraction: share of the swing at each end during which the foot only rises (or
            descends), so that its toe clears the edge of the stone ahead; the horizontal motion
            happens in between.
        rise_end: phase at which the foot reaches the apex height; descend_start: phase at which it
            leaves it (the foot holds the apex height in between). 0.5 and 0.5: one apex at mid-swing.
        quintic: smootherstep instead of smoothstep for every segment, so that the acceleration is
            continuous (zero at the ends of each segment) and can be fed forward.
        clear_z: lowest apex base [m], e.g. the highest top an unknown stone in between may have.
        back_m: while the foot only rises, it also moves this far back, against the direction
            from p0 to p1 [m] (needs vertical_fraction > 0), and the horizontal motion starts
            from there.
        band_m, band_s: the descent's last ``band_s`` seconds cross [p1_z, p1_z + band_m] at the
            constant speed band_m / band_s, after a cubic from rest at the apex that ends at that
            speed (position and velocity continuous); 0: one smootherstep (or smoothstep) down
            to p1_z, at rest there (:class:`SwingConfig`'s ``touchdown_band_m``).
    """
    if back_m > 0.0 and vertical_fraction <= 0.0:
        raise ConfigError("a swing's back_m needs a vertical_fraction > 0")
    # Evaluated on Python floats (the controller calls this every tick: numpy's per-element
    # overhead was most of its 35 us); each operation is the one the array version rounded.
    s = min(max(s, 0.0), 1.0)
    T = duration_s
    step = smootherstep if quintic else smoothstep
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    x0, x1 = p0.tolist(), p1.tolist()
    start = x0[:2]  # lift-off point moved back against the direction of travel
    if back_m > 0.0:
        d = p1[:2] - p0[:2]
        n = math.sqrt(d.dot(d))  # np.linalg.norm's own sum and root
        if n > 1e-9:
            c = back_m / n
            start = [x0[i] - c * float(d[i]) for i in range(2)]
    lo, hi = vertical_fraction, 1.0 - vertical_fraction
    # x and y move on the same segment: its profile is evaluated once for both
    if back_m > 0.0 and s < lo:
        prof = _profile(0.0, lo, s, T, step)
        xy = [_on(x0[i], start[i], prof) for i in range(2)]
    else:
        prof = _profile(lo, hi, s, T, step)
        xy = [_on(start[i], x1[i], prof) for i in range(2)]
    top = max(x0[2], x1[2], clear_z) + apex_m
    if s < 0.5 * (rise_end + descend_start):
        z = _segment(x0[2], top, 0.0, rise_end, s, T, step)
    elif band_m > 0.0 and band_s > 0.0:
        z = _banded_descent(top, x1[2], (s - descend_start) * T, (1.0 - descend_start) * T, band_m, band_s)
    else:
        z = _segment(top, x1[2], descend_start, 1.0, s, T, step)
    out = np.array([xy[0], xy[1], z]).T  # rows: position, velocity, acceleration
    return out[0], out[1], out[2]


def touchdown_band_s(config: SwingConfig, duration_s: float, descend_start: float) -> float:
    """Time [s] a swing of ``duration_s`` descending from phase ``descend_start`` spends crossing
    the touchdown band (:class:`SwingConfig`): at ``descend_mps``, within its share of the descent."""
    if config.touchdown_band_m <= 0.0:
        return 0.0
    descent_s = (1.0 - descend_start) * duration_s
    share_s = config.touchdown_band_share * descent_s
    if config.descend_mps <= 0.0:  # a late foot that does not search: the share alone
        return share_s
    return min(config.touchdown_band_m / config.descend_mps, share_s)


def _banded_descent(
    top: float, z1: float, t: float, descent_s: float, band_m: float, band_s: float
) -> tuple[float, float, float]:
    """z, dz/dt, d2z/dt2 ``t`` [s] into a descent of ``descent_s`` from ``top`` that ends crossing
    [z1, z1 + band_m] in ``band_s`` at constant speed (see :func:`swing_trajectory`)."""
    v = band_m / band_s
    w = descent_s - band_s
    if t <= 0.0:  # not descending yet: at rest at the top
        return top, 0.0, 0.0
    if t >= w:
        return z1 + band_m - v * (t - w), -v, 0.0
    # cubic Hermite from (top, rest) to (z1 + band_m, -v) over w
    u = max(t, 0.0) / w
    d, m = z1 + band_m - top, -v * w
    z = top + d * (3.0 * u**2 - 2.0 * u**3) + m * (u**3 - u**2)
    dz = (d * (6.0 * u - 6.0 * u**2) + m * (3.0 * u**2 - 2.0 * u)) / w
    ddz = (d * (6.0 - 12.0 * u) + m * (6.0 * u - 2.0)) / w**2
    return z, dz, ddz


def swing_force(
    config: SwingConfig,
    p_des: np.ndarray,
    v_des: np.ndarray,
    p: np.ndarray,
    v: np.ndarray,
    apparent_mass_kg: np.ndarray | None = None,
) -> np.ndarray:
    """Eq. 16: Cartesian PD force (3,) [N] on the swing foot; K_D from ``config.damping_ratio`` and
    the sole's apparent mass (3,) along x, y, z (:func:`afmpc.model.apparent_mass`), else ``kd``."""
    kp, kd, _, _ = config.gains
    if config.damping_ratio is not None:
        if apparent_mass_kg is None:
            raise ConfigError("swing damping_ratio needs the sole's apparent mass")
        kd = 2.0 * config.damping_ratio * np.sqrt(kp * apparent_mass_kg)
    return kp * (p_des - p) + kd * (v_des - v)


#: Height a gated landing keeps above the highest top its stone may have [m] (the capsule sole).
LANDING_GATE_MARGIN_M = 0.01


def landing_gate(p1: np.ndarray, nominal: Terrain, config: SwingConfig) -> tuple[float, float] | None:
    """The gate of a swing landing at ``p1`` (:attr:`SwingConfig.landing_gate`): (x the toe must
    pass, the height the reference keeps until then) [m], from the stone of ``nominal`` under
    ``p1``: its nominal rear edge + ``clear_x_m``, and the highest top it may have + 1 cm (a
    platform's top is known; a stepping stone's may be ``touchdown_band_m`` higher). None: no
    stone under ``p1``. Once per swing: the foothold moves only within its stone."""
    i = nominal.stone_under(float(p1[0]), float(p1[1]))
    if i is None:
        return None
    stone = nominal.stones[i]
    stepping = 0 < i < len(nominal.stones) - 1
    floor = stone.top + (config.touchdown_band_m if stepping else 0.0) + LANDING_GATE_MARGIN_M
    return stone.x_min + config.clear_x_m, floor


def gate_landing(
    ref: tuple[np.ndarray, np.ndarray, np.ndarray], gate: tuple[float, float] | None, toe_x_m: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A swing's reference (position, velocity, acceleration) held at the gate's height while the
    foot's toe, at ``toe_x_m``, is short of the gate's x (:func:`landing_gate`); the reference
    itself otherwise."""
    if gate is None or toe_x_m >= gate[0] or ref[0][2] >= gate[1]:
        return ref
    p, v, a = ref[0].copy(), ref[1].copy(), ref[2].copy()
    p[2], v[2], a[2] = gate[1], max(float(v[2]), 0.0), 0.0
    return p, v, a
