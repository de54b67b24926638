"""Swing paths clear of the stones: toe and heel points over the nominal map's edges.

On a course whose nominal map the controller knows, :func:`clearance_shape` picks each swing's apex
and the phases at which the foot reaches and leaves it from the stones in its way (see
:class:`afmpc.swing.SwingConfig`'s ``clearance``), instead of :func:`afmpc.swing.swing_shape`'s rule.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from afmpc.swing import PEAK_ACCELERATION, SwingConfig, smootherstep, smoothstep
from afmpc.terrain import Terrain


@dataclass(frozen=True)
class Obstacle:
    """A stone a swing may pass over, as the controller knows it (along x: stones span both feet).

    Attributes:
        x_min, x_max: its extent along x [m].
        top_m: the highest its top may be [m] (a stepping stone: nominal top plus the unknown
            height error; a platform: its known top).
    """

    x_min: float
    x_max: float
    top_m: float


def nominal_obstacles(nominal: Terrain, top_error_m: float) -> tuple[Obstacle, ...]:
    """The obstacles of a nominal map (:meth:`afmpc.terrain.Terrain.nominal`): its platforms as they
    are, its stepping stones (centre known, nominal extent) up to ``top_error_m`` above their
    nominal top."""
    last = len(nominal.stones) - 1
    return tuple(
        Obstacle(st.x_min, st.x_max, st.top + (0.0 if i in (0, last) else top_error_m))
        for i, st in enumerate(nominal.stones)
    )


@dataclass(frozen=True)
class FootExtent:
    """The sole's reach ahead of and behind the foot centre along x [m] (toe and heel points of
    :func:`afmpc.contact.foot_geometry`), each widened by the clearance's horizontal margin."""

    ahead_m: float
    behind_m: float


#: Phases at which a swing's clearance is checked (over its horizontal motion).
CLEARANCE_SAMPLES = 64
#: Candidate phases at which the foot reaches the apex (rise_end) and leaves it (descend_start).
RISE_END_GRID = np.linspace(0.1, 0.5, 9)
DESCEND_START_GRID = np.linspace(0.5, 0.95, 10)


