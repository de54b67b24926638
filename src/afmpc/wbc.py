"""Whole-body control (paper eq. 10-14): MPC forces to stance-leg torques at 1 kHz.

Each tick:

1. the CoM position + orientation task gets a desired acceleration from the PD law of eq. 11;
2. ``qdd_cmd`` follows from the task-space projection of the MIT WBC (paper ref. [16]): the body
   task is projected into the null space of the stance-foot contact constraints with dynamically
   consistent pseudo-inverses (the contact Jacobian's time derivative is neglected, as in the
   paper);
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

from afmpc.dynamics import foot_input_index
from afmpc.errors import ConfigError
from afmpc.model import N_LEG, RobotModel
from afmpc.mpc import ContactLimits

NV = 16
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

    def __post_init__(self) -> None:
        for name in ("kp_pos", "kd_pos", "kp_ori", "kd_ori"):
            if len(getattr(self, name)) != 3 or min(getattr(self, name)) < 0.0:
                raise ConfigError(f"WBC {name} needs 3 non-negative gains")
        if min(self.w_qdd_base, self.w_qdd_joint, self.w_du) <= 0.0:
            raise ConfigError("WBC weights must be > 0")


@dataclass(frozen=True)
class BodyTarget:
    """Desired trunk CoM and orientation at this tick (the 1 kHz reference).

    Attributes:
        p: CoM position (3,) [m]; v: CoM velocity (3,) [m/s]; a: feed-forward acceleration (3,).
        rpy: roll, pitch, yaw (3,) [rad]; omega: angular velocity (3,) world [rad/s].
    """

    p: np.ndarray
    v: np.ndarray = field(default_factory=lambda: np.zeros(3))
    a: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rpy: np.ndarray = field(default_factory=lambda: np.zeros(3))
    omega: np.ndarray = field(default_factory=lambda: np.zeros(3))


@dataclass
class WbcResult:
    tau: np.ndarray  # (10,) eq. 14 torques of every joint [N m]
    u: np.ndarray  # (10,) relaxed input u + du
    qdd_cmd: np.ndarray  # (16,) task-space command
    dqdd: np.ndarray  # (16,)
    ok: bool
    status: str
    solve_ms: float


def _dc_pinv(J: np.ndarray, M_inv: np.ndarray, damping: float) -> np.ndarray:
    """Dynamically consistent pseudo-inverse M^-1 J^T (J M^-1 J^T)^-1 (damped)."""
    JMi = J @ M_inv
    Lambda_inv = JMi @ J.T
    Lambda_inv[np.diag_indices_from(Lambda_inv)] += damping
    return np.linalg.solve(Lambda_inv, JMi).T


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
        self._qp: proxsuite.proxqp.dense.QP | None = None
        self._qp_dims: tuple[int, int, int] | None = None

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

    def solve(
        self,
        q: np.ndarray,
        v: np.ndarray,
        contact: np.ndarray,
        u: np.ndarray,
        target: BodyTarget,
    ) -> WbcResult:
        """Torques for Pinocchio state (q, v), stance flags (2,), MPC input u (10,), and target."""
        robot, cfg = self.robot, self.config
        pm, pd = robot.pin_model, robot.pin_data
        pin.computeAllTerms(pm, pd, q, v)  # M, nle, joint Jacobians, frame-ready kinematics
        pin.updateFramePlacements(pm, pd)
        M = np.triu(pd.M) + np.triu(pd.M, 1).T
        h = np.array(pd.nle)
        M_inv = np.linalg.inv(M)
        R = pd.oMi[1].rotation
        p = pd.oMi[1].translation
        v_lin_b, omega_b = v[0:3], v[3:6]
        v_lin, omega = R @ v_lin_b, R @ omega_b
        yaw = float(np.arctan2(R[1, 0], R[0, 0]))
        stance = [n for n in range(2) if contact[n]]
        Jc_all = robot.contact_jacobians(q, yaw, update=False)
        Jc = np.concatenate([Jc_all[n] for n in stance]) if stance else np.zeros((0, NV))
        u_idx = (
            np.concatenate([foot_input_index(n) for n in stance]) if stance else np.zeros(0, int)
        )
        u_st = u[u_idx]

        # Body task: trunk CoM position and orientation, world frame. J_b v = [R v_lin; R omega].
        Jb = np.zeros((6, NV))
        Jb[0:3, 0:3] = R
        Jb[3:6, 3:6] = R
        bias = np.concatenate([R @ np.cross(omega_b, v_lin_b), np.zeros(3)])  # Jdot_b v
        acc_des = self.task_acceleration(R, p, v_lin, omega, target)
        if stance:
            Jc_bar = _dc_pinv(Jc, M_inv, cfg.damping)
            N_c = np.eye(NV) - Jc_bar @ Jc
        else:
            N_c = np.eye(NV)
        JbN = Jb @ N_c
        qdd_cmd = _dc_pinv(JbN, M_inv, cfg.damping) @ (acc_des - bias)

        # QP over z = [dqdd (16), du (5 per stance foot)], eq. 12-13.
        n_u = u_idx.size
        n = NV + n_u
        H = np.zeros((n, n))
        H[np.diag_indices(NV)] = np.r_[
            np.full(N_BASE, cfg.w_qdd_base), np.full(NV - N_BASE, cfg.w_qdd_joint)
        ]
        H[NV:, NV:] = np.eye(n_u) * cfg.w_du
        H *= 2.0
        g = np.zeros(n)
        rhs = M @ qdd_cmd + h - Jc.T @ u_st  # eq. 14 with zero relaxation
        A_eq = np.hstack([M[:N_BASE], -Jc[:, :N_BASE].T])
        b_eq = -rhs[:N_BASE]
        n_feet = len(stance)
        C_u = np.kron(np.eye(n_feet), self._rows)
        stance_joints = (
            np.concatenate([N_BASE + N_LEG * s + np.arange(N_LEG) for s in stance]).astype(int)
            if stance
            else np.zeros(0, int)
        )
        C = np.zeros((C_u.shape[0] + stance_joints.size, n))
        lo = np.empty(C.shape[0])
        hi = np.empty(C.shape[0])
        m_u = C_u.shape[0]
        C[:m_u, NV:] = C_u
        lo[:m_u] = np.tile(self._row_lo, n_feet) - C_u @ u_st
        hi[:m_u] = np.tile(self._row_hi, n_feet) - C_u @ u_st
        # Torque rows (eq. 13c) of the stance legs: tau = rhs_j + M_j dqdd - Jc_j^T du.
        C[m_u:, :NV] = M[stance_joints]
        C[m_u:, NV:] = -Jc[:, stance_joints].T
        tau_max = robot.tau_max[stance_joints - N_BASE]
        lo[m_u:] = -tau_max - rhs[stance_joints]
        hi[m_u:] = tau_max - rhs[stance_joints]

        t0 = time.perf_counter()
        dims = (n, N_BASE, C.shape[0])
        qp = self._qp
        if qp is None or self._qp_dims != dims:
            qp = proxsuite.proxqp.dense.QP(*dims)
            qp.settings.eps_abs = 1e-6
            qp.settings.eps_rel = 0.0
            qp.settings.verbose = False
            qp.init(H, g, A_eq, b_eq, C, lo, hi)
            self._qp, self._qp_dims = qp, dims
        else:
            qp.settings.initial_guess = _WARM_START
            qp.update(H=H, g=g, A=A_eq, b=b_eq, C=C, l=lo, u=hi)
        qp.solve()
        solve_ms = 1e3 * (time.perf_counter() - t0)
        status = qp.results.info.status
        ok = status == proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
        if ok:
            z = np.array(qp.results.x)
        else:
            z = np.zeros(n)  # fall back on the unrelaxed MPC input
            self._qp = None
        dqdd, du = z[:NV], z[NV:]
        tau_full = rhs + M @ dqdd - Jc.T @ du
        u_out = u.copy()
        u_out[u_idx] = u_st + du
        return WbcResult(
            tau=tau_full[N_BASE:],
            u=u_out,
            qdd_cmd=qdd_cmd,
            dqdd=dqdd,
            ok=ok,
            status=status.name,
            solve_ms=solve_ms,
        )
