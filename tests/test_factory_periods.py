"""The fixed and manual modes' step timing follows the planner's knot rule (no simulation here)."""

from __future__ import annotations

import numpy as np
import pytest

from afmpc.contact import DT_MAX_S, DT_MIN_S, KNOTS_PER_STEP, knots_for_period
from afmpc.factory import ManualPeriods, fixed_step_knots, flat_terrain
from afmpc.terrain import generate_course


@pytest.mark.parametrize("speed", [0.5, 1.0, 1.5, 2.0])
def test_manual_periods_take_the_fewest_knots_that_keep_dt_in_bounds(speed):
    course = generate_course(6000, 8)
    picker = ManualPeriods(course, speed, 0.03)
    x = float(picker.targets[0] - 0.2)
    for dt, knots in picker.periods_from(x, 10, KNOTS_PER_STEP):
        assert DT_MIN_S <= dt <= DT_MAX_S
        assert knots >= KNOTS_PER_STEP
        if knots > KNOTS_PER_STEP:  # a long step: one fewer knot would need dt > DT_MAX_S
            assert knots == knots_for_period(knots * dt)
            assert knots * dt / (knots - 1) > DT_MAX_S
    gaps = np.diff(picker.targets)
    if speed == 0.5:  # 0.15-0.30 m gaps at 0.5 m/s: 0.3-0.6 s steps, beyond 5 x DT_MAX_S
        steps = picker.periods_from(float(picker.targets[0]), len(gaps), KNOTS_PER_STEP)
        np.testing.assert_allclose([k * dt * speed for dt, k in steps], gaps, rtol=1e-9)


def test_fixed_mode_takes_more_knots_only_where_five_cannot_cover_the_gaps():
    course = generate_course(6000, 8)
    assert fixed_step_knots(course, 1.5, 0.03) == KNOTS_PER_STEP
    assert fixed_step_knots(flat_terrain(), 0.5, 0.03) == KNOTS_PER_STEP
    slow = fixed_step_knots(course, 0.5, 0.03)
    xs = [s.x for s in course.nominal().stepping_stones]
    assert slow * 0.03 * 0.5 >= np.mean(np.diff(xs)) > (slow - 1) * 0.03 * 0.5


def test_swing_samples_is_checked_where_it_is_set() -> None:
    """WalkOptions.swing_samples: an int >= 1 or None, and not in the manual mode, whose period
    picker resizes whole steps (a double support before a swing would be resized as a step)."""
    from afmpc.errors import ConfigError
    from afmpc.factory import WalkOptions

    assert WalkOptions(mode="optimized", swing_samples=5).swing_samples == 5
    for bad in (0, True, 2.5):
        with pytest.raises(ConfigError, match="swing_samples"):
            WalkOptions(mode="fixed", swing_samples=bad)
    with pytest.raises(ConfigError, match="not manual"):
        WalkOptions(mode="manual", swing_samples=5)
