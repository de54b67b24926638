"""afmpc.clearance: swing paths whose sole clears the nominal stones' edges by a margin."""

from __future__ import annotations

import numpy as np
import pytest

from afmpc.clearance import (
    FootExtent,
    Obstacle,
    clearance_apex,
    clearance_requirement,
    clearance_shape,
    nominal_obstacles,
)
from afmpc.contact import foot_geometry
from afmpc.swing import SwingConfig, swing_shape, swing_trajectory
from afmpc.terrain import Stone, Terrain

CONFIG = SwingConfig()
GEOMETRY = foot_geometry()
FOOT = FootExtent(GEOMETRY.toe_m + CONFIG.clear_x_m, GEOMETRY.heel_m + CONFIG.clear_x_m)
ERROR = CONFIG.clear_z_m  # the unknown stone height
# a platform, then two nominal stones (top 0, up to ERROR higher) 0.2 m apart
PLATFORM = Obstacle(-0.2, 0.30, 0.0)
STONE_A = Obstacle(0.415, 0.485, ERROR)
STONE_B = Obstacle(0.615, 0.685, ERROR)
OBSTACLES = (PLATFORM, STONE_A, STONE_B)
# (lift-off, touchdown): over stone A onto stone B from the platform, and from stone A onto the
# goal platform... here stone B, a short step
SWINGS = [
    (np.array([0.25, 0.1, 0.0]), np.array([0.65, 0.1, 0.0])),
    (np.array([0.45, -0.1, 0.03]), np.array([0.65, -0.1, 0.0])),
    (np.array([0.25, 0.1, 0.0]), np.array([0.65, 0.1, -0.04])),
]


def _path(p0, p1, duration, shape, vf, top, s):
    rise_end, descend_start = shape
    return np.array(
        [
            swing_trajectory(p0, p1, duration, si, 0.0, vf, rise_end, descend_start, CONFIG.quintic,
                             top, CONFIG.liftoff_back_m)[0]
            for si in s
        ]
    )


@pytest.mark.parametrize("p0, p1", SWINGS)
@pytest.mark.parametrize("duration", [0.1, 0.15, 0.25, 0.4])
def test_the_toe_and_heel_clear_every_edge_by_the_margin(p0, p1, duration) -> None:
    """On a dense grid of the swing's horizontal motion the sole's widened toe and heel points
    are above every stone they are over (but the lift-off one) by clear_margin_m."""
    dist = float(np.linalg.norm(p1[:2] - p0[:2])) + CONFIG.liftoff_back_m
    vf, _, _ = swing_shape(CONFIG, dist, duration)
    out = clearance_shape(p0, p1, duration, vf, OBSTACLES, FOOT, CONFIG, CONFIG.liftoff_back_m)
    assert out is not None
    rise_end, descend_start, top = out
    s = np.linspace(vf, 1.0 - vf, 2001)
    p = _path(p0, p1, duration, (rise_end, descend_start), vf, top, s)
    liftoff = PLATFORM if p0[0] < PLATFORM.x_max else STONE_A
    checked = 0
    for o in OBSTACLES:
        if o is liftoff:
            continue
        over = (p[:, 0] + FOOT.ahead_m >= o.x_min) & (p[:, 0] - FOOT.behind_m <= o.x_max)
        checked += int(over.sum())
        assert np.all(p[over, 2] >= o.top_m + CONFIG.clear_margin_m - 1e-9)
    assert checked > 0
    # and no higher than the apex rule
    assert top <= max(p0[2], p1[2], CONFIG.clear_z_m) + CONFIG.apex_m + 1e-12


def test_the_rule_path_does_not_clear_a_high_landing_stone_in_a_fast_swing() -> None:
    """What the clearance is for: at 2 m/s (0.1 s swings) the rule's foot is below the landing
    stone's highest top when its horizontal motion ends."""
    p0, p1 = SWINGS[0]
    duration = 0.1
    dist = float(np.linalg.norm(p1[:2] - p0[:2])) + CONFIG.liftoff_back_m
    vf, rise_end, descend_start = swing_shape(CONFIG, dist, duration)
    rule = swing_trajectory(p0, p1, duration, 1.0 - vf, CONFIG.apex_m, vf, rise_end, descend_start,
                            CONFIG.quintic, CONFIG.clear_z_m, CONFIG.liftoff_back_m)[0]
    assert rule[2] < STONE_B.top_m + CONFIG.clear_margin_m
    r, d, top = clearance_shape(p0, p1, duration, vf, OBSTACLES, FOOT, CONFIG, CONFIG.liftoff_back_m)
    clear = swing_trajectory(p0, p1, duration, 1.0 - vf, 0.0, vf, r, d, CONFIG.quintic, top,
                             CONFIG.liftoff_back_m)[0]
    assert clear[2] >= STONE_B.top_m + CONFIG.clear_margin_m - 1e-9


