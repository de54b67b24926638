"""One simulated run: step the simulator under a controller, log every tick, and summarize.

The controllers come from :mod:`afmpc.factory` (one per walking mode), the measures of the log from
:mod:`afmpc.metrics`, and the summaries are the typed :mod:`afmpc.summary` dataclasses.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from afmpc.controller import LocomotionController
from afmpc.factory import (  # noqa: F401  (the options and terrains of a run are part of this API)
    MODES,
    HeightOptions,
    WalkOptions,
    flat_terrain,
    height_controller,
    walk_controller,
)
from afmpc.metrics import (
    GOAL_MARGIN_M,
    GOAL_REACHED,
    foothold_errors,
    plan_tracking,
    planned_landings,
    stepping_stone_error_median,
    touchdowns,
    walk_outcome,
)
from afmpc.model import RobotModel, foot_pitch
from afmpc.reproducible import blas_threads
from afmpc.sim import Logger, Simulator
from afmpc.summary import HeightSummary, RateRange, TimingStats, WalkSummary
from afmpc.terrain import Terrain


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
    on_step: Callable[[Simulator], None] | None = None,
) -> Episode:
    """Run the closed loop until ``duration_s``, a fall, or ``stop`` returns a reason.

    ``on_tick(sim, controller)`` runs before each control tick (a mode's period picker),
    ``on_step(sim)`` after the simulator stepped (an observer: a live viewer, a recorder).

    The loop runs with one BLAS thread (:func:`afmpc.reproducible.blas_threads`): OpenBLAS rounds
    differently with its thread count, and the loop's small products gain nothing from threads.
    """
    with blas_threads(1):
        return _simulate(sim, controller, duration_s, stop, on_tick, progress, desc, on_step)


def _simulate(
    sim: Simulator,
    controller: LocomotionController,
    duration_s: float,
    stop: Callable[[Simulator], str | None] | None,
    on_tick: Callable[[Simulator, LocomotionController], None] | None,
    progress: bool,
    desc: str,
    on_step: Callable[[Simulator], None] | None,
) -> Episode:
    log = Logger()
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
            foot=info.p_feet,
            foot_pitch=foot_pitch(info.foot_rotations),
            foot_target=info.swing_target,
            p_ref=info.target.p,
            v_ref=info.target.v,
            mpc_solved=info.mpc_solved,
            mpc_ms=info.mpc_ms,
            wbc_ms=info.wbc_ms,
            step_index=phase.step_index,
            step_dt=phase.step.dt_s,
            step_period=phase.step.duration_s,
            stone=[-1 if s is None else s for s in st.stone],
        )
        sim.step(tau)
        if on_step is not None:
            on_step(sim)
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


# ---------------------------------------------------------------------------- height (Fig. 5)
#: Ticks of the tracking window below which the height errors are not reported (the robot fell).
MIN_TRACKING_TICKS = 100


def run_height(
    options: HeightOptions, robot: RobotModel | None = None, progress: bool = False
) -> tuple[HeightSummary, Episode]:
    """Stand on flat ground and track the height command; returns (summary, episode)."""
    robot = robot if robot is not None else RobotModel()
    sim = Simulator(flat_terrain(3.0), robot)
    ctl, ref = height_controller(robot, sim.state(), options)
    ep = simulate(sim, ctl, options.duration_s, progress=progress, desc=options.controller.controller)
    t = ep.log["t"]
    z_ref, _, _ = ref.height(t)
    ep.log["z_ref"] = z_ref
    err = ep.log["x"][:, 5] - z_ref
    tracking = t >= options.start_s
    # Errors over the tracking window; undefined (NaN, null in JSON) when the robot fell before it.
    has_window = int(tracking.sum()) >= MIN_TRACKING_TICKS
    summary = HeightSummary(
        controller=options.controller.controller,
        amplitude_m=options.amplitude_m,
        frequency_hz=options.frequency_hz,
        mpc_dt_s=options.mpc_dt_s,
        duration_s=float(ep.sim_s),
        fell=ep.fell,
        reason=ep.reason,
        rms_height_error_m=float(np.sqrt(np.mean(err[tracking] ** 2))) if has_window else float("nan"),
        max_height_error_m=float(np.max(np.abs(err[tracking]))) if has_window else float("nan"),
        mpc_solve_ms=TimingStats.of(ep.log["mpc_ms"]),
        wbc_solve_ms=TimingStats.of(ep.log["wbc_ms"]),
        mpc_failures=ep.mpc_failures,
        wbc_failures=ep.wbc_failures,
        real_time_factor=ep.real_time_factor,
    )
    return summary, ep


# ---------------------------------------------------------------------------- walking
def goal_stop(terrain: Terrain, margin_m: float = GOAL_MARGIN_M) -> Callable[[Simulator], str | None]:
    """The goal is reached when the trunk passes its near edge by ``margin_m`` with a foot on it
    (a robot diving past the line from the last stone has not reached it)."""
    x_goal = terrain.goal.x_min + margin_m
    goal = len(terrain.stones) - 1

    def stop(sim: Simulator) -> str | None:
        if sim.data.qpos[0] >= x_goal and goal in sim.foot_contacts()[1]:
            return GOAL_REACHED
        return None

    return stop


def run_walk(
    terrain: Terrain | None,
    options: WalkOptions,
    robot: RobotModel | None = None,
    progress: bool = False,
    plan=None,
    on_step: Callable[[Simulator], None] | None = None,
) -> tuple[WalkSummary, Episode]:
    """Walk on a course (or flat ground when ``terrain`` is None); returns (summary, episode).

    ``plan`` (an :class:`afmpc.plan.Plan`) is required by the optimized mode; ``on_step(sim)`` is
    called after every control tick (e.g. :func:`afmpc.viewer.live_simulation`'s observer).
    """
    robot = robot if robot is not None else RobotModel()
    flat = terrain is None
    course = flat_terrain() if flat else terrain
    sim = Simulator(course, robot)
    setup = walk_controller(robot, sim.state(), course, options, plan, flat)
    stop = None if flat else goal_stop(course)
    ep = simulate(
        sim, setup.controller, options.time_limit_s, stop=stop, on_tick=setup.on_tick, progress=progress,
        desc=options.mode, on_step=on_step,
    )
    summary = summarize_walk(course, ep, options, flat)
    if plan is not None:
        summary.footholds = foothold_errors(planned_landings(plan), summary.touchdowns, summary.duration_s)
        summary.foothold_error_median_m = stepping_stone_error_median(summary.footholds, len(course.stones))
    return summary, ep


def summarize_walk(terrain: Terrain, ep: Episode, options: WalkOptions, flat: bool) -> WalkSummary:
    """The summary of a walking run (see the README for the fields)."""
    log = ep.log
    t, x = log["t"], log["x"]
    tds = touchdowns(log, terrain)
    n_stones = len(terrain.stones)
    missed = sum(not td.on_stone for td in tds)
    stepping = [td.stone for td in tds if td.on_stone and 0 < td.stone < n_stones - 1]
    reached_goal_td = [td for td in tds if td.on_stone and td.stone == n_stones - 1]
    if flat:
        t0 = options.settle_s + options.ramp_duration_s(flat) + 0.5
        sel = t >= t0
        avg = float(np.mean(x[sel, 9])) if sel.sum() > 100 else float("nan")
        speed_window = [t0, float(t[-1])]
    else:
        left = np.flatnonzero(x[:, 3] > terrain.start.x_max)
        if left.size and reached_goal_td:
            i0, i1 = int(left[0]), reached_goal_td[0].tick
            avg = float((x[i1, 3] - x[i0, 3]) / max(t[i1] - t[i0], 1e-9))
            speed_window = [float(t[i0]), float(t[i1])]
        else:
            avg, speed_window = float("nan"), None
    success, reason = walk_outcome(ep.fell, ep.reason, flat, missed)
    mpc_rate = 1.0 / log["step_dt"][log["step_dt"] > 0]
    return WalkSummary(
        success=bool(success),
        reason=reason,
        mode=options.mode,
        controller=options.controller.controller,
        step_qp=options.mode == "optimized" and options.controller.step_qp.enabled,
        speed_cmd_mps=options.speed_mps,
        distance_m=float(x[-1, 3] - x[0, 3]),
        duration_s=float(ep.sim_s),
        avg_speed_mps=avg,
        avg_speed_window_s=speed_window,
        steps=len(tds),
        missed_footholds=int(missed),
        stones_reached=int(max(stepping)) if stepping else 0,
        stepping_stones=n_stones - 2,
        mpc_solve_ms=TimingStats.of(log["mpc_ms"]),
        wbc_solve_ms=TimingStats.of(log["wbc_ms"]),
        mpc_rate_hz=RateRange(float(mpc_rate.min()), float(mpc_rate.max())),
        mpc_failures=ep.mpc_failures,
        wbc_failures=ep.wbc_failures,
        real_time_factor=ep.real_time_factor,
        touchdowns=tds,
        plan_tracking=plan_tracking(log, tds),
    )
