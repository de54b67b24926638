"""Tracking the optimized plan (section II-B): the plan's dt, CoM path and footholds drive the loop.

The MPC takes the plan's sampling times as its own and the plan's knots as its reference; the WBC
tracks the plan's CoM trajectory linearly interpolated to 1 kHz; the swing legs aim at the plan's
footholds. Past the plan's end (it ends on the goal platform at speed) the reference continues at
the final velocity and the footholds continue with the final stride.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from afmpc.contact import MIN_STEP_WIDTH_M, ContactLimits
from afmpc.gait import GaitSchedule
from afmpc.plan import Plan
from afmpc.reference import Reference, StepPlan
from afmpc.swing import foothold
from afmpc.terrain import Terrain
from afmpc.types import BodyTarget, RobotState

#: A platform foothold keeps the whole line foot this far inside the platform's edges [m].
FOOT_MARGIN_M = 0.01


@dataclass(frozen=True)
class TrackingConfig:
    """How the swing legs follow the planned footholds.

    The planned foothold moves with the body's predicted position error at touchdown and with its
    velocity error, like a capture point: freely sideways (the stones are wide) and on the
    platforms, but on a stepping stone only within ``stone_slack_m`` of the planned point along x, so
    the foot stays on a stone the robot only knows by its centre. A line foot cannot push a roll
    moment, so sideways balance is foot placement alone: the velocity gain is the time constant
    sqrt(h/g) = 0.24 s of a 0.55 m pendulum. With the policy's 0.03 s (robot.md) the body drifted
    sideways and the robot fell on the first stones of the default test course.

    Attributes:
        feedback_gain_s: gain of the foothold correction k (v - v_plan) [s].
        position_gain: share of the CoM's predicted position error at touchdown added to the
            foothold (1: the foot keeps its planned offset from the actual body).
        stone_slack_m: largest correction along x on a stepping stone [m].
        platform_slack_m: largest correction along x on a platform [m] (the foot stays on it).
        lateral_slack_m: largest sideways correction [m]. The stones are 0.6 m wide: 0.10 instead
            of 0.05 caught more sideways drifts (seeds 2000-2099: 94 instead of 91 successes,
            seeds 3000-3099: 90 instead of 87).
        min_width_m: a foot lands at least this far to its side of the body's centre line [m].
        lateral_dcm: sideways, carry the divergent-component error (e_p + k e_v, k =
            ``feedback_gain_s``) to touchdown as the pendulum does, times exp(remaining / k),
            instead of the linear e_p + e_v remaining + k e_v (its first-order expansion).
        no_faster_than_plan: within a single-support step the plan is read at the step's phase
            (:meth:`PlanReference.plan_time`) but no further than the plan's own clock since the step
            began: a step the step QP shortened ends with part of the planned step unread, and the
            reference goes on from the next step's start. Without it a shortened step squeezes the
            plan's motion into less time, and the MPC, whose weights are on positions (300) far more
            than on velocities (1), pushes the body faster than the plan's velocity; the faster body
            shortens the next step in turn. At 0.5 m/s on seed 10700 the reference moved at 0.61 m/s
            over the stones while its velocity said 0.52, and the robot crossed at 0.62 m/s on a plan
            of 0.51. Decision seeds 10700-10759 (optimized, platforms 0.6-1.6 m; off -> on): 0.5 / 1.0
            / 1.5 / 2.0 m/s 59 / 58 / 57 / 53 -> 58 / 60 / 58 / 52 of 60, the robot at 0.5 m/s 0.65 ->
            0.62 m/s; with ``plan.stone_cop_share`` 0.6 as well 58 / 59 / 59 / 53, 0.61 m/s; checked
            on 10800-10859 (both off -> both on): 58 / 60 / 59 / 50 -> 58 / 58 / 60 / 52, 0.63 -> 0.60
            m/s. Why the robot runs ahead at all (measured on seed 10700's nominal map at 0.5 m/s,
            where it still crossed at 0.60 m/s on a 0.51 m/s plan): its steps end early, 0.015 s each
            on the platform and 0.03-0.05 s on the stones. On the platform the MPC puts the stance
            foot's centre of pressure 1.5-2.8 cm behind the foot's centre (the plan: at the centre),
            while the step QP's pendulum pivots about the foot's centre (the swinging leg, 47 % of the
            mass, moves the effective pivot from 4 cm behind early in a step to 1 cm ahead late); on
            the stones the plan brakes at the front of the stone and the robot does not. The plan's
            own effective pivot as the step QP's (the fixed point carrying the plan's divergent
            component to its touchdown: 2.5-5 cm ahead of the stone's centre on the stones, beyond the
            centre of pressure's range) crossed 59 / 58 / 57 / 53 -> 56 / 56 / 60 / 54 of those 60 at
            0.64 m/s: not kept.
        limits: the contact limits the MPC uses: their ``stone_cop_margin`` is the share of the
            nominal stone's half length the centre of pressure may use on a stepping stone.
    """

    feedback_gain_s: float = 0.24
    position_gain: float = 1.0
    stone_slack_m: float = 0.015
    platform_slack_m: float = 0.10
    lateral_slack_m: float = 0.10
    min_width_m: float = MIN_STEP_WIDTH_M
    lateral_dcm: bool = True
    no_faster_than_plan: bool = True
    limits: ContactLimits = field(default_factory=ContactLimits)


def _clip(x: float, limit: float) -> float:
    """x within +-limit (np.clip's value, without its ~4 us per scalar call)."""
    return min(max(x, -limit), limit)


class PlanReference(Reference):
    """A :class:`afmpc.reference.Reference` that reads an optimized :class:`Plan`.

    Sideways the reference is the plan's CoM path, which the MPC and the WBC pull the body back to
    in every double support while the step QP moves the feet (up to 0.22 m from the body) to
    catch the sideways divergent component. At 0.5 m/s the failures of decision seeds 9660-9699
    had peak sideways speeds of 0.7-1.05 m/s in 6 of 8 falls, the crossings 0.37-0.65 m/s.
    Measured and not kept (0.5 m/s, decision seeds 9700-9799, single supports up to 0.8 s then;
    91 of 100 crossed by that base):
    the sideways reference moved by the mean offset of the feet's last touchdowns from their
    planned footholds, so the body sways about where the feet are: 88 of 100 (4 won, 7 lost).
    And in a held lift-off (:class:`afmpc.step_events.LiftoffHold`) the plan's clock at real
    time rather than stretched over the hold and the step after it (the stretch slows the
    reference, the MPC brakes the body and the hold lasts longer: seed 9691 held 0.45 s while the
    speed fell from 0.70 to 0.14 m/s): 91 of 100, the same count (2 won, 2 lost).
    Nor the plan along the course read at the robot's own x (pitch, x, z and their rates at the
    plan time whose CoM is where the robot's is; sideways by step phase), so that a robot whose
    steps were cut short is not pulled on by a reference moved ahead: with no position error
    along x the loop tracked the plan's speed alone, ran 10 % slow in the run-up and fell at the
    first stone (seed 9901, 0.5 m/s).
    """

    def __init__(self, plan: Plan, config: TrackingConfig | None = None) -> None:
        self.plan = plan
        self.config = config if config is not None else TrackingConfig()
        # Plan step l is the schedule's l-th single-support step: a double-stance settle phase
        # before the plan starts (the MPC sees the first single support coming and moves the CoM
        # towards the stance foot, which the plan, starting in single support, cannot) and a held
        # lift-off (:class:`afmpc.controller.LiftoffHold`) take the plan's state at the touchdown
        # that begins them and shift the plan's steps later.
        steps = plan.step_schedule()
        n_stones = len(plan.terrain().stones)
        # Whether step l's swing lands on a stepping stone (not a platform): footholds P_{l+1}.
        stones = np.asarray(plan.step_stone)[1 : len(steps) + 1]
        self._on_stone = (stones > 0) & (stones < n_stones - 1)
        self._t_td = np.array([s.t_start + s.duration for s in steps])
        # Stance foothold of each step on a stepping stone: (stone centre, planned foot centre, size).
        nominal = plan.terrain().nominal()
        self._nominal = nominal
        self._stance_foot = [s.stance for s in steps]
        self._stance_stone: list[tuple[float, float, float] | None] = []
        for step in steps:
            k = int(step.stone)
            if 0 < k < n_stones - 1:
                st = nominal.stones[k]
                self._stance_stone.append((st.x, float(step.foothold[0]), st.size_x))
            else:
                self._stance_stone.append(None)
        terrain = plan.terrain()
        self._platform_x = []
        self._landing_x = []  # where each step's swing may land along x (the step QP's bounds)
        limits = self.config.limits
        for l in range(len(steps)):
            stone = terrain.stones[int(stones[l])]
            self._platform_x.append(limits.foot_range(stone.x_min, stone.x_max, FOOT_MARGIN_M))
            if self._on_stone[l]:  # the sole over the nominal top (the robot knows no other)
                top = nominal.stones[int(stones[l])]
                self._landing_x.append(limits.sole_over_range(top.x_min, top.x_max, FOOT_MARGIN_M))
            else:
                self._landing_x.append(self._platform_x[-1])
        self._stance_y = np.array([float(s.foothold[1]) for s in steps])
        self._targets = np.array([s.swing_target for s in steps])  # (S, 3) landing of step l's swing
        self._swing_foot = np.array([1 - s.stance for s in steps])
        stride = self._targets[-1] - self._targets[-2] if len(steps) >= 2 else np.zeros(3)
        self._stride = np.array([stride[0], 0.0, 0.0])
        self._x_end = plan.x[-1].copy()
        self._half_width = (
            0.5 * float(abs(self._targets[-1][1] - self._targets[-2][1])) if len(steps) > 1 else 0.08
        )
        self._t_end = plan.duration
        self._t_start = np.array([s.t_start for s in steps])
        self._duration = np.array([s.duration for s in steps])

    def nominal_terrain(self) -> Terrain:
        """The nominal map of the plan's course: the platforms, and the stepping stones' centres."""
        return self._nominal

    def plan_time(self, t: float, gait: GaitSchedule) -> float:
        """Plan time at controller time t: within a step, the same phase of the planned step (the
        controller resizes steps online, so the plan is followed by step phase, not by time)."""
        phase = gait.phase_at(t)
        i, step = phase.step_index, phase.step
        j = gait.single_support_index(i)
        if j < len(self._t_start):
            if step.hold:  # a held lift-off and the step after it follow one step of the plan
                share = (t - phase.t_step_start_s) / (step.duration_s + gait.step_duration(i + 1))
            elif i > 0 and gait.step_at(i - 1).hold:
                held = gait.step_at(i - 1).duration_s
                share = (held + phase.phase * step.duration_s) / (held + step.duration_s)
            elif step.swing_foot is None:  # a settle phase: the plan's start
                share = 0.0
            else:
                share = phase.phase
                if self.config.no_faster_than_plan:  # a step cut short does not hurry the plan
                    share = min(share, (t - phase.t_step_start_s) / self._duration[j])
            return float(self._t_start[j] + share * self._duration[j])
        return self._t_end + (t - gait.step_end(gait.single_support_step(len(self._t_start) - 1)))

    def touchdown_dcm(
        self, step_index: int, omega: float, gait: GaitSchedule, axis: int = 0
    ) -> float | None:
        """The plan's divergent component x + v/omega at the touchdown ending step ``step_index``,
        along ``axis`` (0: x, 1: y) relative to the planned foothold of that touchdown [m]; None
        outside the plan."""
        l = gait.single_support_index(step_index)
        if not 0 <= l < len(self._targets):
            return None
        x = self._x_plan(float(self._t_td[l]))
        return float(x[3 + axis] + x[9 + axis] / omega - self._targets[l][axis])

    def plan_dcm(
        self, t: float, step_index: int, omega: float, gait: GaitSchedule
    ) -> tuple[np.ndarray, float] | None:
        l = gait.single_support_index(step_index)
        if not 0 <= l < len(self._targets):
            return None
        t_plan = self.plan_time(t, gait)
        x = self._x_plan(t_plan)
        return x[3:5] + x[9:11] / omega, max(float(self._t_td[l]) - t_plan, 0.0)

    def step_plan(self, step_index: int, gait: GaitSchedule) -> StepPlan | None:
        l = gait.single_support_index(step_index)
        if not 0 <= l < len(self._targets):
            return None
        return StepPlan(
            foothold=self._targets[l].copy(),
            foothold_x_range=self._landing_x[l],
            width_m=float(self._targets[l][1] - self._stance_y[l]),
            next_duration_s=float(self._duration[min(l + 1, len(self._duration) - 1)]),
        )

    def _x(self, t: float, gait: GaitSchedule) -> np.ndarray:
        """The plan's state at controller time t (the initial knot during the settle phase)."""
        return self._x_plan(self.plan_time(t, gait))

    def _x_plan(self, t: float) -> np.ndarray:
        """The plan's state at plan time t, continued at the final velocity after its end."""
        t = max(t, 0.0)
        if t <= self._t_end:
            return self.plan.interpolate(t)[0]
        x = self._x_end.copy()
        x[3:6] += x[9:12] * (t - self._t_end)  # continue at the final velocity
        return x

    def stance_cop(
        self, step_index: int, foot: int, foot_x: float | None = None, gait: GaitSchedule | None = None
    ) -> tuple[float, float] | None:
        """On a stepping stone, the centre of pressure stays on the nominal stone's top (shrunk by
        the limits' ``stone_cop_margin``), measured from the foot centre at ``foot_x`` (None: the
        planned one); on a platform: the whole foot. ``gait`` None: ``step_index`` is the plan's."""
        if gait is not None:
            step_index = gait.single_support_index(step_index)
        if step_index < len(self._stance_foot) and self._stance_foot[step_index] != foot:
            step_index -= 1  # the other foot: still down from the previous step (late lift-off)
        if not 0 <= step_index < len(self._stance_stone):
            return None
        stone = self._stance_stone[step_index]
        if stone is None:
            return None
        stone_x, planned_x, size_x = stone
        return self.config.limits.stone_cop_interval(
            stone_x, size_x, planned_x if foot_x is None else foot_x
        )

    def body(self, t: float, state: RobotState, gait: GaitSchedule) -> BodyTarget:
        x = self._x(t, gait)
        return BodyTarget(p=x[3:6], v=x[9:12], rpy=x[0:3], omega=x[6:9])

    def x_ref(self, t: np.ndarray, state: RobotState, gait: GaitSchedule) -> np.ndarray:
        # _x at each time, the plan read once for the whole horizon (Plan.states)
        times = np.array([max(self.plan_time(float(ti), gait), 0.0) for ti in t])
        x = self.plan.states(times)
        for i in np.flatnonzero(times > self._t_end):
            x[i] = self._x_plan(float(times[i]))
        return x

    def foothold(self, step_index: int, foot: int, state: RobotState, gait: GaitSchedule) -> np.ndarray:
        t_td = gait.step_end(step_index)
        step_index = gait.single_support_index(step_index)
        if step_index < len(self._targets):
            target = self._targets[step_index].copy()
            cfg = self.config
            # The body's error against the plan now, carried to touchdown: a body ahead of (or faster
            # than) the plan needs its foot further ahead to brake, as the policy of eq. 6g would
            # place it. (Not the body's straight-line prediction against the plan's touchdown state,
            # which is off by the plan's own acceleration: in the run-up it pulled the footholds of a
            # robot on its plan back by up to 10 cm, the steps were cut short and the robot ran
            # 1.60 m/s on average over the stones of 100 courses (seeds 3000-3099) instead of 1.55;
            # 88 and 87 of them succeeded.)
            remaining = max(t_td - state.t, 0.0)
            x_now = self._x(state.t, gait)
            e_p, e_v = state.x[3:5] - x_now[3:5], state.x[9:11] - x_now[9:11]
            correction = (e_p + e_v * remaining) * cfg.position_gain + cfg.feedback_gain_s * e_v
            if self._on_stone[step_index]:
                target[0] += _clip(correction[0], cfg.stone_slack_m)
            else:  # a platform: the whole line foot stays on it
                lo, hi = self._platform_x[step_index]
                x = target[0] + _clip(correction[0], cfg.platform_slack_m)
                target[0] = min(max(x, lo), hi)  # np.clip's value, without its ~4 us per scalar
            # Sideways no step timing helps: the foot moves by the body's divergent-component error
            # xi = e_p + tau e_v (tau = 1 / omega) carried to touchdown as the pendulum carries it,
            # exp(remaining / tau) (to first order in the remaining time the correction above).
            # Steps of 0.4-0.5 s at 0.5 m/s multiply it by 5-8: with the linear form the feet landed
            # too close in and the body drifted sideways off the stones (seed 6000).
            if cfg.lateral_dcm:
                tau = cfg.feedback_gain_s
                correction[1] = (e_p[1] + tau * e_v[1]) * np.exp(remaining / tau)
            # The stones are wide, but the feet must not cross under the body.
            dy = _clip(correction[1], cfg.lateral_slack_m)
            side = 1.0 if foot == 0 else -1.0
            y_body = state.x[4] + state.x[10] * remaining
            target[1] = y_body + side * max(side * (target[1] + dy - y_body), cfg.min_width_m)
            return target
        # After the plan (on the goal platform): the inverted-pendulum policy at the final speed.
        T = float(self._t_td[-1] - self._t_td[-2]) if len(self._t_td) > 1 else 0.15
        # the plan's clock, shifted by the double support (settle phase, held lift-offs) before it
        last = gait.single_support_step(len(self._targets) - 1)
        t_double = sum(s.duration_s for s in gait.steps[:last] if s.swing_foot is None)
        t_td = float(self._t_td[-1]) + t_double + T * (step_index - len(self._targets) + 1)
        remaining = max(t_td - state.t, 0.0)
        side = 1.0 if foot == 0 else -1.0
        p = state.x[3:5] + state.x[9:11] * remaining
        # with the tracker's velocity gain: the policy's own 0.03 s lets the body drift sideways
        xy = foothold(
            p + np.array([0.0, side * self._half_width]),
            state.x[9:11],
            self._x_end[9:11],
            T,
            feedback_gain_s=self.config.feedback_gain_s,
        )
        return np.array([xy[0], xy[1], self._targets[-1][2]])


def plan_schedule(
    plan: Plan, settle_s: float = 0.0, settle_dt_s: float = 0.03, swing_samples: int | None = None
) -> GaitSchedule:
    """The plan's gait: one step per planned step, the planned dt, the planned stance feet, and its
    planned double supports (``Plan.step_swing_knots``; with ``swing_samples`` too, a longer step's
    first samples in double support: ``GaitSchedule.walking``)."""
    swing = [int(n) for n in plan.step_swing_knots]
    if swing_samples is not None:
        swing = [min(n, swing_samples) for n in swing]
    return GaitSchedule.walking(
        [float(dt) for dt in plan.step_dt],
        first_stance=int(plan.step_stance[0]),
        settle_s=settle_s,
        settle_dt_s=settle_dt_s,
        n_samples=[int(n) for n in plan.step_knots],
        swing_samples=swing,
    )

