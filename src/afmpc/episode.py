"""One simulated run: build the controller for a mode, step the simulator, log, and summarize.

Walking modes (the paper's three cases):

* ``fixed``: the same sampling time every step (0.03 s, a 0.3 s gait cycle), footholds from the
  inverted-pendulum policy (case 1);
* ``manual``: adaptive frequency with periods picked step by step from the stone ahead, gap / speed
  clipped to the dt bounds, footholds still from the policy (case 2);
* ``optimized``: the trajectory optimization's plan on the nominal map, tracked by the MPC (its dt
  sequence and CoM path), the swing legs (its footholds) and the WBC (its 1 kHz CoM path) (case 3).
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from afmpc.contact import foot_geometry
from afmpc.controller import ControllerConfig, LocomotionController
from afmpc.errors import ConfigError
from afmpc.gait import DT_MAX_S, DT_MIN_S, KNOTS_PER_STEP, GaitSchedule
from afmpc.model import RobotModel
from afmpc.reference import HeightReference, SpeedProfile, VelocityReference
from afmpc.sim import Logger, Simulator
from afmpc.terrain import Stone, Terrain

MODES = ("fixed", "manual", "optimized")


@dataclass(frozen=True)
class WalkOptions:
    """Options of a walking run.

    Attributes:
        mode: "fixed", "manual" or "optimized".
        speed_mps: commanded forward speed [m/s].
        duration_s: simulated time limit [s]; None: until success or ``max_duration_s``.
        fixed_dt_s: sampling time of the fixed mode and of the run-up in the manual mode [s].
        settle_s: double stance before the first step (fixed and manual modes) [s].
        plan_settle_s: double stance before the plan starts (optimized mode) [s]. Off by default:
            measured on 8 courses, a 0.2 s settle cut the stones crossed from 33/48 to 21/48.
        ramp_s: speed-up ramp from standstill to ``speed_mps`` (fixed/manual modes) [s].
        success_margin_m: success when the CoM passes the goal platform's near edge by this [m]
            with a foot on the goal platform.
        max_duration_s: hard cap on the simulated time [s].
        controller: controller settings (MPC, WBC, swing).
    """

    mode: str = "optimized"
    speed_mps: float = 1.5
    duration_s: float | None = None
    fixed_dt_s: float = 0.03
    settle_s: float = 0.2
    plan_settle_s: float = 0.0
    ramp_s: float = 1.0
    success_margin_m: float = 0.3
    max_duration_s: float = 30.0
    controller: ControllerConfig = field(default_factory=ControllerConfig)

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ConfigError(f"mode must be one of {MODES}, got {self.mode!r}")
        if not 0.1 <= self.speed_mps <= 2.5:
            raise ConfigError(f"speed must be in [0.1, 2.5] m/s, got {self.speed_mps}")
        if not DT_MIN_S <= self.fixed_dt_s <= DT_MAX_S:
            raise ConfigError(f"fixed dt must be in [{DT_MIN_S}, {DT_MAX_S}] s, got {self.fixed_dt_s}")
        if self.duration_s is not None and not 0.0 < self.duration_s <= 600.0:
            raise ConfigError(f"duration must be in (0, 600] s, got {self.duration_s}")


def flat_terrain(length_m: float = 25.0) -> Terrain:
    """A long flat start platform and a goal platform: walking on flat ground."""
    start = Stone(x=length_m / 2.0 - 0.2, top=0.0, size_x=length_m, size_y=1.0, shape="flat")
    goal = Stone(x=length_m + 0.3, top=0.0, size_x=1.0, size_y=1.0, shape="flat")
    return Terrain((start, goal))


def nominal_height(terrain: Terrain) -> Callable[[float], float]:
    """Foot-height lookup the policy modes use: the nominal map (start platform height)."""
    top = terrain.start.top
    return lambda x: top


# ---------------------------------------------------------------------------- the sim loop
@dataclass
class Episode:
    """What a run produced: the log (1 kHz), why it stopped, and timings."""

    log: dict[str, np.ndarray]
    reason: str
    fell: bool
    wall_s: float
    sim_s: float
    mpc_failures: int
    wbc_failures: int

    @property
    def real_time_factor(self) -> float:
        return self.sim_s / self.wall_s if self.wall_s > 0 else float("inf")


def simulate(
    sim: Simulator,
    controller: LocomotionController,
    duration_s: float,
    stop: Callable[[Simulator], str | None] | None = None,
    on_tick: Callable[[Simulator, LocomotionController], None] | None = None,
    progress: bool = False,
    desc: str = "sim",
) -> Episode:
    """Run the closed loop until ``duration_s``, a fall, or ``stop`` returns a reason."""
    log = Logger()
    robot = controller.robot
    n_ticks = round(duration_s / sim.config.control_dt_s)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=n_ticks, desc=desc, unit="ms", leave=False, mininterval=0.5)
    reason, fell = "duration reached", False
    t0 = time.perf_counter()
    for _ in range(n_ticks):
        if on_tick is not None:
            on_tick(sim, controller)
        st = sim.state()
        tau, info = controller.step(st)
        phase = controller.schedule.phase_at(st.t)
        log.log(
            t=st.t,
            x=st.x,
            qpos=sim.data.qpos[:17],
            q=st.q,
            tau=tau,
            u=info.u_applied,
            u_mpc=info.u_mpc,
            contact=st.contact,
            stance=info.stance,
            foot=robot.foot_positions(),  # the controller updated the model for st
            foot_target=info.swing_target,
            p_ref=info.target.p,
            v_ref=info.target.v,
            mpc_solved=info.mpc_solved,
            mpc_ms=info.mpc_ms,
            wbc_ms=info.wbc_ms,
            step_index=phase.step_index,
            step_dt=phase.step.dt_s,
            stone=[-1 if s is None else s for s in st.stone],
        )
        sim.step(tau)
        if bar is not None:
            bar.update(1)
        why = sim.fall_reason()
        if why is not None:
            reason, fell = why, True
            break
        if stop is not None:
            why = stop(sim)
            if why is not None:
                reason = why
                break
    wall = time.perf_counter() - t0
    if bar is not None:
        bar.close()
    arrays = log.arrays()
    return Episode(
        log=arrays,
        reason=reason,
        fell=fell,
        wall_s=wall,
        sim_s=float(arrays["t"][-1] + sim.config.control_dt_s) if len(arrays.get("t", [])) else 0.0,
        mpc_failures=controller.mpc_failures,
        wbc_failures=controller.wbc_failures,
    )


def _foot_positions(robot: RobotModel, q_pin: np.ndarray) -> np.ndarray:
    robot.update(q_pin)
    return robot.foot_positions()


def _stats_ms(values: np.ndarray) -> dict[str, float]:
    values = values[values > 0.0]
    if values.size == 0:
        return {"median": float("nan"), "p99": float("nan")}
    return {"median": float(np.median(values)), "p99": float(np.percentile(values, 99))}


# ---------------------------------------------------------------------------- height (Fig. 5)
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


#: Ticks of the tracking window below which the height errors are not reported (the robot fell).
MIN_TRACKING_TICKS = 100


def run_height(options: HeightOptions, robot: RobotModel | None = None, progress: bool = False):
    """Stand on flat ground and track the height command; returns (summary dict, episode)."""
    robot = robot if robot is not None else RobotModel()
    sim = Simulator(flat_terrain(3.0), robot)
    st = sim.state()
    ref = HeightReference(
        p0=st.x[3:6].copy(),
        feet=_foot_positions(robot, st.q_pin),
        amplitude_m=options.amplitude_m,
        frequency_hz=options.frequency_hz,
        start_s=options.start_s,
    )
    schedule = GaitSchedule.standing(options.duration_s + 1.0, options.mpc_dt_s)
    ctl = LocomotionController(robot, schedule, ref, options.controller)
    ep = simulate(sim, ctl, options.duration_s, progress=progress, desc=options.controller.controller)
    t = ep.log["t"]
    z_ref, _, _ = ref.height(t)
    ep.log["z_ref"] = z_ref
    err = ep.log["x"][:, 5] - z_ref
    tracking = t >= options.start_s
    # Errors over the tracking window; undefined (NaN, null in JSON) when the robot fell before it.
    has_window = int(tracking.sum()) >= MIN_TRACKING_TICKS
    summary = {
        "controller": options.controller.controller,
        "amplitude_m": options.amplitude_m,
        "frequency_hz": options.frequency_hz,
        "mpc_dt_s": options.mpc_dt_s,
        "duration_s": float(ep.sim_s),
        "fell": ep.fell,
        "reason": ep.reason,
        "rms_height_error_m": float(np.sqrt(np.mean(err[tracking] ** 2))) if has_window else float("nan"),
        "max_height_error_m": float(np.max(np.abs(err[tracking]))) if has_window else float("nan"),
        "mpc_solve_ms": _stats_ms(ep.log["mpc_ms"]),
        "wbc_solve_ms": _stats_ms(ep.log["wbc_ms"]),
        "mpc_failures": ep.mpc_failures,
        "wbc_failures": ep.wbc_failures,
        "real_time_factor": ep.real_time_factor,
    }
    return summary, ep


# ---------------------------------------------------------------------------- walking
class ManualPeriods:
    """Case 2: at each step's start, the period is the gap to the stone ahead over the speed.

    The stone ahead of the stance foot is the first stepping stone (or the goal platform) whose
    centre lies at least ``min_step_m`` ahead; while it is farther than one longest step the run-up
    keeps the fixed period. Future steps get the periods of the following gaps, so the MPC horizon
    sees them.
    """

    def __init__(self, terrain: Terrain, speed_mps: float, run_up_dt_s: float, min_step_m: float = 0.08):
        nominal = terrain.nominal()
        self.targets = np.array([s.x for s in nominal.stepping_stones] + [nominal.goal.x_min + 0.1])
        self.speed = speed_mps
        self.run_up_dt = run_up_dt_s
        self.min_step = min_step_m
        self._last_step = -1

    def periods_from(self, x_stance: float, n: int) -> list[float]:
        """dt of the next ``n`` steps for a stance foot at ``x_stance``."""
        out, x = [], x_stance
        max_step = self.speed * KNOTS_PER_STEP * DT_MAX_S
        for _ in range(n):
            ahead = self.targets[self.targets > x + self.min_step]
            if ahead.size == 0 or ahead[0] - x > max_step:
                dt = self.run_up_dt
                x += self.speed * KNOTS_PER_STEP * dt
            else:
                gap = ahead[0] - x
                dt = float(np.clip(gap / self.speed / KNOTS_PER_STEP, DT_MIN_S, DT_MAX_S))
                x = ahead[0]
            out.append(dt)
        return out

    def __call__(self, sim: Simulator, ctl: LocomotionController) -> None:
        phase = ctl.schedule.phase_at(sim.time_s)
        if phase.step_index == self._last_step or phase.step.swing_foot is None:
            return
        self._last_step = phase.step_index
        stance = 1 - phase.step.swing_foot
        x_stance = float(_foot_positions(ctl.robot, sim.state().q_pin)[stance, 0])
        old = ctl.schedule.steps
        j = phase.step_index
        if j >= len(old):
            return
        new_dt = self.periods_from(x_stance, len(old) - j)
        steps = list(old[:j]) + [replace(s, dt_s=dt) for s, dt in zip(old[j:], new_dt, strict=True)]
        ctl.set_schedule(GaitSchedule(steps))


def _goal_stop(terrain: Terrain, margin_m: float) -> Callable[[Simulator], str | None]:
    """The goal is reached when the trunk passes its near edge by ``margin_m`` with a foot on it
    (a robot diving past the line from the last stone has not reached it)."""
    x_goal = terrain.goal.x_min + margin_m
    goal = len(terrain.stones) - 1

    def stop(sim: Simulator) -> str | None:
        if sim.data.qpos[0] >= x_goal and goal in sim.foot_contacts()[1]:
            return "reached the goal"
        return None

    return stop


def run_walk(
    terrain: Terrain | None,
    options: WalkOptions,
    robot: RobotModel | None = None,
    progress: bool = False,
    plan=None,
):
    """Walk on a course (or flat ground when ``terrain`` is None); returns (summary, episode, extra).

    ``plan`` (an :class:`afmpc.plan.Plan`) is required by the optimized mode.
    """
    robot = robot if robot is not None else RobotModel()
    flat = terrain is None
    course = flat_terrain() if flat else terrain
    sim = Simulator(course, robot)
    st = sim.state()
    on_tick = None
    extra: dict = {}
    if options.mode == "optimized":
        if flat:
            raise ConfigError("the optimized mode needs a course to plan on (use --terrain or --seed)")
        if plan is None:
            raise ConfigError("the optimized mode needs a plan")
        from afmpc.tracking import plan_controller

        ctl = plan_controller(robot, plan, options, st)
        extra["plan"] = plan
    else:
        max_t = options.duration_s if options.duration_s is not None else options.max_duration_s
        n_steps = int(max_t / (KNOTS_PER_STEP * DT_MIN_S)) + 10
        schedule = GaitSchedule.walking(
            [options.fixed_dt_s] * n_steps, settle_s=options.settle_s, settle_dt_s=options.fixed_dt_s
        )
        profile = SpeedProfile(options.speed_mps, start_s=options.settle_s, ramp_s=options.ramp_s)
        ref = VelocityReference(
            robot,
            schedule,
            profile,
            st.x[3:6],
            ground_height=nominal_height(course),
            feedback_gain_s=options.controller.swing.feedback_gain_s,
        )
        ctl = LocomotionController(robot, schedule, ref, options.controller)
        if options.mode == "manual" and not flat:
            on_tick = ManualPeriods(course, options.speed_mps, options.fixed_dt_s)
    duration = options.duration_s if options.duration_s is not None else options.max_duration_s
    stop = None if flat else _goal_stop(course, options.success_margin_m)
    ep = simulate(sim, ctl, duration, stop=stop, on_tick=on_tick, progress=progress, desc=options.mode)
    summary = summarize_walk(course, ep, options, flat)
    if plan is not None:
        summary["footholds"] = foothold_errors(
            planned_landings(plan), summary["touchdowns"], summary["duration_s"]
        )
        on_stones = [
            abs(f["error_m"])
            for f in summary["footholds"]
            if f["error_m"] is not None and 0 < f["stone"] < len(course.stones) - 1
        ]
        summary["foothold_error_median_m"] = float(np.median(on_stones)) if on_stones else float("nan")
    return summary, ep, extra


# ---------------------------------------------------------------------------- the summary
def touchdowns(log: dict[str, np.ndarray]) -> list[dict]:
    """Every touchdown: first tick of each contact interval after a swing, per foot."""
    out = []
    contact = log["contact"].astype(bool)
    for foot in range(2):
        onset = np.flatnonzero(contact[1:, foot] & ~contact[:-1, foot]) + 1
        for i in onset:
            out.append(
                {
                    "t": float(log["t"][i]),
                    "foot": foot,
                    "tick": int(i),
                    "p": log["foot"][i, foot].copy(),
                    "stone": int(log["stone"][i, foot]),
                    "step_index": int(log["step_index"][i]),
                }
            )
    out.sort(key=lambda d: d["t"])
    return out


#: The overlap of the line foot with a stone top that counts as standing on it [m].
MIN_OVERLAP_M = 0.01


def _on_stone(terrain: Terrain, td: dict) -> bool:
    """A touchdown is on a stone when the foot touches it and overlaps its top by MIN_OVERLAP_M."""
    s = td["stone"]
    if s < 0:
        return False
    stone = terrain.stones[s]
    x = td["p"][0]
    foot = foot_geometry()
    overlap = min(x + foot.toe_m, stone.x_max) - max(x - foot.heel_m, stone.x_min)
    return bool(overlap >= MIN_OVERLAP_M)


def summarize_walk(terrain: Terrain, ep: Episode, options: WalkOptions, flat: bool) -> dict:
    """The JSON summary of a walking run (see the README for the fields)."""
    log = ep.log
    t, x = log["t"], log["x"]
    tds = touchdowns(log)
    n_stones = len(terrain.stones)
    on_top = [_on_stone(terrain, td) for td in tds]
    missed = int(sum(not ok for ok in on_top))
    stepping = [
        td["stone"] for td, ok in zip(tds, on_top, strict=True) if ok and 0 < td["stone"] < n_stones - 1
    ]
    reached_goal_td = [td for td, ok in zip(tds, on_top, strict=True) if ok and td["stone"] == n_stones - 1]
    distance = float(x[-1, 3] - x[0, 3])
    if flat:
        t0 = options.settle_s + options.ramp_s + 0.5
        sel = t >= t0
        avg = float(np.mean(x[sel, 9])) if sel.sum() > 100 else float("nan")
        speed_window = [t0, float(t[-1])]
    else:
        left = np.flatnonzero(x[:, 3] > terrain.start.x_max)
        if left.size and reached_goal_td:
            i0, i1 = int(left[0]), reached_goal_td[0]["tick"]
            avg = float((x[i1, 3] - x[i0, 3]) / max(t[i1] - t[i0], 1e-9))
            speed_window = [float(t[i0]), float(t[i1])]
        else:
            avg, speed_window = float("nan"), None
    success = (not ep.fell) and (flat or (ep.reason == "reached the goal" and missed == 0))
    reason = ep.reason
    if not flat and reason == "reached the goal" and missed:
        reason = f"reached the goal, but {missed} touchdown(s) missed a stone top"
    mpc_rate = 1.0 / log["step_dt"][log["step_dt"] > 0]
    return {
        "success": bool(success),
        "reason": reason,
        "mode": options.mode,
        "controller": options.controller.controller,
        "speed_cmd_mps": options.speed_mps,
        "distance_m": distance,
        "duration_s": float(ep.sim_s),
        "avg_speed_mps": avg,
        "avg_speed_window_s": speed_window,
        "steps": len(tds),
        "missed_footholds": missed,
        "stones_reached": int(max(stepping)) if stepping else 0,
        "stepping_stones": n_stones - 2,
        "mpc_solve_ms": _stats_ms(log["mpc_ms"]),
        "wbc_solve_ms": _stats_ms(log["wbc_ms"]),
        "mpc_rate_hz": {"min": float(mpc_rate.min()), "max": float(mpc_rate.max())},
        "mpc_failures": ep.mpc_failures,
        "wbc_failures": ep.wbc_failures,
        "real_time_factor": ep.real_time_factor,
        "touchdowns": [
            {
                "t": td["t"],
                "foot": "LR"[td["foot"]],
                "x": float(td["p"][0]),
                "y": float(td["p"][1]),
                "z": float(td["p"][2]),
                "stone": td["stone"],
                "on_stone": ok,
            }
            for td, ok in zip(tds, on_top, strict=True)
        ],
    }


# ---------------------------------------------------------------------------- foothold errors
@dataclass(frozen=True)
class Landing:
    """Where and when a plan puts a swing foot down.

    Attributes:
        step: the plan step l whose swing ends here (foothold P_{l+1}).
        foot: the landing foot (0 = L, 1 = R).
        t_s: planned touchdown time [s] (the optimized mode's sim time runs with the plan's).
        x_m: planned foothold along the course [m].
        stone: stone index of the planned foothold.
        window_s: a touchdown this close in time can be this landing [s].
    """

    step: int
    foot: int
    t_s: float
    x_m: float
    stone: int
    window_s: float


def planned_landings(plan) -> list[Landing]:
    """Every swing landing of a :class:`afmpc.plan.Plan`, in step order."""
    out = []
    for step in plan.step_schedule():
        out.append(
            Landing(
                step=step.index,
                foot=1 - step.stance,
                t_s=step.t_start + step.duration,
                x_m=float(step.swing_target[0]),
                stone=int(plan.step_stone[step.index + 1]),
                # the same foot lands every two steps: half that is about one step either side
                window_s=step.duration,
            )
        )
    return out


def foothold_errors(
    landings: Sequence[Landing], touchdowns: Sequence[Mapping[str, Any]], end_s: float
) -> list[dict[str, Any]]:
    """Planned vs actual footholds, one entry per planned landing due before ``end_s``.

    A landing is matched with a touchdown of the same foot on the same stone (each touchdown at most
    once): on a stone that this foot lands on once in the plan (every stepping stone), the first
    such touchdown, whenever it came (the optimized mode resizes steps online, so touchdowns drift
    from the planned times); on a platform, where a foot lands several times, the one nearest to the
    planned time within the landing's window; failing both, a touchdown of that foot elsewhere (a
    gap, another stone) within the window. An extra touchdown (a bounce) or a skipped step thus
    does not shift the later ones. ``error_m`` is actual - planned along x [m] (positive: the foot
    landed ahead); None when no touchdown matched. ``on_stone``: the foot landed on top of the
    planned stone. ``touchdowns`` are the summary's (t, foot "L"/"R", x, stone, on_stone).
    """
    landings_on = Counter((landing.foot, landing.stone) for landing in landings)
    used: set[int] = set()
    out = []
    for landing in landings:
        if landing.t_s > end_s:
            break
        once = landings_on[(landing.foot, landing.stone)] == 1
        best, best_key = None, None
        for same_stone in (True, False):  # then any touchdown near the planned time (a miss)
            for i, td in enumerate(touchdowns):
                if i in used or "LR".index(td["foot"]) != landing.foot:
                    continue
                if same_stone != (td["stone"] == landing.stone):
                    continue
                dt = abs(td["t"] - landing.t_s)
                anytime = once and same_stone  # the first touchdown on it, whenever it came
                if not anytime and dt > landing.window_s:
                    continue
                key = td["t"] if anytime else dt
                if best_key is None or key < best_key:
                    best, best_key = i, key
            if best is not None:
                break
        entry = {
            "step": landing.step,
            "stone": landing.stone,
            "planned_x": landing.x_m,
            "actual_x": None,
            "error_m": None,
            "on_stone": False,
        }
        if best is not None:
            used.add(best)
            td = touchdowns[best]
            entry.update(
                actual_x=td["x"],
                error_m=td["x"] - landing.x_m,
                on_stone=bool(td["on_stone"] and td["stone"] == landing.stone),
            )
        out.append(entry)
    return out
