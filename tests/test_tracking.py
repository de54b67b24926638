"""Tracking the optimized plan: plan time by step phase, stone CoP ranges, online step timing."""

from __future__ import annotations

import numpy as np
import pytest

from afmpc.contact import DT_MAX_S
from afmpc.controller import ControllerConfig, LocomotionController, StepQp, StepTiming
from afmpc.gait import GaitSchedule, Step
from afmpc.swing_config import SwingConfig
from afmpc.terrain import generate_course
from afmpc.tracking import PlanReference, TrackingConfig, plan_schedule
from afmpc.trajopt import TrajOptOptions, plan_trajectory
from afmpc.types import RobotState


def _body_state(t: float, x: np.ndarray) -> RobotState:
    """Feedback with trunk state x at time t (the footholds read only t and x)."""
    return RobotState(t=t, x=x, q=np.zeros(10), qd=np.zeros(10), q_pin=np.zeros(17),
                      v_pin=np.zeros(16), contact=np.zeros(2, bool), stone=(None, None))


@pytest.fixture(scope="module")
def plan():
    return plan_trajectory(generate_course(100, 3), TrajOptOptions())


def test_plan_time_is_time_while_the_schedule_is_the_plans(plan):
    ref = PlanReference(plan)
    gait = plan_schedule(plan)
    for t in np.linspace(0.0, plan.duration - 1e-6, 37):
        assert ref.plan_time(float(t), gait) == pytest.approx(t, abs=1e-9)
    assert ref.plan_time(plan.duration + 0.1, gait) == pytest.approx(plan.duration + 0.1, abs=1e-9)


def test_plan_time_follows_the_phase_of_a_stretched_step(plan):
    ref = PlanReference(plan)
    schedule = plan_schedule(plan)
    steps = list(schedule.steps)
    j = 3
    steps[j] = Step(steps[j].dt_s * 1.2, steps[j].n_samples, steps[j].contact)
    gait = GaitSchedule(steps)
    t0, T = float(gait.step_t[j]), steps[j].duration_s
    planned = plan.step_schedule()[j]
    # halfway through the stretched step is halfway through the planned one
    assert ref.plan_time(t0 + 0.5 * T, gait) == pytest.approx(planned.t_start + 0.5 * planned.duration)
    # the next step starts where the plan's does
    assert ref.plan_time(t0 + T + 1e-9, gait) == pytest.approx(planned.t_start + planned.duration, abs=1e-6)


@pytest.mark.parametrize("capped", [True, False])
def test_a_shortened_step_reads_the_plan_no_faster_than_its_clock(plan, capped):
    ref = PlanReference(plan, TrackingConfig(no_faster_than_plan=capped))
    steps = list(plan_schedule(plan).steps)
    j = 3
    steps[j] = Step(steps[j].dt_s * 0.8, steps[j].n_samples, steps[j].contact)
    gait = GaitSchedule(steps)
    t0, T = float(gait.step_t[j]), steps[j].duration_s
    planned = plan.step_schedule()[j]
    # halfway through the shortened step: by phase half the planned step, by the clock 0.4 of it
    share = 0.4 if capped else 0.5
    assert ref.plan_time(t0 + 0.5 * T, gait) == pytest.approx(planned.t_start + share * planned.duration)
    # either way the next step starts where the plan's does (capped: the reference jumps there)
    assert ref.plan_time(t0 + T + 1e-9, gait) == pytest.approx(planned.t_start + planned.duration, abs=1e-6)
    # a stretched step is read by its phase (the cap only binds when the step is shorter)
    steps[j] = Step(steps[j].dt_s * 1.5, steps[j].n_samples, steps[j].contact)
    gait = GaitSchedule(steps)
    t0, T = float(gait.step_t[j]), steps[j].duration_s
    assert ref.plan_time(t0 + 0.5 * T, gait) == pytest.approx(planned.t_start + 0.5 * planned.duration)


def test_stone_cop_range_is_measured_from_where_the_foot_stands(plan):
    ref = PlanReference(plan)
    steps = plan.step_schedule()
    n_stones = len(plan.terrain().stones)
    l = next(i for i, s in enumerate(steps) if 0 < s.stone < n_stones - 1)
    foot = steps[l].stance
    planned = ref.stance_cop(l, foot)
    shifted = ref.stance_cop(l, foot, float(steps[l].foothold[0]) + 0.015)
    assert planned is not None and shifted is not None
    # a foot 1.5 cm ahead has the same stone 1.5 cm further back under it
    assert np.allclose(np.subtract(shifted, planned), -0.015)
    assert ref.stance_cop(0, steps[0].stance) is None  # the start platform: the whole foot