def clearance_requirement(
    p0: np.ndarray,
    p1: np.ndarray,
    vertical_fraction: float,
    obstacles: tuple[Obstacle, ...],
    foot: FootExtent,
    config: SwingConfig,
    back_m: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """(phases s, heights h): while it moves horizontally, at phase s the sole of the swing from
    ``p0`` to ``p1`` (see :func:`swing_trajectory`), from ``foot.behind_m`` behind to ``foot.ahead_m``
    ahead of its centre, must be at h (-inf: over no obstacle), ``config.clear_margin_m`` above
    the top of every obstacle it is over.

    The obstacle the foot lifts off from (the nearest to ``p0``) is left out: the foot stands on it.
    The one it lands on counts until the horizontal motion ends; the foot then comes straight down.
    """
    step = smootherstep if config.quintic else smoothstep
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    x_start = float(p0[0])
    d = p1[:2] - p0[:2]
    n = float(np.hypot(d[0], d[1]))
    if back_m > 0.0 and n > 1e-9:
        x_start -= back_m * float(d[0]) / n
    gap = [max(o.x_min - p0[0], p0[0] - o.x_max, 0.0) for o in obstacles]
    liftoff = int(np.argmin(gap)) if obstacles else -1
    lo, hi = vertical_fraction, 1.0 - vertical_fraction
    s = np.linspace(lo, hi, CLEARANCE_SAMPLES)
    x = x_start + (float(p1[0]) - x_start) * step((s - lo) / max(hi - lo, 1e-9))[0]
    need = np.full(s.shape, -np.inf)
    for i, o in enumerate(obstacles):
        if i != liftoff:
            over = (x + foot.ahead_m >= o.x_min) & (x - foot.behind_m <= o.x_max)
            # and the samples either side: the sole reaches the stone between them, and the height
            # (monotone within each segment) is then at least the lower of theirs
            over[1:] |= over[:-1].copy()
            over[:-1] |= over[1:].copy()
            need[over] = np.maximum(need[over], o.top_m + config.clear_margin_m)
    return s, need


def clearance_apex(
    z0: float, z1: float, s: np.ndarray, need: np.ndarray, rise_end: np.ndarray,
    descend_start: np.ndarray, quintic: bool = True,
) -> np.ndarray:
    """Lowest apex heights [m] at which the swings from height ``z0`` to ``z1`` that reach it at
    phase ``rise_end`` (R,) and leave it at ``descend_start`` (D,) (see :func:`swing_trajectory`)
    are at least ``need`` at the phases ``s``: (R, D), -inf where nothing is needed, inf where a
    requirement is at an end of the swing, where no apex lifts the foot.

    The height is z0 + (Z - z0) f(s / rise_end) while it rises, Z at the apex and Z + (z1 - Z) g
    while it descends (f, g: the segments' unit profiles), linear in Z: the lowest Z meeting h at
    a phase is (h - z0) / f + z0 rising, h at the apex, (h - z1 g) / (1 - g) descending.
    """
    step = smootherstep if quintic else smoothstep
    on = need > -np.inf
    s, h = s[on], need[on]
    r = np.asarray(rise_end, float)[:, None]
    d = np.asarray(descend_start, float)[:, None]
    if not len(s):
        return np.full((len(r), len(d)), -np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        f = step(np.clip(s / r, 0.0, 1.0))[0]  # (R, S)
        g = step(np.clip((s - d) / (1.0 - d), 0.0, 1.0))[0]  # (D, S)
        rising = np.where(s < r, np.where(f > 0.0, z0 + (h - z0) / f, np.inf), -np.inf)
        falling = np.where(s > d, np.where(g < 1.0, (h - z1 * g) / (1.0 - g), np.inf), -np.inf)
    # at a phase on the apex (after the rise, before the descent) Z >= h; the rise and the
    # descent's own requirements are -inf where they do not apply, and Z >= each
    apex = np.where((s >= r)[:, None, :] & (s <= d)[None, :, :], h, -np.inf)
    return np.max(np.maximum(np.maximum(rising[:, None, :], falling[None, :, :]), apex), axis=2)


def clearance_shape(
    p0: np.ndarray,
    p1: np.ndarray,
    duration_s: float,
    vertical_fraction: float,
    obstacles: tuple[Obstacle, ...],
    foot: FootExtent,
    config: SwingConfig,
    back_m: float = 0.0,
    rule: tuple[float, float] | None = None,
) -> tuple[float, float, float] | None:
    """(rise_end, descend_start, apex height [m]) of the gentlest swing from ``p0`` to ``p1`` over
    ``duration_s`` (horizontal motion between ``vertical_fraction`` and 1 - it, see
    :func:`swing_trajectory`) whose sole clears every obstacle by ``config.clear_margin_m``
    (:func:`clearance_requirement`); None if no candidate does within the apex rule's height.
    ``rule``: (rise_end, descend_start) of the apex rule's swing (``swing_shape``), returned with
    the rule's apex where that swing clears (see ``SwingConfig.clearance_keeps_rule``).

    Each candidate (rise_end, descend_start) of the grids gets its lowest clearing apex
    (:func:`clearance_apex`), at least ``config.lift_min_m`` above the higher end point; of those
    no higher than the rule's, max(z0, z1, clear_z_m) + apex_m, the one whose rise and descent
    peak at the lowest vertical acceleration c dz / (share * T)^2 is taken (of equal peaks, the
    one whose other end is gentler, then the lowest). So a long swing rises and descends slowly,
    a stone close ahead of the lift-off point makes it rise early, a high landing stone makes it
    come down late.

    The apex rule is the bound because lower bounds measured worse: the lowest clearing apex
    with the vertical acceleration within ``config.accel_max_mps2`` rose in 0.04 s on the 0.4 s
    swings of 0.5 m/s (~290 m/s^2, the rule ~100) and made two courses of seeds 9100-9119 fail
    at 0.5 m/s that the rule crossed; unbounded, the gentlest apex rose to 0.16-0.19 m, the foot
    lagged its fast descent by 9 cm and landed on a stone's rear edge (seed 9117, 1.0 m/s).
    """
    s, need = clearance_requirement(p0, p1, vertical_fraction, obstacles, foot, config, back_m)
    z0, z1 = float(np.asarray(p0)[2]), float(np.asarray(p1)[2])
    base = max(z0, z1)
    top_rule = max(base, config.clear_z_m) + config.apex_m
    if rule is not None:  # the rule's swing where it clears
        need_rule = clearance_apex(z0, z1, s, need, np.array([rule[0]]), np.array([rule[1]]), config.quintic)
        if need_rule[0, 0] <= top_rule:
            return float(rule[0]), float(rule[1]), float(top_rule)
    r, d = RISE_END_GRID, DESCEND_START_GRID
    z = np.maximum(clearance_apex(z0, z1, s, need, r, d, config.quintic), base + config.lift_min_m)
    c = PEAK_ACCELERATION[config.quintic]
    rise = c * (z - z0) / (r[:, None] * duration_s) ** 2
    fall = c * (z - z1) / ((1.0 - d[None, :]) * duration_s) ** 2
    peak, total = np.maximum(rise, fall), rise + fall
    ok = z <= top_rule
    if not ok.any():
        return None
    # the gentlest; of equal peaks the gentler other end, then the lowest
    i, j = min(zip(*np.nonzero(ok), strict=True), key=lambda ij: (peak[ij], total[ij], z[ij]))
    return float(r[i]), float(d[j]), float(z[i, j])


