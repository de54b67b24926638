"""Measures of a run's log against analytic cases: plan tracking, foot pitch, the success rule."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from afmpc.metrics import GOAL_REACHED, MIN_FLIGHT_S, plan_tracking, touchdowns, walk_outcome
from afmpc.model import foot_pitch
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
    fp[1200, 1], fp[1700, 0] = 0.9, 0.8  # a bounce and a first contact: not landings
    log = {"x": x, "p_ref": p_ref, "foot_pitch": fp}
    tds = [Touchdown(t=t[i], foot=f, x=0.0, y=0.0, z=0.0, stone=0, on_stone=True, tick=i, flight_s=fl)
           for i, f, fl in ((100, "L", 0.2), (900, "R", 0.1), (1200, "R", 0.003), (1500, "L", 0.15),
                            (1700, "L", float("nan")))]
    pt = plan_tracking(log, tds)
    assert pt.rms_com_z_m == pytest.approx(A / np.sqrt(2), rel=1e-6)
    assert pt.rms_com_x_m == pytest.approx(d, rel=1e-12)
    assert pt.rms_pitch_rad == pytest.approx(pitch, rel=1e-12)
    assert pt.touchdown_foot_pitch_median_rad == pytest.approx(0.2)
    assert pt.touchdown_foot_pitch_max_rad == pytest.approx(0.3)
    assert np.isnan(plan_tracking(log, []).touchdown_foot_pitch_max_rad)


def test_touchdowns_measure_the_flight_before_them() -> None:
    """Contact intervals drawn by hand: each onset's flight is the time since that foot's last
    lift-off, NaN for a foot's first contact; a bounce shorter than MIN_FLIGHT_S is still a
    touchdown but not a landing."""
    t = np.arange(0.0, 1.0, 0.001)
    contact = np.zeros((t.size, 2), dtype=bool)
    contact[50:300, 0] = True  # first contact at 50 ms
    contact[420:423, 0] = True  # lands after 120 ms, bounces for 3 ms ...
    contact[425:900, 0] = True  # ... and is back down 2 ms later
    contact[0:600, 1] = True  # in contact from the first tick: no onset
    contact[700:, 1] = True  # lands after 100 ms
    log = {"t": t, "contact": contact, "foot": np.zeros((t.size, 2, 3)), "stone": np.zeros((t.size, 2))}
    tds = touchdowns(log)
    assert [(td.foot, td.tick) for td in tds] == [("L", 50), ("L", 420), ("L", 425), ("R", 700)]
    assert np.isnan(tds[0].flight_s)
    assert [td.flight_s for td in tds[1:]] == pytest.approx([0.12, 0.002, 0.1])
    assert [td.flight_s >= MIN_FLIGHT_S for td in tds[1:]] == [True, False, True]


def test_the_success_rule() -> None:
    flat_ok = walk_outcome(False, "duration reached", flat=True, missed_footholds=0)
    assert flat_ok == (True, "duration reached")
    assert walk_outcome(True, "trunk too low", flat=True, missed_footholds=0)[0] is False
    assert walk_outcome(False, GOAL_REACHED, flat=False, missed_footholds=0) == (True, GOAL_REACHED)
    ok, why = walk_outcome(False, GOAL_REACHED, flat=False, missed_footholds=2)
    assert not ok and "2 touchdown(s) missed" in why
    assert walk_outcome(False, "duration reached", flat=False, missed_footholds=0)[0] is False
