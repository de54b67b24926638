"""Reference terms and seeded cases for the WBC tests (test_wbc.py, test_wbc_qp.py).

Every check recomputes M, h = C + g and the contact Jacobians J_c with its own ``pin.Data`` (not the
robot's, which the WBC uses), from Pinocchio's frame Jacobians and the paper's L selection.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from afmpc.contact import ContactLimits
from afmpc.dynamics import foot_input_index
from afmpc.model import FOOT_SITES, L_SELECT, N_LEG, RobotModel, foot_pitch, rot_z, rpy_from_matrix
from afmpc.types import BodyTarget
from afmpc.wbc import Wbc, WbcConfig

SEED = 4242
PATTERNS = ((True, True), (True, False), (False, True))
BASE_RESIDUAL_N = 1e-5  # eq. 13a; ProxQP eps_abs = 1e-6, measured <= 2.3e-8 with the default weights
LIMIT_TOL = 1e-5  # torque [N m] and contact-limit [N] slack


class Terms:
    """M (16, 16), h (16,), J_c (2, 5, 16), trunk pose, computed independently of the WBC."""

    def __init__(self, robot: RobotModel, q: np.ndarray, v: np.ndarray) -> None:
        pm = robot.pin_model
        data = pm.createData()
        M = pin.crba(pm, data, q)
        self.M = np.triu(M) + np.triu(M, 1).T
        self.h = np.array(pin.rnea(pm, data, q, v, np.zeros(pm.nv)))
        pin.computeJointJacobians(pm, data, q)
        pin.updateFramePlacements(pm, data)
        self.R = np.array(data.oMi[1].rotation)
        self.p = np.array(data.oMi[1].translation)
        yaw = np.arctan2(self.R[1, 0], self.R[0, 0])
        Lw = rot_z(yaw) @ L_SELECT
        jac = []
        for site in FOOT_SITES:
            J = pin.getFrameJacobian(pm, data, pm.getFrameId(site), pin.LOCAL_WORLD_ALIGNED)
            jac.append(np.vstack([J[:3], Lw.T @ J[3:]]))
        self.Jc = np.array(jac)

    def stance_jacobian(self, stance: tuple[bool, bool]) -> tuple[np.ndarray, np.ndarray]:
        feet = [n for n in range(2) if stance[n]]
        if not feet:  # a flight phase (a walk has a few ticks of it at late touchdowns)
            return np.zeros((0, 16)), np.zeros(0, dtype=int)
        idx = np.concatenate([foot_input_index(n) for n in feet])
        return np.concatenate([self.Jc[n] for n in feet]), idx


def stance_joints(stance: tuple[bool, bool]) -> np.ndarray:
    """Indices into tau (10,) of the stance legs' joints."""
    return np.array([N_LEG * n + k for n in range(2) if stance[n] for k in range(N_LEG)], dtype=int)


def static_u(terms: Terms) -> np.ndarray:
    """u (10,) with the floating-base rows of h - J_c^T u = 0 (double stance, v = 0), least norm."""
    J, idx = terms.stance_jacobian((True, True))
    u = np.zeros(10)
    u[idx] = np.linalg.lstsq(J[:, :6].T, terms.h[:6], rcond=None)[0]
    return u


def replay(robot: RobotModel, wbc: Wbc, call):
    """One recorded WBC call (q, v, ...) on a model updated for its state."""
    robot.update(call[0], call[1])
    return wbc.solve(*call)


def within_limits(u: np.ndarray, stance, lim: ContactLimits, tol: float, cop=None) -> bool:
    """Eq. 13b written from the limits' attributes; ``cop`` (2, 2): each foot's CoP range [m]."""
    ok = True
    for n in range(2):
        if not stance[n]:
            continue
        fx, fy, fz, my, mz = u[foot_input_index(n)]
        ok &= lim.f_min_n - tol <= fz <= lim.f_max_n + tol
        ok &= abs(fx) <= lim.mu * fz + tol and abs(fy) <= lim.mu * fz + tol
        if cop is None:
            ok &= -lim.cop_margin * lim.toe_m * fz - tol <= my <= lim.cop_margin * lim.heel_m * fz + tol
        else:  # M_y = -d F_z with d in [d_min, d_max]
            ok &= -cop[n][1] * fz - tol <= my <= -cop[n][0] * fz + tol
        ok &= abs(mz) <= lim.mu * lim.yaw_moment_arm_m * fz + tol
    return bool(ok)


def contact_acceleration(robot, cfg: WbcConfig, J: np.ndarray, v: np.ndarray, stance) -> np.ndarray:
    """The stance feet's contact-task acceleration, from the foot pitch of afmpc.metrics: zero but
    the pitch rows (3::5), -kd omega_pitch - kp (theta - clip(theta, -free, free))."""
    a = np.zeros(J.shape[0])
    a[3::5] = -cfg.kd_foot_pitch * (J[3::5] @ v)
    theta = foot_pitch(robot.foot_rotations())[[f for f in range(2) if stance[f]]]
    free = cfg.foot_pitch_free_rad
    a[3::5] -= cfg.kp_foot_pitch * (theta - np.clip(theta, -free, free))
    return a


