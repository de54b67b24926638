"""Whole-body control (paper eq. 10-14): MPC forces to stance-leg torques at 1 kHz.

Each tick:

1. the CoM position + orientation task gets a desired acceleration from the PD law of eq. 11;
2. ``qdd_cmd`` follows from the task-space projection of the MIT WBC (paper ref. [16]): the body
   task is projected into the null space of the stance-foot contact constraints (a stance foot
   keeps still, its pitch rate damped) and of the swing feet's planned accelerations (when given)
   with dynamically consistent pseudo-inverses (the contact Jacobian's time derivative is
   neglected, as in the paper);
3. the QP of eq. 12-13 finds the smallest relaxations (dqdd (16), du (5 per stance foot)) that make
   the floating-base rows of the equation of motion hold with the MPC input u, inside the contact
   limits and the stance legs' torque limits;
4. eq. 14 gives the joint torques.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
import proxsuite

from afmpc.contact import ContactLimits, patch_cop_rows
from afmpc.dynamics import foot_input_index
from afmpc.errors import ConfigError
from afmpc.model import N_LEG, RobotModel
from afmpc.types import BodyTarget

NV = 16
_EPS_INFEASIBLE = 1e-9
_WARM_START = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
N_BASE = 6


@dataclass(frozen=True)
class WbcConfig:
    """Gains and weights of the whole-body controller.

    Attributes:
        kp_pos, kd_pos: PD gains of the CoM position task (eq. 11) [1/s^2], [1/s].
        kp_ori, kd_ori: PD gains of the trunk orientation task [1/s^2], [1/s].
        w_qdd_base: diagonal of H on the floating-base relaxation dqdd_b.
        w_qdd_joint: diagonal of H on the joint relaxation dqdd_j.
        w_du: diagonal of K on the force relaxation du (per N^2 / (N m)^2).
        damping: Tikhonov term of the pseudo-inverses (keeps them defined near singularities).
        limits: contact limits the relaxed input u + du must respect (eq. 13b).
        eps_abs: ProxQP absolute tolerance; max_iter: its iteration limit (a 1 kHz loop cannot wait).
        kd_foot_pitch: damping of a stance foot's pitch rate [1/s]: its contact task asks for the
            angular acceleration -kd * omega_pitch instead of 0. A line foot that lands rotating on a
            stone 4-10 cm long touches it at one edge; with a zero-acceleration contact task nothing
            stops the rotation, the foot rolls over the edge and slides off (measured: 37/50 courses
            of seeds 1000-1049 and 83/100 of seeds 2000-2099 without, 43/50 and 92/100 with 100;
            30 and 300 gave 42/50 and 41/50). Only damping: a tilted stone's surface is unknown.
    """

    kp_pos: tuple[float, float, float] = (100.0, 100.0, 100.0)
    kd_pos: tuple[float, float, float] = (20.0, 20.0, 20.0)
    kp_ori: tuple[float, float, float] = (150.0, 150.0, 100.0)
    kd_ori: tuple[float, float, float] = (20.0, 20.0, 15.0)
    w_qdd_base: float = 10.0
    w_qdd_joint: float = 100.0
    w_du: float = 0.01
    damping: float = 1e-8
    limits: ContactLimits = field(default_factory=ContactLimits)
    eps_abs: float = 1e-6
    max_iter: int = 200
    kd_foot_pitch: float = 100.0

    def __post_init__(self) -> None:
        for name in ("kp_pos", "kd_pos", "kp_ori", "kd_ori"):
            if len(getattr(self, name)) != 3 or min(getattr(self, name)) < 0.0:
                raise ConfigError(f"WBC {name} needs 3 non-negative gains")
        if min(self.w_qdd_base, self.w_qdd_joint, self.w_du) <= 0.0:
            raise ConfigError("WBC weights must be > 0")
        if self.kd_foot_pitch < 0.0:
            raise ConfigError(f"WBC kd_foot_pitch must be >= 0, got {self.kd_foot_pitch}")


@dataclass
class WbcResult:
    tau: np.ndarray  # (10,) eq. 14 torques of every joint [N m]
    u: np.ndarray  # (10,) relaxed input u + du
    qdd_cmd: np.ndarray  # (16,) task-space command
    dqdd: np.ndarray  # (16,)
    ok: bool
    status: str
    solve_ms: float  # the QP solve [ms]
    total_ms: float  # the whole update: dynamics terms, projections, QP [ms]


@dataclass(frozen=True)
class _Layout:
    """What only depends on which feet are in stance."""

    u_idx: np.ndarray  # indices into u of the stance feet's inputs
    joints: np.ndarray  # velocity indices of the stance legs' joints
    H: np.ndarray
    C_u: np.ndarray
    lo_u: np.ndarray
    hi_u: np.ndarray
    tau_max: np.ndarray
    n: int


def _dc_pinv(J: np.ndarray, M_inv: np.ndarray, damping: float) -> np.ndarray:
    """Dynamically consistent pseudo-inverse M^-1 J^T (J M^-1 J^T)^-1 (damped)."""
    JMi = J @ M_inv
    Lambda_inv = JMi @ J.T
    Lambda_inv.flat[:: Lambda_inv.shape[0] + 1] += damping
    return np.linalg.solve(Lambda_inv, JMi).T


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """3-vector cross product (numpy's general one costs more than the whole product here)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


class Wbc:
    """``solve(q, v, contact, u, target)`` once per control tick."""

    def __init__(self, robot: RobotModel, config: WbcConfig | None = None) -> None:
        self.robot = robot
        self.config = config if config is not None else WbcConfig()
        cfg = self.config
        self._kp = np.concatenate([cfg.kp_pos, cfg.kp_ori])
        self._kd = np.concatenate([cfg.kd_pos, cfg.kd_ori])
        self._rows = cfg.limits.rows()
        self._row_lo, self._row_hi = cfg.limits.bounds()
        # One warm-started QP per stance pattern: left and right single support have the same size,
        # and warm-starting one from the other's solution made ProxQP hit its iteration limit.
        self._qps: dict[tuple[tuple[int, ...], tuple[int, int, int]], proxsuite.proxqp.dense.QP] = {}
        self._layouts: dict[tuple[int, ...], _Layout] = {}

    def task_acceleration(
        self, R: np.ndarray, p: np.ndarray, v_lin: np.ndarray, omega: np.ndarray, target: BodyTarget
    ) -> np.ndarray:
        """Eq. 11: desired [CoM acceleration; angular acceleration] (6,) in the world frame."""
        R_des = pin.rpy.rpyToMatrix(*target.rpy)
        e_ori = pin.log3(R_des @ R.T)
        e = np.concatenate([target.p - p, e_ori])
        de = np.concatenate([target.v - v_lin, target.omega - omega])
        acc = self._kp * e + self._kd * de
        acc[:3] += target.a
        return acc

    def _layout(self, stance: tuple[int, ...]) -> _Layout:
        """Index sets and constant QP blocks of one stance pattern (cached)."""
        layout = self._layouts.get(stance)
        if layout is None:
            cfg = self.config
            n_feet = len(stance)
            u_idx = np.array([i for n in stance for i in foot_input_index(n)], dtype=int)
            joints = np.array([N_BASE + N_LEG * n + k for n in stance for k in range(N_LEG)], dtype=int)
            n = NV + u_idx.size
            w = np.concatenate(
                [
                    np.full(N_BASE, cfg.w_qdd_base),
                    np.full(NV - N_BASE, cfg.w_qdd_joint),
                    np.full(u_idx.size, cfg.w_du),
                ]
            )
            layout = _Layout(
                u_idx=u_idx,
                joints=joints,
                H=np.diag(2.0 * w),
                C_u=np.kron(np.eye(n_feet), self._rows),
                lo_u=np.tile(self._row_lo, n_feet),
                hi_u=np.tile(self._row_hi, n_feet),
                tau_max=self.robot.tau_max[joints - N_BASE],
                n=n,
            )
            self._layouts[stance] = layout
        return layout

    def solve(
        self,
        q: np.ndarray,
        v: np.ndarray,
        contact: np.ndarray,
        u: np.ndarray,
        target: BodyTarget,
        swing_acc: dict[int, np.ndarray] | None = None,
        cop: np.ndarray | None = None,
    ) -> WbcResult:
        """Torques for Pinocchio state (q, v), stance flags (2,), MPC input u (10,), and target.

        The robot model must have been updated for (q, v) (:meth:`RobotModel.update`): the
        controller does it once per tick.

        ``swing_acc`` maps a swinging foot to its desired 5-D acceleration (linear (3), world; angular
        about the yaw frame's y and z), the rows of :meth:`RobotModel.contact_jacobians`. ``cop``
        (2, 2) gives each foot's centre-of-pressure range (see :meth:`ContactLimits.rows`).
        """
        t_start = time.perf_counter()
        robot, cfg = self.robot, self.config
        M, h, M_inv = robot.mass_matrix(), robot.nonlinear_effects(), robot.mass_matrix_inverse()
        R, p = robot.trunk_pose()
        v_lin_b, omega_b = v[0:3], v[3:6]
        v_lin, omega = R @ v_lin_b, R @ omega_b
        yaw = float(np.arctan2(R[1, 0], R[0, 0]))
        stance = tuple(n for n in range(2) if contact[n])
        lay = self._layout(stance)
        Jc_all = robot.contact_jacobians(yaw)
        Jc = Jc_all[list(stance)].reshape(-1, NV)
        u_st = u[lay.u_idx]

        # Body task: trunk CoM position and orientation, world frame. J_b v = [R v_lin; R omega].
        Jb = np.zeros((6, NV))
        Jb[0:3, 0:3] = R
        Jb[3:6, 3:6] = R
        bias = np.zeros(6)
        bias[:3] = R @ _cross(omega_b, v_lin_b)  # Jdot_b v: the trunk origin's velocity-product term
        acc_des = self.task_acceleration(R, p, v_lin, omega, target)
        # Task-space projection (MIT WBC): contact constraints first (feet at rest but for the damped
        # pitch rate, Jdot_c neglected), then the swing feet's planned accelerations, then the body
        # task in what is left; each task corrects what the ones before it already command. The
        # swing task lets eq. 14 anticipate the reaction of the swinging legs on the trunk.
        N = np.eye(NV)
        qdd_cmd = np.zeros(NV)
        if stance:
            Jc_bar = _dc_pinv(Jc, M_inv, cfg.damping)
            N -= Jc_bar @ Jc
            if cfg.kd_foot_pitch > 0.0:  # rows 3::5: each stance foot's pitch (contact_jacobians)
                a_c = np.zeros(Jc.shape[0])
                a_c[3::5] = -cfg.kd_foot_pitch * (Jc[3::5] @ v)
                qdd_cmd = Jc_bar @ a_c
        if swing_acc:
            feet = sorted(swing_acc)
            Js = Jc_all[feet].reshape(-1, NV)
            JsN = Js @ N
            Js_bar = _dc_pinv(JsN, M_inv, cfg.damping)
            a_s = np.concatenate([swing_acc[f] for f in feet])
            qdd_cmd = qdd_cmd + Js_bar @ (a_s - Js @ qdd_cmd)
            N = N - Js_bar @ JsN
        JbN = Jb @ N
        qdd_cmd = qdd_cmd + _dc_pinv(JbN, M_inv, cfg.damping) @ (acc_des - bias - Jb @ qdd_cmd)

        # QP over z = [dqdd (16), du (5 per stance foot)], eq. 12-13.
        n = lay.n
        rhs = M @ qdd_cmd + h - Jc.T @ u_st  # eq. 14 with zero relaxation
        A_eq = np.hstack([M[:N_BASE], -Jc[:, :N_BASE].T])
        b_eq = -rhs[:N_BASE]
        C_u = lay.C_u
        if cop is not None and stance:
            C_u = patch_cop_rows(C_u, [(k, cop[f]) for k, f in enumerate(stance)])
        m_u = C_u.shape[0]
        C = np.zeros((m_u + lay.joints.size, n))
        C[:m_u, NV:] = C_u
        Cu_u = C_u @ u_st
        # Torque rows (eq. 13c) of the stance legs: tau = rhs_j + M_j dqdd - Jc_j^T du.
        C[m_u:, :NV] = M[lay.joints]
        C[m_u:, NV:] = -Jc[:, lay.joints].T
        rhs_j = rhs[lay.joints]
        lo = np.concatenate([lay.lo_u - Cu_u, -lay.tau_max - rhs_j])
        hi = np.concatenate([lay.hi_u - Cu_u, lay.tau_max - rhs_j])
        g = np.zeros(n)

        t0 = time.perf_counter()
        dims = (n, N_BASE, C.shape[0])
        key = (stance, dims)
        qp = self._qps.get(key)
        if qp is None:
            qp = proxsuite.proxqp.dense.QP(*dims)
            qp.settings.eps_abs = cfg.eps_abs
            qp.settings.eps_rel = 0.0
            # The default infeasibility thresholds (1e-4) report these well-posed but badly
            # conditioned QPs (R = 1e-6) as primal infeasible after a few iterations.
            qp.settings.eps_primal_inf = _EPS_INFEASIBLE
            qp.settings.eps_dual_inf = _EPS_INFEASIBLE
            qp.settings.max_iter = cfg.max_iter
            qp.settings.verbose = False
            qp.init(lay.H, g, A_eq, b_eq, C, lo, hi)
            self._qps[key] = qp
        else:
            qp.settings.initial_guess = _WARM_START
            qp.update(A=A_eq, b=b_eq, C=C, l=lo, u=hi)
        qp.solve()
        t1 = time.perf_counter()
        status = qp.results.info.status
        ok = status == proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
        if ok:
            z = np.array(qp.results.x)
        else:
            z = np.zeros(n)  # fall back on the unrelaxed MPC input
            self._qps.pop(key, None)
        dqdd, du = z[:NV], z[NV:]
        tau_full = rhs + M @ dqdd - Jc.T @ du
        u_out = u.copy()
        u_out[lay.u_idx] = u_st + du
        t_end = time.perf_counter()
        return WbcResult(
            tau=tau_full[N_BASE:],
            u=u_out,
            qdd_cmd=qdd_cmd,
            dqdd=dqdd,
            ok=ok,
            status=status.name,
            solve_ms=1e3 * (t1 - t0),
            total_ms=1e3 * (t_end - t_start),
        )