def test_touchdown_dcm_is_the_plans(plan):
    ref = PlanReference(plan)
    steps = plan.step_schedule()
    omega = 4.2
    l = 2
    x = plan.interpolate(steps[l].t_start + steps[l].duration)[0]
    gait = plan_schedule(plan)
    expected = x[3] + x[9] / omega - steps[l].swing_target[0]
    assert ref.touchdown_dcm(l, omega, gait) == pytest.approx(expected)
    assert ref.touchdown_dcm(len(steps), omega, gait) is None


def test_step_timing_config_defaults_are_bounded():
    cfg = StepTiming()
    assert 0.0 < cfg.max_shorten < 1.0 and 0.0 < cfg.max_lengthen_s < 0.1
    assert 0.0 < cfg.freeze_phase < 1.0
    assert ControllerConfig().step_timing.enabled  # used with --no-step-qp
    assert ControllerConfig().step_qp.enabled


def test_the_controller_reads_the_reference_with_its_schedule_and_never_writes_it(plan, robot):
    ref = PlanReference(plan)
    schedule = plan_schedule(plan)
    before = dict(vars(ref))
    ctl = LocomotionController(robot, schedule, ref)
    steps = list(schedule.steps)
    steps[2] = Step(steps[2].dt_s * 1.2, steps[2].n_samples, steps[2].contact)
    new = GaitSchedule(steps)
    ctl.set_schedule(new)
    assert ctl.schedule is new
    assert vars(ref).keys() == before.keys() and all(vars(ref)[k] is v for k, v in before.items())
    # the stretched step reaches the reference through the query: its touchdown moved
    t = float(new.step_t[2]) + 1e-3
    x = plan.interpolate(ref.plan_time(t, new))[0]
    late = ref.foothold(2, int(new.steps[2].swing_foot), _body_state(t, x), new)
    early = ref.foothold(2, int(new.steps[2].swing_foot), _body_state(t, x), schedule)
    assert abs(late[0] - early[0]) > 1e-4


def test_footholds_after_the_plan_correct_a_sideways_drift_with_the_trackers_gain(plan, robot):
    """Past the plan's end (on the goal platform) a body drifting sideways at dv puts the foot
    TrackingConfig.feedback_gain_s * dv further out, as on the course (not the policy's 0.03 s)."""
    ref = PlanReference(plan)
    gait = plan_schedule(plan)
    j = len(plan.step_schedule()) + 1  # two steps past the plan
    x_end = plan.x[-1]

    def state(vy: float) -> RobotState:
        x = x_end.copy()
        x[10] = x_end[10] + vy
        return _body_state(plan.duration, x)

    still = ref.foothold(j, 0, state(0.0), gait)
    drift = ref.foothold(j, 0, state(-0.2), gait)
    T = float(plan.step_schedule()[-1].duration)
    remaining = ref._t_td[-1] + 2 * T - plan.duration  # two steps of the final period after the end
    expected = -0.2 * (remaining + T / 2 + ref.config.feedback_gain_s)  # where the body goes + policy
    assert drift[1] - still[1] == pytest.approx(expected, abs=2e-3)


def test_a_body_on_its_plan_gets_the_planned_footholds(plan, robot):
    """No correction for a body exactly on its plan, even while the plan speeds up (the run-up),
    and a correction of the body's error carried to touchdown when it is off."""
    ref = PlanReference(plan)
    gait = plan_schedule(plan)
    steps = plan.step_schedule()

    def state(t: float, dx: float = 0.0, dvx: float = 0.0) -> RobotState:
        x = plan.interpolate(t)[0].copy()
        x[3] += dx
        x[9] += dvx
        return _body_state(t, x)

    for j in range(3):  # the run-up on the start platform, where the plan accelerates most
        swing = 1 - steps[j].stance
        t = steps[j].t_start + 0.3 * steps[j].duration
        assert np.allclose(ref.foothold(j, swing, state(t), gait)[:2], steps[j].swing_target[:2], atol=1e-9)
        remaining = steps[j].t_start + steps[j].duration - t
        off = ref.foothold(j, swing, state(t, dx=0.01, dvx=0.1), gait)
        expected = 0.01 + 0.1 * remaining + ref.config.feedback_gain_s * 0.1
        assert off[0] - steps[j].swing_target[0] == pytest.approx(expected, abs=1e-9)


