"""The control loop: gait -> adaptive-frequency MPC -> WBC + swing PD -> joint torques, at 1 kHz.

The MPC is solved at the start of every sampling interval of the gait schedule (so at 1/dt_l Hz) and
its first input is held until the next one; the WBC and the swing legs run every control tick.
In the *MPC-only* mode the stance torques are tau = -J^T u (the authors' earlier controller).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from afmpc import step_events
from afmpc.clearance import FootExtent, clearance_shape, nominal_obstacles
from afmpc.controller_config import ControllerConfig
from afmpc.dynamics import GRAVITY_MPS2, foot_input_index
from afmpc.gait import GaitSchedule, Step
from afmpc.model import LEG_JOINTS, N_LEG, RobotModel, apparent_mass, rot_z
from afmpc.mpc import Horizon, LegTorqueRows, Mpc, MpcSolution
from afmpc.qp import QpSolver
from afmpc.reference import Reference
from afmpc.step_events import LiftoffHold, StepProblem, StepQp, StepTiming, can_lift_off
from afmpc.swing import (
    gate_landing,
    landing_gate,
    liftoff_duration,
    swing_force,
    swing_shape,
    swing_trajectory,
    touchdown_band_s,
)
from afmpc.types import CONTROLLERS, ControlInfo, RobotState
from afmpc.wbc import Wbc

__all__ = ["CONTROLLERS", "ControllerConfig", "LiftoffHold", "LocomotionController", "StepQp", "StepTiming"]

HIP_YAW = LEG_JOINTS.index("hip_yaw")  # within a leg's joints


class LocomotionController:
    """``step(state)`` once per control tick returns the 10 joint torques."""

    def __init__(
        self,
        robot: RobotModel,
        schedule: GaitSchedule,
        reference: Reference,
        config: ControllerConfig | None = None,
    ) -> None:
        self.robot = robot
        self.schedule = schedule
        self.reference = reference
        self.config = config if config is not None else ControllerConfig()
        self._planned_duration = [st.duration_s for st in schedule.steps]
        self.mpc = Mpc(self.config.mpc)
        self.wbc = Wbc(robot, self.config.wbc)
        self._sample = -1
        self._solution: MpcSolution | None = None
        self._liftoff: dict[tuple[int, int], tuple[np.ndarray, float]] = {}  # (where, when) [m, s]
        # each swing's shape: (vertical_fraction, rise_end, descend_start, apex height or None,
        # timed from its lift-off)
        self._swing_vf: dict[tuple[int, int], tuple[float, float, float, float | None, bool]] = {}
        # the stones a swing clears (None: terrain unknown, the apex rule of swing_trajectory)
        sw = self.config.swing
        nominal = reference.nominal_terrain() if sw.clearance else None
        self._obstacles = None if nominal is None else nominal_obstacles(nominal, sw.clear_z_m)
        limits = self.config.mpc.limits
        self._foot_extent = FootExtent(limits.toe_m + sw.clear_x_m, limits.heel_m + sw.clear_x_m)
        self._landing: dict[tuple[int, int], np.ndarray] = {}  # the target a late foot keeps
        self._gate_map = reference.nominal_terrain() if sw.landing_gate else None
        self._gates: dict[tuple[int, int], tuple[float, float] | None] = {}  # by landing, made once
        self._com_offset0: np.ndarray | None = None  # whole CoM - trunk CoM at the start
        self._swing_end: dict[int, float] = {}  # earliest end [s] of a step lengthened for its swing
        self._step_offset: dict[int, np.ndarray] = {}  # the step QP's foothold offsets (x, y), by plan step
        self._step_solver = QpSolver(step_events.STEP_QP_SETTINGS)
        self._tau_min = -robot.tau_max  # the clip's bounds, made once
        self.mpc_failures = 0
        self.wbc_failures = 0

    def set_schedule(self, schedule: GaitSchedule) -> None:
        """Replace the gait schedule (periods chosen online); the reference reads it with every query."""
        self.schedule = schedule
        self._sample = -1  # re-solve the MPC at once with the new sampling times

    # ------------------------------------------------------------------ MPC
    def _predicted_feet(
        self, state: RobotState, p_feet_now: np.ndarray, i0: int, contact: np.ndarray
    ) -> np.ndarray:
        """Contact points (k, 2, 3) over the horizon: where stance feet are or will land."""
        k = contact.shape[0]
        out = np.empty((k, 2, 3))
        phase_now = self.schedule.phase_at(state.t)
        footholds: dict[tuple[int, int], np.ndarray] = {}  # a landing is asked for by every sample after it
        for n in range(k):
            j = self.schedule.sample(i0 + n).step_index
            for foot in range(2):
                # a stance foot lands at the end of its last swing from now on (none: it is down)
                landing = None
                if contact[n, foot]:
                    landing = self.schedule.last_swing_step(j, foot, phase_now.step_index)
                if landing is None:
                    out[n, foot] = p_feet_now[foot]  # down now (or swinging: no input)
                else:
                    p = footholds.get((landing, foot))
                    if p is None:
                        p = self._foothold(landing, foot, state)
                        footholds[landing, foot] = p
                    out[n, foot] = p
        return out

    def _horizon_cop(self, i0: int, contact: np.ndarray, p_feet: np.ndarray) -> np.ndarray | None:
        """Centre-of-pressure ranges (k, 2, 2) over the horizon, or None when the feet are whole.

        Relative to where the feet stand (or are predicted to land), ``p_feet`` (k, 2, 3): a foot that
        landed 1.5 cm ahead of its planned foothold has 1.5 cm less of the stone behind its centre."""
        default = self.config.mpc.limits.cop_interval()
        out = np.empty((contact.shape[0], 2, 2))
        narrowed = False
        for n in range(contact.shape[0]):
            j = self.schedule.sample(i0 + n).step_index
            for foot in range(2):
                cop = None
                if contact[n, foot]:
                    cop = self.reference.stance_cop(j, foot, float(p_feet[n, foot, 0]), self.schedule)
                narrowed |= cop is not None
                out[n, foot] = default if cop is None else cop
        return out if narrowed else None

    def _mpc_state(self, state: RobotState) -> tuple[np.ndarray, np.ndarray]:
        """The MPC's state x0 (12,) and the whole CoM's offset from its p_c (3,)."""
        com, vcom = self.robot.com_position(), self.robot.com_velocity()
        if self._com_offset0 is None:
            self._com_offset0 = com - state.x[3:6]
        if not self.config.mpc_whole_com:
            return state.x, com - state.x[3:6]
        # The point at the start offset from the whole CoM stands in for the trunk's CoM.
        x0 = state.x.copy()
        x0[3:6] = com - self._com_offset0
        x0[9:12] = vcom
        return x0, self._com_offset0

    def _lip(
        self, state: RobotState, j: int, p_feet: np.ndarray
    ) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        """In single-support step j: (omega, c (2,), xi (2,), x0) of the pendulum about the stance
        foot's centre of pressure c (sideways the foot itself: a line foot has no roll moment),
        xi = x + v / omega of the whole CoM (see :class:`StepTiming`), and the MPC state x0 it
        read (:meth:`_mpc_state`)."""
        stance = 1 - self.schedule.step_at(j).swing_foot
        x0, _ = self._mpc_state(state)
        h = x0[5] + self._com_offset0[2] - p_feet[stance, 2]
        omega = float(np.sqrt(GRAVITY_MPS2 / max(h, step_events.MIN_PENDULUM_HEIGHT_M)))
        cop = self.reference.stance_cop(j, stance, float(p_feet[stance, 0]), self.schedule)
        c = p_feet[stance, :2].copy()
        c[0] += 0.0 if cop is None else 0.5 * (cop[0] + cop[1])
        return omega, c, x0[3:5] + x0[9:11] / omega, x0

    def _pendulum(self, state: RobotState, j: int, p_feet: np.ndarray) -> tuple[float, float, float] | None:
        """Along x in single-support step j: (omega, xi - c, p_next + d_plan - c) of the pendulum
        about the stance foot's centre of pressure c (see :class:`StepTiming`); None without a plan."""
        omega, c, xi, _ = self._lip(state, j, p_feet)
        d_plan = self.reference.touchdown_dcm(j, omega, self.schedule)
        if d_plan is None:
            return None
        target = self.reference.foothold(j, self.schedule.step_at(j).swing_foot, state, self.schedule)[0]
        return omega, float(xi[0] - c[0]), float(target + d_plan - c[0])

    def _foothold(self, step_index: int, foot: int, state: RobotState) -> np.ndarray:
        """Touchdown point (3,) of ``foot`` ending step ``step_index``: with the step QP the plan's
        foothold moved by the QP's offset (the plan's until the QP has sized that step), otherwise
        (or past the plan) the reference's."""
        if self.config.step_qp.enabled:
            plan = self.reference.step_plan(step_index, self.schedule)
            if plan is not None:
                p = plan.foothold.copy()
                p[:2] += self._step_offset.get(self.schedule.single_support_index(step_index), 0.0)
                return p
        return self.reference.foothold(step_index, foot, state, self.schedule)

    def _step_problem(
        self, state: RobotState, j: int, p_feet: np.ndarray, elapsed_s: float
    ) -> StepProblem | None:
        """The step QP's data (:class:`StepQp`) for single-support step j, ``elapsed_s`` into it;
        None without a plan."""
        plan = self.reference.step_plan(j, self.schedule)
        if plan is None:
            return None
        omega, c, xi, x0 = self._lip(state, j, p_feet)
        b_x = self.reference.touchdown_dcm(j, omega, self.schedule)
        if b_x is None:
            return None
        b_plan = np.array([b_x, self.reference.touchdown_dcm(j, omega, self.schedule, axis=1)])
        step = self.schedule.step_at(j)
        plan_dcm = None
        if self.config.step_qp.touchdown_target == "phase":
            plan_dcm = self.reference.plan_dcm(state.t, j, omega, self.schedule)
        return step_events.step_problem(
            self.config.step_qp, plan, omega, c, xi, b_plan, x0[[4, 10]],
            step.n_samples, step.duration_s, elapsed_s, self._planned_duration[j], plan_dcm,
            self._swing_end.get(j, state.t) - state.t,  # 0 unless lengthened for its swing
        )

    def _hold_liftoff(self, state: RobotState, phase, p_feet: np.ndarray):
        """At the first sample of a single-support step, keep (or go on keeping) the old stance
        foot down while the coming step cannot carry the CoM on (:class:`LiftoffHold`)."""
        cfg = self.config.liftoff_hold
        j, step = phase.step_index, phase.step
        if not cfg.enabled or step.swing_foot is None or not 0 < j < len(self.schedule.steps):
            return phase
        if state.t - phase.t_step_start_s >= step.dt_s - 1e-9:  # not its first sample
            return phase
        stance = 1 - step.swing_foot
        prev = self.schedule.steps[j - 1]
        held = prev.hold
        if not (held or prev.swing_foot == stance):
            return phase  # after a settle phase: the clock decides
        if held and prev.duration_s + prev.dt_s > cfg.max_s + 1e-9:
            return phase
        if not state.contact[step.swing_foot] or not (state.contact[stance] or cfg.late_landing):
            return phase  # the foot to lift is up already (or a late landing, not held): the clock decides
        if self.config.step_qp.enabled:
            # the step QP's own bounds: its longest step, and the foothold as far back as it may go
            problem = self._step_problem(state, j, p_feet, 0.0)
            if problem is None:
                return phase
            omega, gap, reach = problem.omega, problem.gap[0], problem.reach[0] + problem.offset_lo[0]
            t_max = problem.t_bounds_s[1]
        else:
            pend = self._pendulum(state, j, p_feet)
            if pend is None:
                return phase
            omega, gap, reach = pend
            lengthen = cfg.lengthening * self.config.step_timing.max_lengthen_s  # within the dt bounds
            t_max = float(min(self._planned_duration[j] + lengthen, step.longest_s))
        if can_lift_off(gap, reach, omega, t_max):
            return phase
        self.set_schedule(self.schedule.with_double_support(j - 1 if held else j, step.dt_s))
        if not held:
            self._planned_duration.insert(j, 0.0)
        return self.schedule.phase_at(state.t)

    def _adapt_timing(self, state: RobotState, phase, p_feet: np.ndarray):
        """Resize the current step (see :class:`StepTiming`); returns the (new) gait phase."""
        cfg = self.config.step_timing
        j, step = phase.step_index, phase.step
        if not cfg.enabled or step.swing_foot is None:
            return phase
        if j >= len(self.schedule.steps) or phase.phase > cfg.freeze_phase:
            return phase
        pend = self._pendulum(state, j, p_feet)
        if pend is None:
            return phase
        elapsed = state.t - phase.t_step_start_s
        T = cfg.duration_s(*pend, self._planned_duration[j], elapsed, step.n_samples)
        return self._resize(state, phase, T)

    def _resize(self, state: RobotState, phase, duration_s: float):
        """The current step lasting ``duration_s`` (unchanged within 1 ms); returns the gait phase."""
        j, step = phase.step_index, phase.step
        if abs(duration_s - step.duration_s) < 1e-3:
            return phase
        steps = list(self.schedule.steps)
        steps[j] = Step(duration_s / step.n_samples, step.n_samples, step.contact)
        self.set_schedule(GaitSchedule(steps))
        return self.schedule.phase_at(state.t)

    def _adapt_step(self, state: RobotState, phase, p_feet: np.ndarray):
        """Size the current step's remaining time and its foothold by the step QP (:class:`StepQp`);
        returns the (new) gait phase."""
        j, step = phase.step_index, phase.step
        if step.swing_foot is None or j >= len(self.schedule.steps):
            return phase
        elapsed = state.t - phase.t_step_start_s
        problem = self._step_problem(state, j, p_feet, elapsed)
        if problem is None:
            return phase
        sol = step_events.solve_step_qp(problem, self.config.step_qp, self._step_solver)
        if not sol.ok:  # keep the last answer (a box-bounded convex QP: not seen)
            return phase
        self._step_offset[self.schedule.single_support_index(j)] = sol.offset
        return self._resize(state, phase, elapsed + sol.t_remaining_s)

    def _solve_mpc(self, state: RobotState, p_feet_now: np.ndarray, i0: int) -> None:
        k = self.config.mpc.horizon
        dt, contact, t_start = self.schedule.horizon(i0, k)
        t_end = t_start + dt
        x_ref = self.reference.x_ref(t_end, state, self.schedule)
        p_feet = self._predicted_feet(state, p_feet_now, i0, contact)
        cop = self._horizon_cop(i0, contact, p_feet)
        x0, com_offset = self._mpc_state(state)
        sol = self.mpc.solve(
            x0,
            Horizon(
                dt=dt,
                contact=contact,
                p_feet=p_feet,
                x_ref=x_ref,
                cop=cop,
                com_offset=com_offset if self.config.mpc_com_offset else None,
                leg_torque=LegTorqueRows.of(self.robot, float(x0[2]), contact)
                if self.config.mpc_torque_limits
                else None,
            ),
        )
        if not sol.ok:
            self.mpc_failures += 1
        self._solution = sol

    # ------------------------------------------------------------------ tick
    def _swing_references(
        self, state: RobotState, phase, scheduled: np.ndarray, stance: np.ndarray, p_feet: np.ndarray
    ) -> dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Desired position, velocity and acceleration (3,) of each swinging foot now."""
        cfg = self.config
        sw, toe_m = cfg.swing, cfg.mpc.limits.toe_m
        out = {}
        for foot in range(2):
            key = (phase.step_index, foot)
            if stance[foot]:
                self._liftoff.pop(key, None)
                self._swing_vf.pop(key, None)
                continue
            if key not in self._liftoff:  # the swing's first tick: where and when it lifts off
                self._liftoff[key] = (p_feet[foot].copy(), state.t)
            p0, t_lift = self._liftoff[key]
            # A scheduled stance foot still in the air is late: it aims where its swing should have
            # ended, the foothold of the previous step, and keeps descending to find the stone.
            # It keeps the target its swing ended at: the foothold correction follows the body,
            # which is past the plan after the planned touchdown, and would slide the foot along.
            late = bool(scheduled[foot])
            landing_step = phase.step_index
            if late:  # the swing it is late from: the last before this step (a hold may be between)
                landing_step = self.schedule.last_swing_step(phase.step_index, foot, 0)
                landing_step = phase.step_index - 1 if landing_step is None else landing_step
            land = (landing_step, foot)
            if late and land in self._landing:
                p1 = self._landing[land]
            else:
                p1 = self._foothold(landing_step, foot, state)
                self._landing[land] = p1
            T = phase.step.duration_s
            if late:
                p_des = p1.copy()
                p_des[2] -= sw.descend_mps * phase.phase * T
                out[foot] = (p_des, np.array([0.0, 0.0, -sw.descend_mps]), np.zeros(3))
            else:
                t_end = phase.t_step_start_s + T
                if key not in self._swing_vf:  # once per swing: from its first tick's target
                    dist = float(np.linalg.norm(p1[:2] - p0[:2])) + sw.liftoff_back_m
                    longest = phase.step.longest_s - (t_lift - phase.t_step_start_s)
                    own = liftoff_duration(sw, dist, phase.t_step_start_s, t_lift, t_end, longest)
                    if own is not None and t_lift + own > t_end + 1e-9:
                        # too little of the step left to fit the swing: the step lasts until it can
                        t_end = self._swing_end[phase.step_index] = t_lift + own
                        self._resize(state, phase, t_end - phase.t_step_start_s)
                    T = T if own is None else own
                    vf, rise_end, descend_start = swing_shape(sw, dist, T)
                    top = None
                    if self._obstacles is not None:  # the apex and its timing clear the stones
                        rule = (rise_end, descend_start) if sw.clearance_keeps_rule else None
                        clear = clearance_shape(
                            p0, p1, T, vf, self._obstacles, self._foot_extent, sw, sw.liftoff_back_m,
                            rule,
                        )
                        if clear is not None:
                            rise_end, descend_start, top = clear
                    self._swing_vf[key] = (vf, rise_end, descend_start, top, own is not None)
                vf, rise_end, descend_start, top, own = self._swing_vf[key]
                s = phase.phase
                if own and t_end > t_lift:  # its own clock (the step QP may have resized the step)
                    T = t_end - t_lift
                    s = min((state.t - t_lift) / T, 1.0)
                apex, clear_z = (sw.apex_m, sw.clear_z_m) if top is None else (0.0, top)
                out[foot] = swing_trajectory(
                    p0, p1, T, s, apex, vf, rise_end, descend_start, sw.quintic, clear_z,
                    sw.liftoff_back_m, sw.touchdown_band_m, touchdown_band_s(sw, T, descend_start),
                )
            if self._gate_map is not None:  # a late foot as well
                if land not in self._gates:
                    self._gates[land] = landing_gate(p1, self._gate_map, sw)
                out[foot] = gate_landing(out[foot], self._gates[land], float(p_feet[foot, 0]) + toe_m)
        return out

    def step(self, state: RobotState) -> tuple[np.ndarray, ControlInfo]:
        robot, cfg = self.robot, self.config
        q, v = state.q_pin, state.v_pin
        robot.update(q, v)  # once per tick: the MPC, WBC and swing legs read this state
        p_feet = robot.foot_positions()
        foot_rotations = robot.foot_rotations()
        phase = self.schedule.phase_at(state.t)
        solved = False
        mpc_ms = 0.0
        if phase.sample_index != self._sample:
            phase = self._hold_liftoff(state, phase, p_feet)
            if cfg.step_qp.enabled:
                phase = self._adapt_step(state, phase, p_feet)
            else:
                phase = self._adapt_timing(state, phase, p_feet)
            self._sample = phase.sample_index
            self._solve_mpc(state, p_feet, phase.sample_index)
            solved = True
            mpc_ms = self._solution.build_ms + self._solution.solve_ms
        u_mpc = self._solution.u0.copy()
        scheduled = np.array(phase.step.contact)
        # A scheduled stance foot acts as stance once it touches (or late in its stance anyway;
        # not in a lift-off hold, which waits for a late foot to land: see LiftoffHold.late_landing).
        waits = phase.step.hold and cfg.liftoff_hold.late_landing
        by_phase = phase.phase >= cfg.touchdown_phase and not waits
        stance = scheduled & (state.contact | by_phase)
        if not (stance[0] or stance[1]):  # stance.any(), without its Python-side dispatch
            # Late touchdown: the feet still on the ground keep supporting the robot (the WBC gives
            # them force through its relaxation) rather than pushing with a leg in the air; with no
            # foot on the ground both legs swing towards their footholds.
            stance = state.contact.copy()
        for foot in range(2):
            if not stance[foot]:
                u_mpc[foot_input_index(foot)] = 0.0
        swing = self._swing_references(state, phase, scheduled, stance, p_feet)
        target = self.reference.body(state.t, state, self.schedule)

        tau = np.zeros(10)
        J = robot.foot_jacobians()
        wbc_ms = 0.0
        wbc_ok = True
        if cfg.controller == "mpc+wbc":
            # The swing feet's planned accelerations (foot kept level: no angular acceleration).
            swing_acc = None
            if cfg.swing_feedforward:  # built only when used (every tick otherwise)
                swing_acc = {f: np.concatenate([ref[2], np.zeros(2)]) for f, ref in swing.items()}
            default = cfg.mpc.limits.cop_interval()
            cop = np.array(
                [
                    self.reference.stance_cop(phase.step_index, f, float(p_feet[f, 0]), self.schedule)
                    or default
                    for f in range(2)
                ]
            )
            res = self.wbc.solve(
                q, v, stance, u_mpc, target, swing_acc, cop
            )
            tau[:] = res.tau  # eq. 14: the stance legs; the swing rows are the swing legs' inverse dynamics
            u_applied = res.u
            wbc_ms = res.total_ms
            wbc_ok = res.ok
            if not res.ok:
                self.wbc_failures += 1
            swing_ff = res.tau
        else:
            Jc = robot.contact_jacobians(state.x[2], J)
            for foot in np.flatnonzero(stance):
                cols = slice(6 + N_LEG * foot, 6 + N_LEG * (foot + 1))
                tau[cols.start - 6 : cols.stop - 6] = -Jc[foot][:, cols].T @ u_mpc[foot_input_index(foot)]
            u_applied = u_mpc
            swing_ff = robot.nonlinear_effects()[6:]

        swing_target = p_feet.copy()
        R_heading = rot_z(target.rpy[2]) if swing else None
        _, _, kp_foot, kd_foot = cfg.swing.gains
        for foot, (p_des, v_des, _) in swing.items():
            joints = slice(N_LEG * foot, N_LEG * (foot + 1))
            cols = slice(6 + N_LEG * foot, 6 + N_LEG * (foot + 1))
            swing_target[foot] = p_des
            J_sole = J[foot, :3]
            m_sole = None
            if cfg.swing.damping_ratio is not None:  # eq. 16's K_D from the leg's posture
                m_sole = apparent_mass(J_sole, robot.mass_matrix_inverse())
            F = swing_force(cfg.swing, p_des, v_des, p_feet[foot], J_sole @ v, m_sole)
            # Keep the foot level and heading along the reference yaw (the course direction, not the
            # trunk's momentary yaw, which wobbles with every swing): PD on its pitch and yaw.
            R_foot = foot_rotations[foot]
            e = pin.log3(R_heading @ R_foot.T)
            moment = kp_foot * e - kd_foot * (J[foot, 3:] @ v)
            tau_sw = J[foot, :3, cols].T @ F + J[foot, 3:, cols].T @ moment  # eq. 15
            if cfg.swing_bias_compensation:
                tau_sw += swing_ff[joints]
            if cfg.swing.hip_yaw_torque_max_nm is not None:
                # the trunk takes it back in yaw, which a line foot on a stone cannot resist
                lim = cfg.swing.hip_yaw_torque_max_nm
                tau_sw[HIP_YAW] = min(max(tau_sw[HIP_YAW], -lim), lim)  # np.clip's value, 4x cheaper
            tau[joints] = tau_sw
        # np.clip's values (min(max(tau, lo), hi)) without its Python-side wrapper
        np.minimum(np.maximum(tau, self._tau_min, out=tau), robot.tau_max, out=tau)
        info = ControlInfo(
            tau=tau,
            u_mpc=u_mpc,
            u_applied=u_applied,
            stance=stance,
            swing_target=swing_target,
            mpc_solved=solved,
            mpc_ms=mpc_ms,
            wbc_ms=wbc_ms,
            mpc_ok=self._solution.ok,
            wbc_ok=wbc_ok,
            target=target,
            p_feet=p_feet,
            foot_rotations=foot_rotations,
        )
        return tau, info
