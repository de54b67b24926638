"""Whole-body control (paper eq. 10-14): MPC forces to stance-leg torques at 1 kHz.

Each tick (:meth:`Wbc.build`, then :meth:`Wbc.solve`):

1. the tasks (:mod:`afmpc.wbc.tasks`), in priority order: the stance feet's contact task (a stance
   foot keeps still, its pitch rate damped), the swing feet's planned accelerations (when given),
   then the trunk's CoM position and orientation with the PD law of eq. 11;
2. ``qdd_cmd`` from their prioritized null-space projection (MIT WBC, paper ref. [16]) with
   dynamically consistent pseudo-inverses (the contact Jacobian's time derivative is neglected, as
   in the paper) (:func:`afmpc.wbc.problem.prioritized_acceleration`);
3. the QP of eq. 12-13 (:class:`WbcProblem`): the smallest relaxations z = [dqdd (16), du (5 per
   stance foot)] that make the floating-base rows of the equation of motion hold with the MPC input
   u, inside the limits (:mod:`afmpc.wbc.limits`: contact limits, stance-leg torque limits),
   solved by the shared :class:`afmpc.qp.QpSolver`;
4. eq. 14 gives the joint torques; when the QP fails, the unrelaxed input (z = 0).
"""

from __future__ import annotations

import time

import numpy as np
import pinocchio as pin

from afmpc.dynamics import foot_input_index
from afmpc.model import N_LEG, RobotModel, yaw_of
from afmpc.qp import QpSolver
from afmpc.types import BodyTarget
from afmpc.wbc.config import WbcConfig, WbcResult
from afmpc.wbc.limits import ContactForceLimit, Limit, StanceTerms, TorqueLimit
from afmpc.wbc.problem import WbcProblem, build_qp, prioritized_acceleration
from afmpc.wbc.tasks import (
    N_BASE,
    NV,
    BodyOrientationTask,
    BodyPositionTask,
    ContactTask,
    SwingFootTask,
    Task,
    TickState,
    pitch_excess,
)

__all__ = [
    "BodyOrientationTask",
    "BodyPositionTask",
    "ContactTask",
    "SwingFootTask",
    "Task",
    "TickState",
    "Wbc",
    "WbcConfig",
    "WbcProblem",
    "WbcResult",
]


_NO_COP = np.zeros((2, 2))  # the kernel's cop argument when there is none
_NO_EXCESS = np.zeros(2)  # its pitch_excess argument when the pitch is not brought back


class _Pattern:
    """What only depends on which feet are in stance (cached per pattern)."""

    def __init__(self, stance: tuple[int, ...], cfg: WbcConfig) -> None:
        self.feet = np.array(stance, dtype=np.int64)
        self.u_idx = np.array([i for n in stance for i in foot_input_index(n)], dtype=int)
        self.joints = np.array([N_BASE + N_LEG * n + k for n in stance for k in range(N_LEG)], dtype=int)
        w = np.concatenate(
            [
                np.full(N_BASE, cfg.w_qdd_base),
                np.full(NV - N_BASE, cfg.w_qdd_joint),
                np.full(self.u_idx.size, cfg.w_du),
            ]
        )
        self.H = np.diag(2.0 * w)  # eq. 12: dqdd^T H_w dqdd + du^T K du