def test_a_late_foot_keeps_its_target_and_descends_at_the_set_speed(plan, robot):
    """A swing foot still in the air after its step ends keeps the target its swing ended at (the
    foothold correction follows the body, which runs past the plan, and would slide the foot along
    the stone) and comes down from it at SwingConfig.descend_mps."""
    ref = PlanReference(plan)
    schedule = plan_schedule(plan)
    gait = schedule
    # the rules' foothold correction (with the step QP the plan's foothold only moves by the QP's
    # offset, sized at the samples of its step); the feet at the origin, far behind the stone,
    # would have the landing gate hold the target up (test_swing tests that)
    config = ControllerConfig(step_qp=StepQp(enabled=False), swing=SwingConfig(landing_gate=False))
    ctl = LocomotionController(robot, schedule, ref, config)
    j = next(l for l in range(len(ref._on_stone)) if ref._on_stone[l])  # lands on a stepping stone
    foot = int(schedule.steps[j].swing_foot)
    t_end = schedule.step_end(j)
    p_feet = np.zeros((2, 3))

    def state(t: float, dx: float) -> RobotState:
        x = plan.interpolate(t)[0].copy()
        x[3] += dx
        return _body_state(t, x)

    def swing_ref(t: float, dx: float) -> np.ndarray:
        phase = schedule.phase_at(t)
        scheduled = np.array(phase.step.contact)
        stance = scheduled.copy()
        stance[foot] = False  # in the air
        return ctl._swing_references(state(t, dx), phase, scheduled, stance, p_feet)[foot][0]

    t_last = t_end - 1e-3
    swing_ref(t_last, 0.0)  # the swing's last tick
    target = ref.foothold(j, foot, state(t_last, 0.0), gait)
    late_s, ahead_m = 0.03, 0.05
    p_des = swing_ref(t_end + late_s, ahead_m)  # late, with the body 5 cm ahead of the plan
    moved = ref.foothold(j, foot, state(t_end + late_s, ahead_m), gait)
    assert abs(moved[0] - target[0]) > 0.01  # what the correction would do now
    np.testing.assert_allclose(p_des[:2], target[:2], atol=1e-12)
    descend = ctl.config.swing.descend_mps
    assert p_des[2] == pytest.approx(target[2] - descend * late_s, abs=1e-9)


def test_with_the_step_qp_the_footholds_are_the_plans_moved_by_the_qps_offset(plan, robot):
    """The step QP replaces the tracker's correction: a body off its plan does not move the foot,
    the QP's offset of that step does (and only that step's)."""

    ref, schedule = PlanReference(plan), plan_schedule(plan)
    ctl = LocomotionController(robot, schedule, ref, ControllerConfig(step_qp=StepQp(enabled=True)))
    j = 2
    foot = int(schedule.steps[j].swing_foot)
    t = float(schedule.step_t[j]) + 1e-3
    x = plan.interpolate(t)[0].copy()
    x[3:5] += 0.05  # a body 5 cm off: the tracker's correction would move the foot
    planned = ref.step_plan(j, schedule).foothold
    assert np.allclose(ctl._foothold(j, foot, _body_state(t, x)), planned)
    assert not np.allclose(ref.foothold(j, foot, _body_state(t, x), schedule), planned)
    ctl._step_offset[schedule.single_support_index(j)] = np.array([0.01, -0.02])
    moved = ctl._foothold(j, foot, _body_state(t, x))
    assert np.allclose(moved - planned, [0.01, -0.02, 0.0])
    later = ctl._foothold(j + 1, 1 - foot, _body_state(t, x))
    assert np.allclose(later, ref.step_plan(j + 1, schedule).foothold)


