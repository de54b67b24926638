"""One controller factory per walking mode: what ``afmpc walk``, the sweep, the benchmarks and the
tests run is built here, from the same options, so a benchmark measures the controller users run.

Walking modes (the paper's three cases):

* ``fixed``: the same sampling time every step (0.03 s, a 0.3 s gait cycle), footholds from the
  inverted-pendulum policy (case 1); at a speed where the paper's five-knot step at DT_MAX_S is
  shorter than the course's mean stone gap, more knots per step (:func:`fixed_step_knots`);
* ``manual``: adaptive frequency with periods picked step by step from the stone ahead, gap / speed
  with the fewest knots that keep dt <= DT_MAX_S (:func:`afmpc.contact.knots_for_period`), clipped
  to the dt bounds, footholds still from the policy (case 2);
* ``optimized``: the trajectory optimization's plan on the nominal map, tracked by the MPC (its dt
  sequence and CoM path), the swing legs (its footholds) and the WBC (its 1 kHz CoM path) (case 3).

And the double-stance height experiment (Fig. 5): :func:`height_controller`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from afmpc.contact import (
    DT_MAX_S,
    DT_MIN_S,
    KNOTS_PER_STEP,
    MAX_STEP_LENGTH_M,
    knots_for_period,
)
from afmpc.controller import ControllerConfig, LocomotionController
from afmpc.dynamics import SrbParams
from afmpc.errors import ConfigError
from afmpc.gait import GaitSchedule
from afmpc.model import RobotModel
from afmpc.mpc import MpcConfig
from afmpc.plan import Plan
from afmpc.reference import (
    HeightReference,
    SpeedProfile,
    VelocityReference,
    ramp_for_speed,
    step_dt_for_speed,
)
from afmpc.step_events import StepQp
from afmpc.terrain import Stone, Terrain
from afmpc.tracking import PlanReference, plan_schedule
from afmpc.types import MODES, RobotState

#: Speed-up ramp of the policy modes on a course [s] (see WalkOptions.ramp_s).
COURSE_RAMP_S = 1.0


def controller_config(
    controller: str = "mpc+wbc",
    mpc_inertia: tuple[float, float, float] | None = None,
    step_qp: bool = True,
) -> ControllerConfig:
    """Default settings with the three choices the command line exposes: the torque mapping, the
    MPC rigid body's inertia (diagonal, kg m^2; None: the authors') and the step QP instead of the
    step-timing and foothold rules (:class:`afmpc.step_events.StepQp`)."""
    mpc = MpcConfig()
    if mpc_inertia is not None:
        mpc = MpcConfig(srb=SrbParams(inertia_body=np.diag(mpc_inertia)))
    return ControllerConfig(controller=controller, mpc=mpc, step_qp=StepQp(enabled=step_qp))


@dataclass(frozen=True)
class WalkOptions:
    """Options of a walking run.

    Attributes:
        mode: "fixed", "manual" or "optimized".
        speed_mps: commanded forward speed [m/s].
        duration_s: simulated time limit [s]; None: until success or ``max_duration_s``.
        fixed_dt_s: sampling time of the fixed mode and of the run-up in the manual mode [s];
            None: from the speed, :func:`afmpc.reference.step_dt_for_speed` (0.225 m steps).
        settle_s: double stance before the first step (fixed and manual modes) [s].
        plan_settle_s: double stance before the plan starts (optimized mode) [s]. Off by default:
            measured on 8 courses, a 0.2 s settle cut the stones crossed from 33/48 to 21/48.
        swing_samples: a step of more samples than this (a slow step: the plan gives a step
            longer than 5 DT_MAX_S more samples) swings in its last ``swing_samples`` samples and
            stands on both feet before (fixed and optimized modes; :meth:`GaitSchedule.walking`);
            None: single support throughout. Off by default. With 5 (the paper's 5-sample swing,
            the rest of a long step on both feet; the planner still plans it in single support)
            the optimized mode crossed 5/15 courses at 0.5 m/s, as without it (seeds 9420-9434).
            Its failures were 3 goals reached with a touchdown off a stone top, 4 calf contacts,
            3 falls; without it, 7 calf/thigh contacts, 3 falls. At 1.0 and 1.5 m/s 15/15 with and
            without. The CoM rode higher (RMS height error 1.7 cm against 0.6 at 0.5 m/s), the
            lightly loaded stance foot chattered on its stone in double support, and a 15 N
            least normal force (``ContactLimits.f_min_n``, MPC and WBC) did not help: 4/15.
        ramp_s: speed-up ramp from standstill to ``speed_mps`` (fixed/manual modes) [s]; None: on
            flat ground as fast as the footholds can follow, :func:`afmpc.reference.ramp_for_speed`
            (1 m/s^2, with the acceleration fed forward into the footholds), on a course
            ``COURSE_RAMP_S`` (and no feedforward): on the 1.2 m run-up of seeds 2000-2004 at
            1.5 m/s the 1.5 s ramp cut the fixed mode's stones from 28/37 to 6/37 and the manual
            mode's from 37/37 to 25/37, the feedforward with a 1 s ramp to 9/37 and 24/37. A run-up
            that follows from the platform's length is the planner's job (issue 11, item 1); until
            the policy modes have one, they keep the ramp they were measured with on courses.
        max_duration_s: hard cap on the simulated time [s].
        controller: controller settings (MPC, WBC, swing).
    """

    mode: str = "optimized"
    speed_mps: float = 1.5
    duration_s: float | None = None
    fixed_dt_s: float | None = None
    settle_s: float = 0.2
    plan_settle_s: float = 0.0
    swing_samples: int | None = None
    ramp_s: float | None = None
    max_duration_s: float = 30.0
    controller: ControllerConfig = field(default_factory=ControllerConfig)

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ConfigError(f"mode must be one of {MODES}, got {self.mode!r}")
        if not 0.1 <= self.speed_mps <= 2.5:
            raise ConfigError(f"speed must be in [0.1, 2.5] m/s, got {self.speed_mps}")
        if self.fixed_dt_s is None:
            object.__setattr__(self, "fixed_dt_s", step_dt_for_speed(self.speed_mps))
        if not DT_MIN_S <= self.fixed_dt_s <= DT_MAX_S:
            raise ConfigError(f"fixed dt must be in [{DT_MIN_S}, {DT_MAX_S}] s, got {self.fixed_dt_s}")
        if self.duration_s is not None and not 0.0 < self.duration_s <= 600.0:
            raise ConfigError(f"duration must be in (0, 600] s, got {self.duration_s}")
        if self.swing_samples is not None:
            if isinstance(self.swing_samples, bool) or not isinstance(self.swing_samples, int):
                raise ConfigError(f"swing_samples must be an int or None, got {self.swing_samples!r}")
            if self.swing_samples < 1:
                raise ConfigError(f"swing_samples must be >= 1, got {self.swing_samples}")
            if self.mode == "manual":  # its period picker resizes whole steps, holds included
                raise ConfigError("swing_samples applies to the fixed and optimized modes, not manual")

    def ramp_duration_s(self, flat: bool) -> float:
        """The speed-up ramp [s] on flat ground or on a course (see ``ramp_s``)."""
        if self.ramp_s is not None:
            return self.ramp_s
        return ramp_for_speed(self.speed_mps) if flat else COURSE_RAMP_S

    @property
    def time_limit_s(self) -> float:
        """Simulated time the run may take [s]."""
        return self.duration_s if self.duration_s is not None else self.max_duration_s


@dataclass(frozen=True)
class HeightOptions:
    """The double-stance height-tracking experiment.

    Attributes:
        amplitude_m, frequency_hz: sinusoidal CoM height command z0 + A sin(2 pi f t).
        duration_s: simulated time [s]; start_s: when the sinusoid starts [s].
        mpc_dt_s: MPC sampling time while standing [s] (the MPC runs at 1 / mpc_dt_s Hz).
    """

    amplitude_m: float = 0.05
    frequency_hz: float = 2.0
    duration_s: float = 6.0
    start_s: float = 0.5
    mpc_dt_s: float = 0.04
    controller: ControllerConfig = field(default_factory=ControllerConfig)

    def __post_init__(self) -> None:
        if not 0.0 <= self.amplitude_m <= 0.12:
            raise ConfigError(f"amplitude must be in [0, 0.12] m, got {self.amplitude_m}")
        if not 0.0 < self.frequency_hz <= 5.0:
            raise ConfigError(f"frequency must be in (0, 5] Hz, got {self.frequency_hz}")
        if not 0.0 < self.duration_s <= 120.0:
            raise ConfigError(f"duration must be in (0, 120] s, got {self.duration_s}")
        if not DT_MIN_S <= self.mpc_dt_s <= DT_MAX_S:
            raise ConfigError(f"MPC dt must be in [{DT_MIN_S}, {DT_MAX_S}] s, got {self.mpc_dt_s}")


def flat_terrain(length_m: float = 25.0) -> Terrain:
    """A long flat start platform and a goal platform: walking on flat ground."""
    start = Stone(x=length_m / 2.0 - 0.2, top=0.0, size_x=length_m, size_y=1.0, shape="flat")
    goal = Stone(x=length_m + 0.3, top=0.0, size_x=1.0, size_y=1.0, shape="flat")
    return Terrain((start, goal))


def nominal_height(terrain: Terrain) -> Callable[[float], float]:
    """Foot-height lookup the policy modes use: the nominal map (start platform height)."""
    top = terrain.start.top
    return lambda x: top


#: Called before every control tick with the simulator and the controller (the manual mode's
#: period picker): (sim, controller) -> None.
OnTick = Callable[[object, LocomotionController], None]


@dataclass
class WalkSetup:
    """A walking controller ready to run, and the per-tick hook its mode needs (or None)."""

    controller: LocomotionController
    on_tick: OnTick | None = None


class ManualPeriods:
    """Case 2: at each step's start, the period is the gap to the stone ahead over the speed.

    The stone ahead of the stance foot is the first stepping stone (or the goal platform) whose
    centre lies at least ``min_step_m`` ahead. From the start platform the run-up keeps the fixed
    period while the first stone is farther than the paper's longest step (speed x 5 DT_MAX_S);
    from a stone on, each step goes to the next stone, however slow (at most the leg's
    ``MAX_STEP_LENGTH_M``). (With speed x ``MAX_STEP_PERIOD_S`` for the run-up too, a stone 1.2 m
    ahead was taken in one step at 1.5 m/s and the mode crossed 0/50 courses of seeds 1000-1049,
    7/50 before; capped at the leg's 0.5 m, 2/50.)
    """

    def __init__(self, terrain: Terrain, speed_mps: float, run_up_dt_s: float, min_step_m: float = 0.08):
        nominal = terrain.nominal()
        self.targets = np.array([s.x for s in nominal.stepping_stones] + [nominal.goal.x_min + 0.1])
        self.speed = speed_mps
        self.run_up_dt = run_up_dt_s
        self.min_step = min_step_m
        self._last_step = -1

    def periods_from(self, x_stance: float, n: int, run_up_knots: int) -> list[tuple[float, int]]:
        """(dt, knots) of the next ``n`` steps for a stance foot at ``x_stance``; the run-up's steps
        keep ``run_up_knots``."""
        out, x = [], x_stance
        run_up_reach = min(self.speed * KNOTS_PER_STEP * DT_MAX_S, MAX_STEP_LENGTH_M)
        for _ in range(n):
            ahead = self.targets[self.targets > x + self.min_step]
            on_course = x >= self.targets[0] - self.min_step
            reach = MAX_STEP_LENGTH_M if on_course else run_up_reach
            if ahead.size == 0 or ahead[0] - x > reach:
                dt, knots = self.run_up_dt, run_up_knots
                x += self.speed * knots * dt
            else:
                period = (ahead[0] - x) / self.speed
                knots = knots_for_period(period)
                dt = float(np.clip(period / knots, DT_MIN_S, DT_MAX_S))
                x = ahead[0]
            out.append((dt, knots))
        return out

    def __call__(self, sim, ctl: LocomotionController) -> None:
        phase = ctl.schedule.phase_at(sim.time_s)
        if phase.step_index == self._last_step or phase.step.swing_foot is None:
            return
        self._last_step = phase.step_index
        stance = 1 - phase.step.swing_foot
        ctl.robot.update(sim.state().q_pin)
        x_stance = float(ctl.robot.foot_positions()[stance, 0])
        old = ctl.schedule.steps
        j = phase.step_index
        if j >= len(old):
            return
        new = self.periods_from(x_stance, len(old) - j, old[-1].n_samples)
        steps = list(old[:j]) + [
            replace(s, dt_s=dt, n_samples=knots) for s, (dt, knots) in zip(old[j:], new, strict=True)
        ]
        ctl.set_schedule(GaitSchedule(steps))


def fixed_step_knots(course: Terrain, speed_mps: float, dt_s: float) -> int:
    """Samples per step of the fixed mode: :data:`KNOTS_PER_STEP`, unless the course's mean
    centre distance between consecutive stepping stones exceeds what five samples of DT_MAX_S
    cover at the speed; then the fewest samples of ``dt_s`` whose step covers it (the manual mode's
    and the planner's rule at the fixed dt). Fewer than two stepping stones: five."""
    xs = [s.x for s in course.nominal().stepping_stones]
    if len(xs) < 2:
        return KNOTS_PER_STEP
    mean_gap = float(np.mean(np.diff(xs)))
    if mean_gap <= speed_mps * KNOTS_PER_STEP * DT_MAX_S:
        return KNOTS_PER_STEP
    return knots_for_period(mean_gap / speed_mps, dt_s)


def policy_controller(
    robot: RobotModel,
    state: RobotState,
    options: WalkOptions,
    course: Terrain,
    step_dt_s: Sequence[float] | None = None,
    flat: bool = False,
) -> LocomotionController:
    """The fixed and manual modes' loop: a speed command (ramped up after a settle phase) and the
    inverted-pendulum foothold policy with the swing config's feedback gain.

    ``step_dt_s``: the sampling time of every step (default: ``options.fixed_dt_s`` throughout);
    every step has :func:`fixed_step_knots` samples in the fixed mode, :data:`KNOTS_PER_STEP` in the
    manual mode, whose run-up keeps them (:class:`ManualPeriods` sets the steps onto stones), as
    the planner's run-up does: at 0.5 m/s (seeds 6000-6009) the manual mode with 15-sample run-up
    steps fell on the start platform after 0.3-1.6 m.
    ``flat``: flat ground (the ramp and its feedforward, see :class:`WalkOptions`).
    """
    if options.mode == "fixed":
        knots = fixed_step_knots(course, options.speed_mps, options.fixed_dt_s)
    else:
        knots = KNOTS_PER_STEP
    if step_dt_s is None:
        n_steps = int(options.time_limit_s / (knots * DT_MIN_S)) + 10
        step_dt_s = [options.fixed_dt_s] * n_steps
    schedule = GaitSchedule.walking(
        step_dt_s,
        settle_s=options.settle_s,
        settle_dt_s=options.fixed_dt_s,
        n_samples=[knots] * len(step_dt_s),
        swing_samples=options.swing_samples,
    )
    ramp_s = options.ramp_duration_s(flat)
    profile = SpeedProfile(options.speed_mps, start_s=options.settle_s, ramp_s=ramp_s)
    ref = VelocityReference(
        robot,
        profile,
        state.x[3:6],
        feedback_gain_s=options.controller.swing.feedback_gain_s,
        ground_height=nominal_height(course),
        accel_feedforward=flat,
    )
    return LocomotionController(robot, schedule, ref, options.controller)


def plan_controller(robot: RobotModel, plan: Plan, options: WalkOptions) -> LocomotionController:
    """The optimized mode's loop for ``plan``: its periods, CoM path and footholds."""
    schedule = plan_schedule(plan, options.plan_settle_s, options.fixed_dt_s, options.swing_samples)
    # the stone CoP ranges the tracker hands the MPC and WBC come from their own limits
    tracking = replace(options.controller.tracking, limits=options.controller.mpc.limits)
    reference = PlanReference(plan, tracking)
    return LocomotionController(robot, schedule, reference, options.controller)


def walk_controller(
    robot: RobotModel,
    state: RobotState,
    course: Terrain,
    options: WalkOptions,
    plan: Plan | None = None,
    flat: bool = False,
) -> WalkSetup:
    """The controller of ``options.mode`` for a robot starting in ``state`` on ``course``."""
    if options.mode == "optimized":
        if flat:
            raise ConfigError("the optimized mode needs a course to plan on (use --terrain or --seed)")
        if plan is None:
            raise ConfigError("the optimized mode needs a plan")
        return WalkSetup(plan_controller(robot, plan, options))
    ctl = policy_controller(robot, state, options, course, flat=flat)
    on_tick = None
    if options.mode == "manual" and not flat:
        on_tick = ManualPeriods(course, options.speed_mps, options.fixed_dt_s)
    return WalkSetup(ctl, on_tick)


def height_controller(
    robot: RobotModel, state: RobotState, options: HeightOptions
) -> tuple[LocomotionController, HeightReference]:
    """The height experiment's loop: double stance, feet where they stand, the sinusoidal command."""
    robot.update(state.q_pin)
    ref = HeightReference(
        p0=state.x[3:6].copy(),
        feet=robot.foot_positions(),
        amplitude_m=options.amplitude_m,
        frequency_hz=options.frequency_hz,
        start_s=options.start_s,
    )
    schedule = GaitSchedule.standing(options.duration_s + 1.0, options.mpc_dt_s)
    return LocomotionController(robot, schedule, ref, options.controller), ref
