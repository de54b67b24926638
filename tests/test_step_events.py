"""Lift-off holds: the pendulum test, the schedule's held double supports, the plan through a hold."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from afmpc.gait import BOTH, GaitSchedule
from afmpc.step_events import LiftoffHold, can_lift_off, time_to_reach
from afmpc.terrain import generate_course
from afmpc.tracking import PlanReference, TrackingConfig, plan_schedule
from afmpc.trajopt import TrajOptOptions, plan_trajectory
from afmpc.types import RobotState

OMEGA = np.sqrt(9.81 / 0.55)


def _dcm_after(gap: float, t: float) -> float:
    """xi - c after t of the pendulum x'' = omega^2 (x - c), integrated (c = 0, x0 = 0, v0 = omega gap)."""
    sol = solve_ivp(lambda _, y: [y[1], OMEGA**2 * y[0]], (0.0, t), [0.0, OMEGA * gap],
                    rtol=1e-10, atol=1e-12)
    x, v = sol.y[:, -1]
    return x + v / OMEGA


@pytest.mark.parametrize("gap, reach", [(0.02, 0.26), (0.06, 0.26), (0.15, 0.4)])
def test_time_to_reach_is_when_the_integrated_pendulum_gets_there(gap, reach):
    t = time_to_reach(gap, reach, OMEGA)
    assert _dcm_after(gap, t) == pytest.approx(reach, rel=1e-6)
    # a single support just shorter does not get there, and the test says so
    assert _dcm_after(gap, 0.95 * t) < reach
    assert can_lift_off(gap, reach, OMEGA, t + 1e-9) and not can_lift_off(gap, reach, OMEGA, 0.95 * t)


def test_a_pendulum_behind_its_pivot_never_reaches_and_one_past_its_target_is_there():
    assert time_to_reach(-0.01, 0.2, OMEGA) == np.inf and not can_lift_off(0.0, 0.2, OMEGA, 10.0)
    assert time_to_reach(0.3, 0.2, OMEGA) == 0.0 and can_lift_off(0.3, 0.2, OMEGA, 0.0)


def test_holds_are_double_supports_the_single_support_numbering_skips():
    gait = GaitSchedule.walking([0.03, 0.04, 0.05], settle_s=0.09)
    assert [gait.single_support_index(j) for j in range(5)] == [0, 0, 1, 2, 3]
    held = gait.with_double_support(2, 0.04)  # before the second walking step
    assert held.steps[2].contact == BOTH and held.steps[2].hold and held.steps[2].duration_s == 0.04
    assert held.step_end(3) == pytest.approx(gait.step_end(2) + 0.04)  # that step starts later
    longer = held.with_double_support(2, 0.04)  # lengthened, not a second hold
    assert len(longer.steps) == len(held.steps) and longer.steps[2].n_samples == 2
    assert [held.single_support_index(j) for j in range(6)] == [0, 0, 1, 1, 2, 3]
    assert [held.single_support_step(l) for l in range(4)] == [1, 3, 4, 5]
    # the foot swinging in step 1 lands at its end; the hold and step 3 do not move it
    swing = held.steps[1].swing_foot
    assert held.last_swing_step(4, swing, 0) == 1 and held.last_swing_step(1, swing, 0) is None


def _state(t: float, x: np.ndarray) -> RobotState:
    return RobotState(t=t, x=x, q=np.zeros(10), qd=np.zeros(10), q_pin=np.zeros(17),
                      v_pin=np.zeros(16), contact=np.ones(2, bool), stone=(None, None))


@pytest.fixture(scope="module")
def plan():
    return plan_trajectory(generate_course(100, 3), TrajOptOptions())


def test_a_held_lift_off_and_its_step_follow_one_planned_step_without_a_jump(plan):
    ref = PlanReference(plan)
    gait = plan_schedule(plan)
    j = 3
    held = gait.with_double_support(j, 0.03, 2)
    planned = plan.step_schedule()[j]
    t0, t_hold_end, t_end = held.step_t[j], held.step_t[j + 1], held.step_t[j + 2]
    assert ref.plan_time(float(t0), held) == pytest.approx(planned.t_start)
    eps = 1e-7
    assert ref.plan_time(float(t_hold_end) - eps, held) == pytest.approx(
        ref.plan_time(float(t_hold_end) + eps, held), abs=1e-5)
    end = planned.t_start + planned.duration
    assert ref.plan_time(float(t_end) - eps, held) == pytest.approx(end, abs=1e-5)
    # the step after the hold is still plan step j: its foothold and the stance stone are the plan's
    x = plan.interpolate(ref.plan_time(float(t_hold_end), held))[0]  # a body on its plan
    swing = held.steps[j + 1].swing_foot
    assert swing == 1 - planned.stance
    target = ref.foothold(j + 1, swing, _state(float(t_hold_end), x), held)
    assert np.allclose(target[:2], planned.swing_target[:2], atol=1e-9)
    assert ref.stance_cop(j + 1, planned.stance, None, held) == ref.stance_cop(j, planned.stance)


def test_sideways_the_foothold_moves_by_the_pendulums_dcm_error_at_touchdown(plan):
    """A body with a sideways error (e_p, e_v) about the plan has, by touchdown after r, the error
    xi = (e_p + e_v / omega) exp(omega r) of a pendulum with the plan's pivot; the foot takes it.
    With ``lateral_dcm`` off the linear form e_p + e_v r + k e_v (its first order)."""
    k = TrackingConfig().feedback_gain_s
    gait = plan_schedule(plan)
    steps = plan.step_schedule()
    j = 1
    swing = 1 - steps[j].stance
    t = steps[j].t_start + 0.2 * steps[j].duration
    r = steps[j].t_start + steps[j].duration - t
    x = plan.interpolate(t)[0].copy()
    base = PlanReference(plan).foothold(j, swing, _state(t, x), gait)[1]
    e_p, e_v = 0.004, 0.02
    x[4] += e_p
    x[10] += e_v
    dcm = PlanReference(plan).foothold(j, swing, _state(t, x), gait)[1] - base
    linear_ref = PlanReference(plan, TrackingConfig(lateral_dcm=False))
    linear = linear_ref.foothold(j, swing, _state(t, x), gait)[1] - base
    assert dcm == pytest.approx((e_p + k * e_v) * np.exp(r / k), rel=1e-6)
    assert linear == pytest.approx(e_p + e_v * r + k * e_v, rel=1e-6)


def test_liftoff_hold_defaults():
    cfg = LiftoffHold()
    assert cfg.enabled and 0.0 < cfg.max_s <= 1.0 and 0.0 <= cfg.lengthening <= 1.0