@pytest.mark.parametrize(
    ("contact", "gap_m", "late_landing", "held"),
    [
        ((True, True), 0.01, True, True),  # both down, the DCM far behind the next foothold: hold
        ((True, True), 0.20, True, False),  # both down, the coming step carries the CoM on
        ((True, False), 0.01, True, True),  # the landing foot late: the foot on the ground stays
        ((True, False), 0.01, False, False),  # ... unless late landings are left to the clock
        ((True, False), 0.20, True, False),  # late, but the step can carry the CoM: the clock
        ((False, True), 0.01, True, False),  # the foot to lift is up already
    ],
)
def test_a_liftoff_is_held_by_the_pendulum_test_also_while_the_landing_foot_is_late(
    plan, robot, contact, gap_m, late_landing, held
):
    """LiftoffHold: at the first sample of a single support the old stance foot stays down while
    xi - c cannot grow to the touchdown's need within the longest step; with ``late_landing`` the
    landing foot need not have touched down yet."""
    from afmpc.step_events import LiftoffHold, StepProblem

    schedule = plan_schedule(plan)
    cfg = ControllerConfig(liftoff_hold=LiftoffHold(late_landing=late_landing))
    ctl = LocomotionController(robot, schedule, PlanReference(plan), cfg)
    j = next(i for i in range(2, len(schedule.steps)) if schedule.steps[i].swing_foot is not None
             and schedule.steps[i - 1].swing_foot == 1 - schedule.steps[i].swing_foot)
    lift, land = int(schedule.steps[j].swing_foot), 1 - int(schedule.steps[j].swing_foot)
    omega = float(np.sqrt(9.81 / 0.55))
    # the test reads gap, reach + the stone's rear bound and the longest step: 0.2 m in 0.25 s
    # needs xi - c >= 0.2 exp(-omega 0.25) = 0.06 m now
    problem = StepProblem(omega, np.array([gap_m, 0.0]), np.array([0.2, 0.0]), 0.2, (0.05, 0.25),
                          np.zeros(2), np.zeros(2))
    ctl._step_problem = lambda *args: problem
    t = float(schedule.step_t[j]) + 1e-4
    flags = np.zeros(2, bool)
    flags[lift], flags[land] = contact[0], contact[1]
    state = RobotState(t=t, x=plan.interpolate(t)[0], q=np.zeros(10), qd=np.zeros(10),
                       q_pin=np.zeros(17), v_pin=np.zeros(16), contact=flags, stone=(None, None))
    phase = ctl._hold_liftoff(state, schedule.phase_at(t), np.zeros((2, 3)))
    assert (phase.step.swing_foot is None and phase.step.hold) == held
    assert (len(ctl.schedule.steps) == len(schedule.steps) + 1) == held


@pytest.mark.parametrize("extends", [True, False], ids=["extends", "off"])
def test_a_late_liftoff_lengthens_its_step_to_the_swing_it_needs(plan, robot, extends):
    """``SwingConfig.liftoff_extends``: a foot lifting at 0.6 of its step, with too little of the
    step left for its 0.32 m swing to fit the leg's acceleration, lengthens the step to the
    shortest swing that fits (:func:`afmpc.swing.shortest_fitting_s`) and starts that swing from
    its lift-off point; the step QP then keeps the step that long. Off, the step keeps its
    duration and the foot's target is the step-timed reference's, already far along."""
    from dataclasses import replace

    from afmpc.swing import shortest_fitting_s, swing_fits

    sw = replace(SwingConfig(), liftoff_extends=extends)
    ctl = LocomotionController(robot, plan_schedule(plan), PlanReference(plan), ControllerConfig(swing=sw))
    dist = 0.30 + sw.liftoff_back_m
    t_fit = shortest_fitting_s(sw, dist, 0.0, 1.0)
    j = next(i for i, s in enumerate(ctl.schedule.steps)
             if i > 0 and s.swing_foot is not None and swing_fits(sw, dist, s.duration_s)
             and 0.6 * s.duration_s + t_fit <= s.n_samples * DT_MAX_S)
    step, start = ctl.schedule.steps[j], ctl.schedule.step_t[j]
    foot = int(step.swing_foot)
    t_lift = start + 0.6 * step.duration_s
    assert not swing_fits(sw, dist, step.duration_s - (t_lift - start))
    p1 = ctl._foothold(j, foot, _body_state(t_lift, plan.interpolate(t_lift)[0]))
    p_feet = np.zeros((2, 3))
    p_feet[foot] = p1 - np.array([0.30, 0.0, 0.0])
    phase = ctl.schedule.phase_at(t_lift)
    scheduled = np.array(phase.step.contact)
    state = _body_state(t_lift, plan.interpolate(t_lift)[0])
    p_des = ctl._swing_references(state, phase, scheduled, scheduled.copy(), p_feet)[foot][0]
    lengthened = ctl.schedule.steps[j].duration_s
    if extends:
        own = lengthened - (t_lift - start)  # the swing's duration from its lift-off
        assert own == pytest.approx(t_fit, abs=1e-4) and swing_fits(sw, dist, own)
        np.testing.assert_allclose(p_des, p_feet[foot], atol=1e-9)  # the swing begins where the foot is
        assert ctl._swing_end[j] == pytest.approx(t_lift + own, abs=1e-12)  # the step QP's t_min_s
    else:
        assert lengthened == step.duration_s
        assert p_des[2] - p_feet[foot, 2] > 0.5 * sw.apex_m  # the step-timed swing: far up already