def test_a_stone_close_ahead_makes_the_foot_rise_earlier() -> None:
    p0, p1 = np.array([0.25, 0.1, 0.0]), np.array([0.65, 0.1, 0.0])
    duration, vf = 0.3, 0.1
    far = clearance_shape(p0, p1, duration, vf, (PLATFORM, STONE_B), FOOT, CONFIG)
    close = Obstacle(0.40, 0.47, ERROR)  # the toe reaches it early
    near = clearance_shape(p0, p1, duration, vf, (PLATFORM, close, STONE_B), FOOT, CONFIG)
    assert near[0] < far[0]


def test_over_no_stone_the_swing_lifts_by_the_minimum_at_mid_swing() -> None:
    p0, p1 = np.array([0.0, 0.1, 0.0]), np.array([0.3, 0.1, 0.0])
    r, d, top = clearance_shape(p0, p1, 0.3, 0.1, (Obstacle(-0.2, 2.0, 0.0),), FOOT, CONFIG)
    assert top == pytest.approx(CONFIG.lift_min_m)
    assert (r, d) == (0.5, 0.5)


def test_no_shape_when_a_stone_is_higher_than_the_apex_rule_allows() -> None:
    p0, p1 = np.array([0.25, 0.1, 0.0]), np.array([0.65, 0.1, 0.0])
    wall = Obstacle(0.415, 0.485, CONFIG.clear_z_m + CONFIG.apex_m)
    assert clearance_shape(p0, p1, 0.3, 0.1, (PLATFORM, wall, STONE_B), FOOT, CONFIG) is None


def test_the_apex_is_the_lowest_meeting_each_requirement() -> None:
    """clearance_apex's closed form: the path at that apex meets the tightest requirement exactly."""
    p0, p1 = np.array([0.25, 0.1, 0.0]), np.array([0.65, 0.1, -0.02])
    vf, duration = 0.1, 0.3
    s, need = clearance_requirement(p0, p1, vf, OBSTACLES, FOOT, CONFIG)
    assert np.isfinite(need).any()
    r, d = np.array([0.3]), np.array([0.7])
    top = float(clearance_apex(0.0, -0.02, s, need, r, d)[0, 0])
    z = _path(p0, p1, duration, (0.3, 0.7), vf, top, s)[:, 2]
    on = np.isfinite(need)
    assert np.min(z[on] - need[on]) == pytest.approx(0.0, abs=1e-9)


def test_nominal_obstacles_keep_the_platforms_and_raise_the_stones_by_the_error() -> None:
    course = Terrain(
        (
            Stone(x=0.0, top=0.0, size_x=1.0, size_y=1.0, shape="flat"),
            Stone(x=0.7, top=0.04, size_x=0.05, size_y=0.6, shape="flat"),
            Stone(x=1.6, top=0.0, size_x=1.0, size_y=1.0, shape="flat"),
        )
    ).nominal()
    obs = nominal_obstacles(course, ERROR)
    assert obs[0] == Obstacle(-0.5, 0.5, 0.0)
    assert obs[1].top_m == pytest.approx(ERROR)  # the nominal top (the platform's) + the error
    assert obs[1].x_max - obs[1].x_min == pytest.approx(0.07)  # the nominal size, not the true
    assert obs[2] == Obstacle(1.1, 2.1, 0.0)


@pytest.mark.parametrize("duration, kept", [(0.4, True), (0.22, True), (0.1, False)])
def test_the_rule_is_kept_where_it_clears(duration, kept) -> None:
    """With the rule's shape given, a slow swing keeps it (its sole clears a +5 cm stone by 3 cm)
    and a 0.1 s one, whose foot is low over the landing stone, gets a clearing one instead."""
    config = SwingConfig(clear_margin_m=0.025)
    p0, p1 = SWINGS[0]
    dist = float(np.linalg.norm(p1[:2] - p0[:2])) + config.liftoff_back_m
    vf, rise_end, descend_start = swing_shape(config, dist, duration)
    out = clearance_shape(p0, p1, duration, vf, OBSTACLES, FOOT, config, config.liftoff_back_m,
                          (rise_end, descend_start))
    rule_top = max(p0[2], p1[2], config.clear_z_m) + config.apex_m
    assert (out == (rise_end, descend_start, rule_top)) is kept
    s = np.linspace(vf, 1.0 - vf, 2001)
    p = _path(p0, p1, duration, out[:2], vf, out[2], s)
    over = (p[:, 0] + FOOT.ahead_m >= STONE_B.x_min) & (p[:, 0] - FOOT.behind_m <= STONE_B.x_max)
    assert np.all(p[over, 2] >= STONE_B.top_m + config.clear_margin_m - 1e-9)