class Wbc:
    """``solve(q, v, contact, u, target)`` once per control tick; ``build`` for the QP alone."""

    def __init__(self, robot: RobotModel, config: WbcConfig | None = None) -> None:
        self.robot = robot
        self.config = config if config is not None else WbcConfig()
        cfg = self.config
        self._kp_pos, self._kd_pos = np.array(cfg.kp_pos), np.array(cfg.kd_pos)
        self._kp_ori, self._kd_ori = np.array(cfg.kp_ori), np.array(cfg.kd_ori)
        # the compiled kernel's gains argument: kp_pos, kd_pos, kp_ori, kd_ori (4, 3)
        self._gains = np.array([self._kp_pos, self._kd_pos, self._kp_ori, self._kd_ori], float)
        self._contact_limit = ContactForceLimit(cfg.limits)  # its rows also feed the compiled build
        self.limits: tuple[Limit, ...] = (self._contact_limit, TorqueLimit(robot.tau_max))
        # One warm-started QP per stance pattern and size: left and right single support have the
        # same size, and warm-starting one from the other's solution made ProxQP hit its iteration
        # limit (b6a2372).
        self._solver = QpSolver(cfg.qp)
        self._patterns: dict[tuple[int, ...], _Pattern] = {}
        if cfg.compiled:  # numba and the kernel load now, not in the first control tick
            from afmpc.wbc import compiled

            compiled.warm_up()

    def tasks(
        self,
        stance: tuple[int, ...],
        target: BodyTarget,
        swing_acc: dict[int, np.ndarray] | None = None,
    ) -> list[list[Task]]:
        """The task levels of one tick, highest priority first."""
        feet = sorted(swing_acc) if swing_acc else []
        return [
            [self._contact_task(stance)] if stance else [],
            [SwingFootTask(tuple(feet), acc=np.concatenate([swing_acc[f] for f in feet]))] if feet else [],
            [
                BodyPositionTask(target, self._kp_pos, self._kd_pos),
                BodyOrientationTask(target, self._kp_ori, self._kd_ori),
            ],
        ]

    def _contact_task(self, stance: tuple[int, ...]) -> ContactTask:
        c = self.config
        return ContactTask(stance, kd_pitch=c.kd_foot_pitch, kp_pitch=c.kp_foot_pitch,
                           pitch_free_rad=c.foot_pitch_free_rad)

    def task_acceleration(
        self, R: np.ndarray, p: np.ndarray, v_lin: np.ndarray, omega: np.ndarray, target: BodyTarget
    ) -> np.ndarray:
        """Eq. 11: desired [CoM acceleration; angular acceleration] (6,) in the world frame."""
        return np.concatenate(
            [
                BodyPositionTask(target, self._kp_pos, self._kd_pos).desired(R, p, v_lin),
                BodyOrientationTask(target, self._kp_ori, self._kd_ori).desired(R, omega),
            ]
        )

    def _pattern(self, stance: tuple[int, ...]) -> _Pattern:
        pattern = self._patterns.get(stance)
        if pattern is None:
            pattern = self._patterns[stance] = _Pattern(stance, self.config)
        return pattern

    def build(
        self, q: np.ndarray, v: np.ndarray, contact: np.ndarray, u: np.ndarray, target: BodyTarget,
        swing_acc: dict[int, np.ndarray] | None = None, cop: np.ndarray | None = None
    ) -> WbcProblem:
        """The tick's QP (no solving), on a model updated for (q, v); arguments as :meth:`solve`.

        With ``WbcConfig.compiled`` and no swing feedforward the compiled kernel builds it
        (:mod:`afmpc.wbc.compiled`); otherwise, or should its Cholesky factor fail, the NumPy
        reference below."""
        stance = tuple(n for n in range(2) if contact[n])
        pattern = self._pattern(stance)
        if self.config.compiled and not swing_acc:
            prob = self._build_compiled(v, stance, pattern, u, target, cop)
            if prob is not None:
                return prob
        s = TickState.of(self.robot, q, v)
        qdd_cmd = prioritized_acceleration(self.tasks(stance, target, swing_acc), s, self.config.damping)
        terms = StanceTerms.of(s, stance, pattern.u_idx, pattern.joints, u, qdd_cmd, cop)
        return build_qp(s, terms, pattern.H, self.limits, qdd_cmd)

    def _build_compiled(
        self, v: np.ndarray, stance: tuple[int, ...], pattern: _Pattern, u: np.ndarray, target: BodyTarget,
        cop: np.ndarray | None,
    ) -> WbcProblem | None:
        """:meth:`build` by the compiled kernel (None: its Cholesky factor failed), from the model's
        terms as :meth:`TickState.of` reads them (the kernel forms the stance feet's contact rows)."""
        from afmpc.wbc import compiled  # loaded by __init__

        robot = self.robot
        R, p = robot.trunk_pose()
        yaw = yaw_of(R)  # as TickState.of
        # the tick's mass matrix, C-ordered (the type warm_up compiled for) and a copy (the model's
        # is overwritten by its next update): the kernel reads it and the problem keeps it
        M = np.array(robot.mass_matrix(), order="C")
        rows, rows_lo, rows_hi = self._contact_limit.foot_block
        e_ori = -pin.log3(pin.rpy.rpyToMatrix(*target.rpy) @ R.T)  # as BodyOrientationTask's
        has_cop = cop is not None and bool(stance)
        excess = _NO_EXCESS
        if self.config.kp_foot_pitch > 0.0 and stance:  # as ContactTask's
            excess = pitch_excess(robot.foot_rotations(), self.config.foot_pitch_free_rad)
        # C-ordered arrays throughout (Pinocchio's M and R are column-major): the types warm_up
        # compiled for, so no tick waits for another specialization
        c = np.ascontiguousarray
        ok, out = compiled.build(
            M, c(robot.mass_matrix_inverse()), robot.nonlinear_effects(), c(R), c(p), c(v),
            robot.foot_jacobians(), float(np.cos(yaw)), float(np.sin(yaw)), pattern.feet, c(u, float),
            c(target.p, float), c(target.v, float), c(target.a, float), e_ori, c(target.omega, float),
            self._gains, float(self.config.kd_foot_pitch), float(self.config.kp_foot_pitch), excess,
            float(self.config.damping), rows, rows_lo,
            rows_hi, c(cop, float) if has_cop else _NO_COP, has_cop, robot.tau_max,
        )
        if not ok:
            return None
        rows_all, upper, lower, qdd, Jst, u_st, rhs = compiled.layout(out, len(stance))
        n = NV + pattern.u_idx.size
        terms = StanceTerms(stance, pattern.u_idx, pattern.joints, Jst, u, u_st, rhs, cop, n)
        key = (stance, (n, N_BASE, rows_all.shape[0] - N_BASE))
        return WbcProblem(
            pattern.H, np.zeros(n), rows_all[:N_BASE], upper[:N_BASE], rows_all[N_BASE:], lower[N_BASE:],
            upper[N_BASE:], key=key, qdd_cmd=qdd, terms=terms, M=M,
            stacked=(rows_all, upper, lower),
        )

    def solve(
        self, q: np.ndarray, v: np.ndarray, contact: np.ndarray, u: np.ndarray, target: BodyTarget,
        swing_acc: dict[int, np.ndarray] | None = None, cop: np.ndarray | None = None
    ) -> WbcResult:
        """Torques for Pinocchio state (q, v), stance flags (2,), MPC input u (10,), and target.

        The robot model must have been updated for (q, v) (:meth:`RobotModel.update`): the
        controller does it once per tick.

        ``swing_acc`` maps a swinging foot to its desired 5-D acceleration (linear (3), world; angular
        about the yaw frame's y and z), the rows of :meth:`RobotModel.contact_jacobians`. ``cop``
        (2, 2) gives each foot's centre-of-pressure range (see :meth:`ContactLimits.rows`).
        """
        t_start = time.perf_counter()
        prob = self.build(q, v, contact, u, target, swing_acc, cop)
        # H (per stance pattern) and g = 0 never change under a key (the key includes the pattern)
        sol = self._solver.solve(
            prob.key, prob.H, prob.g, prob.A, prob.b, prob.C, prob.l, prob.u, same_cost=True,
            stacked=prob.stacked,
        )
        z = sol.x if sol.found else np.zeros(prob.terms.n)  # failure: the unrelaxed MPC input
        tau = prob.torques(z)
        u_out = prob.inputs(z)
        return WbcResult(
            tau=tau,
            u=u_out,
            qdd_cmd=prob.qdd_cmd,
            dqdd=prob.split(z)[0],
            ok=sol.found,
            status=sol.status,
            solve_ms=sol.solve_ms,
            total_ms=1e3 * (time.perf_counter() - t_start),
        )