def assert_eq13_eq14(robot, cfg: WbcConfig, res, call, terms: Terms) -> None:
    """One WBC result against the equations, with terms computed apart from the WBC: eq. 13a (the
    floating-base rows hold with the relaxed input), eq. 14 (the torques are the joint rows of
    M (qdd_cmd + dqdd) + h - J_c^T (u + du)), eq. 13b-13c (limits), only stance inputs relaxed,
    the contact task (and the swing task, when given) realized by qdd_cmd."""
    _, v, contact, u = call[:4]
    swing_acc = call[5] if len(call) > 5 else None
    cop = call[6] if len(call) > 6 else None
    stance = tuple(bool(c) for c in contact)
    J, idx = terms.stance_jacobian(stance)
    generalized = terms.M @ (res.qdd_cmd + res.dqdd) + terms.h - J.T @ res.u[idx]
    assert np.abs(generalized[:6]).max() <= BASE_RESIDUAL_N  # eq. 13a
    np.testing.assert_allclose(res.tau, generalized[6:], rtol=1e-12, atol=1e-10)  # eq. 14
    joints = stance_joints(stance)
    assert np.all(np.abs(res.tau[joints]) <= robot.tau_max[joints] + LIMIT_TOL)  # eq. 13c
    assert within_limits(res.u, stance, cfg.limits, LIMIT_TOL, cop)  # eq. 13b
    swing = np.setdiff1d(np.arange(10), idx)
    np.testing.assert_array_equal(res.u[swing], u[swing])
    a_contact = contact_acceleration(robot, cfg, J, v, stance)
    assert np.abs(J @ res.qdd_cmd - a_contact).max(initial=0.0) <= 1e-6
    for foot, acc in (swing_acc or {}).items():
        # the foot's acceleration J qdd + Jdot v (Jdot v: the model's drift, checked against finite
        # differences in test_model) in the contact rows' frame is the planned one
        d = robot.foot_drift_accelerations()[foot]
        yaw = np.arctan2(terms.R[1, 0], terms.R[0, 0])
        drift = np.r_[d[:3], -np.sin(yaw) * d[3] + np.cos(yaw) * d[4], d[5]]
        assert np.abs(terms.Jc[foot] @ res.qdd_cmd + drift - acc).max() <= 1e-6


def random_state(robot: RobotModel, rng: np.random.Generator, v_scale: float):
    """Pinocchio (q, v) near the nominal stance: any yaw, small tilt, joint offsets up to 0.1 rad."""
    q = robot.standing_configuration(np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), 0.55]))
    rpy = [rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05), rng.uniform(-np.pi, np.pi)]
    q[3:7] = pin.Quaternion(pin.rpy.rpyToMatrix(*rpy)).coeffs()
    q[7:] += rng.uniform(-0.1, 0.1, 10)
    return q, rng.normal(size=16) * v_scale


def random_cases(robot: RobotModel, heavy: bool):
    """Seeded states, stance patterns, MPC inputs and targets; ``heavy`` loads the legs to their
    torque limits (350 N of normal force)."""
    rng = np.random.default_rng(SEED + (100 if heavy else 0))
    cases = []
    for i in range(12):
        q, v = random_state(robot, rng, 0.3)
        stance = PATTERNS[i % 3]
        feet = [n for n in range(2) if stance[n]]
        u = np.zeros(10)
        for n in feet:
            fz = (350.0 if heavy else 108.0) / len(feet) + (0.0 if heavy else rng.normal() * 10.0)
            u[foot_input_index(n)] = [
                rng.normal() * (20 if heavy else 5),
                rng.normal() * (20 if heavy else 5),
                fz,
                rng.normal() * 0.5,
                rng.normal() * 0.2,
            ]
        terms = Terms(robot, q, v)
        target = BodyTarget(
            p=terms.p + rng.uniform(-0.03, 0.03, 3),
            v=rng.uniform(-0.2, 0.2, 3),
            a=rng.uniform(-1.0, 1.0, 3),
            rpy=rpy_from_matrix(terms.R) + rng.uniform(-0.05, 0.05, 3),
            omega=rng.uniform(-0.3, 0.3, 3),
        )
        cases.append((q, v, stance, u, target, terms))
    return cases


def with_swing_and_cop(robot, rng: np.random.Generator):
    """The random cases with the controller's optional arguments: a planned acceleration for each
    swinging foot and, every other case, a centre-of-pressure range per foot."""
    for i, (q, v, stance, u, target, terms) in enumerate(random_cases(robot, heavy=False)):
        swing_acc = {n: rng.normal(size=5) * [2.0, 2.0, 2.0, 0.5, 0.5] for n in range(2) if not stance[n]}
        cop = np.array([[-0.02, 0.03], [0.0, 0.05]]) if i % 2 else None
        yield (q, v, np.array(stance), u, target, swing_acc or None, cop), terms
