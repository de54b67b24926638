"""Measures of a run's log against analytic cases: plan tracking, foot pitch, the success rule."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from afmpc.metrics import GOAL_REACHED, foot_pitch, plan_tracking, walk_outcome
from afmpc.summary import Touchdown


def test_foot_pitch_is_the_pitch_of_the_foot_axis() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        rpy = rng.uniform([-0.3, -1.2, -np.pi], [0.3, 1.2, np.pi])
        R = pin.rpy.rpyToMatrix(*rpy)
        # ZYX angles: the x axis's elevation is -pitch (a positive pitch points the toe down)
        assert foot_pitch(np.array([R, R]))[0] == pytest.approx(rpy[1], abs=1e-12)


def test_plan_tracking_of_a_known_error() -> None:
    """A sinusoidal height error of amplitude A has RMS A / sqrt(2); a constant x offset d has RMS d."""
    t = np.arange(0.0, 2.0, 0.001)
    A, d, pitch = 0.02, 0.01, 0.05
    x = np.zeros((t.size, 12))
    p_ref = np.zeros((t.size, 3))
    p_ref[:, 2] = 0.55
    x[:, 5] = 0.55 + A * np.sin(2 * np.pi * t)
    x[:, 3] = p_ref[:, 0] + d
    x[:, 1] = pitch
    fp = np.zeros((t.size, 2))
    fp[100, 0], fp[900, 1], fp[1500, 0] = 0.1, -0.3, 0.2
    log = {"x": x, "p_ref": p_ref, "foot_pitch": fp}
    tds = [Touchdown(t=t[i], foot=f, x=0.0, y=0.0, z=0.0, stone=0, on_stone=True, tick=i)
           for i, f in ((100, "L"), (900, "R"), (1500, "L"))]
    pt = plan_tracking(log, tds)
    assert pt.rms_com_z_m == pytest.approx(A / np.sqrt(2), rel=1e-6)
    assert pt.rms_com_x_m == pytest.approx(d, rel=1e-12)
    assert pt.rms_pitch_rad == pytest.approx(pitch, rel=1e-12)
    assert pt.touchdown_foot_pitch_median_rad == pytest.approx(0.2)
    assert pt.touchdown_foot_pitch_max_rad == pytest.approx(0.3)
    assert np.isnan(plan_tracking(log, []).touchdown_foot_pitch_max_rad)


def test_the_success_rule() -> None:
    flat_ok = walk_outcome(False, "duration reached", flat=True, missed_footholds=0)
    assert flat_ok == (True, "duration reached")
    assert walk_outcome(True, "trunk too low", flat=True, missed_footholds=0)[0] is False
    assert walk_outcome(False, GOAL_REACHED, flat=False, missed_footholds=0) == (True, GOAL_REACHED)
    ok, why = walk_outcome(False, GOAL_REACHED, flat=False, missed_footholds=2)
    assert not ok and "2 touchdown(s) missed" in why
    assert walk_outcome(False, "duration reached", flat=False, missed_footholds=0)[0] is False
