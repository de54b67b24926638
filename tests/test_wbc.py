"""afmpc.wbc: the whole-body controller (paper eq. 10-14) against Pinocchio terms and MuJoCo physics.

Every check recomputes M, h = C + g and the contact Jacobians J_c with its own ``pin.Data`` (not the
robot's, which the WBC uses), from Pinocchio's frame Jacobians and the paper's L selection.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from qp_reference import osqp_optimum

from afmpc.contact import ContactLimits
from afmpc.controller import ControllerConfig, LocomotionController
from afmpc.dynamics import foot_input_index
from afmpc.errors import ConfigError
from afmpc.gait import GaitSchedule
from afmpc.model import FOOT_SITES, L_SELECT, N_LEG, RobotModel, rot_z, rpy_from_matrix
from afmpc.qp import QpSolver
from afmpc.reference import HeightReference
from afmpc.sim import Simulator
from afmpc.terrain import Stone, Terrain
from afmpc.types import BodyTarget
from afmpc.wbc import Wbc, WbcConfig

SEED = 4242
PATTERNS = ((True, True), (True, False), (False, True))
BASE_RESIDUAL_N = 1e-5  # eq. 13a; ProxQP eps_abs = 1e-6, measured <= 2.3e-8 with the default weights
LIMIT_TOL = 1e-5  # torque [N m] and contact-limit [N] slack
OSQP_TAU_ATOL = 1e-6  # [N m], [N]: ProxQP at eps_abs 1e-9 vs the certified OSQP optimum (measured 3.3e-8)


def flat_terrain() -> Terrain:
    return Terrain(
        (
            Stone(x=0.8, top=0.0, size_x=2.0, size_y=0.6, shape="flat"),
            Stone(x=3.0, top=0.0, size_x=1.0, size_y=0.6, shape="flat"),
        )
    )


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


def _stance_joints(stance: tuple[bool, bool]) -> np.ndarray:
    """Indices into tau (10,) of the stance legs' joints."""
    return np.array([N_LEG * n + k for n in range(2) if stance[n] for k in range(N_LEG)], dtype=int)


def _static_u(terms: Terms) -> np.ndarray:
    """u (10,) with the floating-base rows of h - J_c^T u = 0 (double stance, v = 0), least norm."""
    J, idx = terms.stance_jacobian((True, True))
    u = np.zeros(10)
    u[idx] = np.linalg.lstsq(J[:, :6].T, terms.h[:6], rcond=None)[0]
    return u


def _replay(robot: RobotModel, wbc: Wbc, call):
    """One recorded WBC call (q, v, ...) on a model updated for its state."""
    robot.update(call[0], call[1])
    return wbc.solve(*call)


def _within_limits(u: np.ndarray, stance, lim: ContactLimits, tol: float, cop=None) -> bool:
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


def _assert_eq13_eq14(robot, cfg: WbcConfig, res, call, terms: Terms) -> None:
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
    joints = _stance_joints(stance)
    assert np.all(np.abs(res.tau[joints]) <= robot.tau_max[joints] + LIMIT_TOL)  # eq. 13c
    assert _within_limits(res.u, stance, cfg.limits, LIMIT_TOL, cop)  # eq. 13b
    swing = np.setdiff1d(np.arange(10), idx)
    np.testing.assert_array_equal(res.u[swing], u[swing])
    a_contact = np.zeros(J.shape[0])
    a_contact[3::5] = -cfg.kd_foot_pitch * (J[3::5] @ v)
    assert np.abs(J @ res.qdd_cmd - a_contact).max(initial=0.0) <= 1e-6
    for foot, acc in (swing_acc or {}).items():
        assert np.abs(terms.Jc[foot] @ res.qdd_cmd - acc).max() <= 1e-6


def _random_state(robot: RobotModel, rng: np.random.Generator, v_scale: float):
    """Pinocchio (q, v) near the nominal stance: any yaw, small tilt, joint offsets up to 0.1 rad."""
    q = robot.standing_configuration(np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), 0.55]))
    rpy = [rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05), rng.uniform(-np.pi, np.pi)]
    q[3:7] = pin.Quaternion(pin.rpy.rpyToMatrix(*rpy)).coeffs()
    q[7:] += rng.uniform(-0.1, 0.1, 10)
    return q, rng.normal(size=16) * v_scale


# ---------------------------------------------------------------------------------------- statics
@pytest.mark.parametrize("case", range(4))
def test_zero_task_error_with_balancing_forces_needs_no_relaxation(robot, case: int) -> None:
    rng = np.random.default_rng(SEED + case)
    if case == 0:
        q = robot.standing_configuration(np.array([0.0, 0.0, 0.55]))
    else:
        q, _ = _random_state(robot, rng, 0.0)
    v = np.zeros(16)
    terms = Terms(robot, q, v)
    u = _static_u(terms)
    assert _within_limits(u, (True, True), ContactLimits(), 0.0)  # the statics are feasible
    J, idx = terms.stance_jacobian((True, True))
    np.testing.assert_allclose(terms.h[:6] - J[:, :6].T @ u[idx], 0.0, atol=1e-9)
    target = BodyTarget(p=terms.p, rpy=rpy_from_matrix(terms.R))
    robot.update(q, v)
    res = Wbc(robot).solve(q, v, np.array([True, True]), u, target)
    assert res.ok, res.status
    np.testing.assert_allclose(res.qdd_cmd, 0.0, atol=1e-6)
    np.testing.assert_allclose(res.dqdd, 0.0, atol=1e-6)
    np.testing.assert_allclose(res.u - u, 0.0, atol=1e-6)
    # Then eq. 14 is plain gravity compensation through the stance legs.
    np.testing.assert_allclose(res.tau, (terms.h - J.T @ u[idx])[6:], rtol=0, atol=1e-5)


# ---------------------------------------------------------------------------------------- eq. 14
def _random_cases(robot: RobotModel, heavy: bool):
    """Seeded states, stance patterns, MPC inputs and targets; ``heavy`` loads the legs to their
    torque limits (350 N of normal force)."""
    rng = np.random.default_rng(SEED + (100 if heavy else 0))
    cases = []
    for i in range(12):
        q, v = _random_state(robot, rng, 0.3)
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


@pytest.mark.parametrize("heavy", [False, True])
def test_torques_follow_eq14_within_limits(robot, heavy: bool) -> None:
    """Random states, patterns, inputs and targets; heavy: 350 N of MPC normal force with force
    relaxation made expensive (w_du = 1e4; at the default 0.01 the QP sheds up to 260 N of du
    rather than touch a torque limit), so that eq. 13c binds."""
    cfg = WbcConfig(w_du=1e4) if heavy else WbcConfig()
    wbc = Wbc(robot, cfg)  # one instance through all cases: warm starts and pattern changes
    lim = ContactLimits()
    binding = 0
    for q, v, stance, u, target, terms in _random_cases(robot, heavy):
        robot.update(q, v)
        res = wbc.solve(q, v, np.array(stance), u, target)
        assert res.ok, res.status
        J, idx = terms.stance_jacobian(stance)
        generalized = terms.M @ (res.qdd_cmd + res.dqdd) + terms.h - J.T @ res.u[idx]
        assert np.abs(generalized[:6]).max() <= BASE_RESIDUAL_N  # eq. 13a
        np.testing.assert_allclose(res.tau, generalized[6:], rtol=1e-12, atol=1e-10)  # eq. 14
        joints = _stance_joints(stance)
        tau_max = robot.tau_max[joints]
        assert np.all(np.abs(res.tau[joints]) <= tau_max + LIMIT_TOL)  # eq. 13c
        binding += int(np.any(np.abs(res.tau[joints]) >= tau_max - 1e-4))
        assert _within_limits(res.u, stance, lim, LIMIT_TOL)  # eq. 13b
        swing = np.setdiff1d(np.arange(10), idx)
        np.testing.assert_array_equal(res.u[swing], u[swing])  # only stance inputs are relaxed
        # qdd_cmd keeps the stance feet still but for their damped pitch rate (rows 3::5), and it
        # realizes the task acceleration exactly.
        a_contact = np.zeros(J.shape[0])
        a_contact[3::5] = -cfg.kd_foot_pitch * (J[3::5] @ v)
        assert np.abs(J @ res.qdd_cmd - a_contact).max(initial=0.0) <= 1e-6
        v_lin, omega = terms.R @ v[0:3], terms.R @ v[3:6]
        acc_des = wbc.task_acceleration(terms.R, terms.p, v_lin, omega, target)
        Jb_qdd = np.r_[terms.R @ res.qdd_cmd[0:3], terms.R @ res.qdd_cmd[3:6]]
        bias = np.r_[terms.R @ np.cross(v[3:6], v[0:3]), np.zeros(3)]
        np.testing.assert_allclose(Jb_qdd + bias, acc_des, rtol=0, atol=1e-5)
    if heavy:
        assert binding >= 3, binding  # the torque limits really bind in this set


def _with_swing_and_cop(robot, rng: np.random.Generator):
    """The random cases with the controller's optional arguments: a planned acceleration for each
    swinging foot and, every other case, a centre-of-pressure range per foot."""
    for i, (q, v, stance, u, target, terms) in enumerate(_random_cases(robot, heavy=False)):
        swing_acc = {n: rng.normal(size=5) * [2.0, 2.0, 2.0, 0.5, 0.5] for n in range(2) if not stance[n]}
        cop = np.array([[-0.02, 0.03], [0.0, 0.05]]) if i % 2 else None
        yield (q, v, np.array(stance), u, target, swing_acc or None, cop), terms


def test_swing_task_and_cop_ranges_follow_eq13_eq14(robot) -> None:
    cfg = WbcConfig()
    wbc = Wbc(robot, cfg)
    for call, terms in _with_swing_and_cop(robot, np.random.default_rng(SEED)):
        res = _replay(robot, wbc, call)
        assert res.ok, res.status
        _assert_eq13_eq14(robot, cfg, res, call, terms)


def test_built_qp_is_eq12_eq13_and_maps_back_to_eq14(robot) -> None:
    """The QP that ``build`` returns, against the equations with independently computed terms:
    H the relaxation weights, A z = b the floating-base rows of eq. 14, C's rows the contact limits
    then the stance legs' torques; its solution (by the shared solver, residuals recomputed from
    the data) gives the result ``solve`` returns."""
    cfg = WbcConfig()
    wbc = Wbc(robot, cfg)
    solver = QpSolver(cfg.qp)
    for call, terms in _with_swing_and_cop(robot, np.random.default_rng(SEED)):
        q, v, contact, u = call[:4]
        robot.update(q, v)
        prob = wbc.build(*call)
        stance = tuple(bool(c) for c in contact)
        J, idx = terms.stance_jacobian(stance)
        n = 16 + idx.size
        w = np.r_[np.full(6, cfg.w_qdd_base), np.full(10, cfg.w_qdd_joint), np.full(idx.size, cfg.w_du)]
        np.testing.assert_array_equal(prob.H, np.diag(2.0 * w))
        np.testing.assert_array_equal(prob.g, np.zeros(n))
        rhs = terms.M @ prob.qdd_cmd + terms.h - J.T @ u[idx]
        np.testing.assert_allclose(prob.A, np.hstack([terms.M[:6], -J[:, :6].T]), atol=1e-9)
        np.testing.assert_allclose(prob.b, -rhs[:6], atol=1e-9)
        n_feet, joints = idx.size // 5, 6 + _stance_joints(stance)
        assert prob.C.shape == (9 * n_feet + joints.size, n)
        lim_rows = prob.C[: 9 * n_feet]
        np.testing.assert_array_equal(lim_rows[:, :16], 0.0)
        for k, foot in enumerate(f for f in range(2) if stance[f]):
            rows = cfg.limits.rows(None if call[6] is None else tuple(call[6][foot]))
            np.testing.assert_array_equal(lim_rows[9 * k : 9 * k + 9, 16 + 5 * k : 21 + 5 * k], rows)
        tau_rows = prob.C[9 * n_feet :]
        np.testing.assert_allclose(tau_rows, np.hstack([terms.M[joints], -J[:, joints].T]), atol=1e-9)
        tau_max = robot.tau_max[joints - 6]
        np.testing.assert_allclose(prob.u[9 * n_feet :], tau_max - rhs[joints], atol=1e-9)
        np.testing.assert_allclose(prob.l[9 * n_feet :], -tau_max - rhs[joints], atol=1e-9)
        sol = solver.solve(prob.key, prob.H, prob.g, prob.A, prob.b, prob.C, prob.l, prob.u)
        assert sol.found and sol.primal_residual <= cfg.eps_abs and sol.dual_residual <= cfg.eps_abs
        res = wbc.solve(*call)
        np.testing.assert_allclose(prob.torques(sol.x), res.tau, rtol=0, atol=1e-9)
        np.testing.assert_allclose(prob.inputs(sol.x), res.u, rtol=0, atol=1e-9)


@pytest.mark.parametrize("heavy", [False, True])
def test_wbc_qp_matches_osqp(robot, heavy: bool) -> None:
    """The WBC's QP solved by ProxQP (eps_abs 1e-9) and by OSQP with a certified KKT step: the same
    relaxation; heavy: the torque limits bind (w_du = 1e4, as in the eq. 14 test)."""
    cfg = WbcConfig(eps_abs=1e-9, max_iter=10_000, w_du=1e4 if heavy else 0.01)
    wbc = Wbc(robot, cfg)
    for q, v, stance, u, target, _ in _random_cases(robot, heavy):
        robot.update(q, v)
        prob = wbc.build(q, v, np.array(stance), u, target)
        res = wbc.solve(q, v, np.array(stance), u, target)
        assert res.ok, res.status
        z_ref = osqp_optimum(
            prob.H, prob.g, np.vstack([prob.A, prob.C]), np.r_[prob.b, prob.l], np.r_[prob.b, prob.u]
        )
        np.testing.assert_allclose(res.tau, prob.torques(z_ref), rtol=0, atol=OSQP_TAU_ATOL)
        np.testing.assert_allclose(res.u, prob.inputs(z_ref), rtol=0, atol=OSQP_TAU_ATOL)


def test_task_acceleration_is_the_pd_law_of_eq11(robot) -> None:
    cfg = WbcConfig()
    wbc = Wbc(robot, cfg)
    R = pin.rpy.rpyToMatrix(0.02, -0.03, 0.4)
    p, v, w = np.array([0.1, 0.2, 0.5]), np.array([0.3, -0.1, 0.05]), np.array([0.1, 0.2, -0.3])
    rpy_des = np.array([0.02, -0.03, 0.45])  # a pure yaw error of 0.05 rad
    target = BodyTarget(
        p=p + np.array([0.01, -0.02, 0.03]), v=v + 0.1, a=np.array([1.0, 2.0, 3.0]), rpy=rpy_des
    )
    acc = wbc.task_acceleration(R, p, v, w, target)
    np.testing.assert_allclose(
        acc[:3], np.multiply(cfg.kp_pos, [0.01, -0.02, 0.03]) + np.multiply(cfg.kd_pos, 0.1) + [1, 2, 3]
    )
    e_ori = pin.log3(pin.rpy.rpyToMatrix(*rpy_des) @ R.T)
    np.testing.assert_allclose(e_ori, [0.0, 0.0, 0.05], atol=1e-12)  # world z for a yaw error
    np.testing.assert_allclose(acc[3:], np.multiply(cfg.kp_ori, e_ori) - np.multiply(cfg.kd_ori, w))


def test_solver_failure_falls_back_on_the_unrelaxed_input(robot) -> None:
    q, v, stance, u, target, terms = _random_cases(robot, heavy=True)[1]
    robot.update(q, v)
    res = Wbc(robot, WbcConfig(max_iter=1)).solve(q, v, np.array(stance), u, target)
    assert not res.ok and res.status == "PROXQP_MAX_ITER_REACHED"
    np.testing.assert_array_equal(res.dqdd, 0.0)
    np.testing.assert_array_equal(res.u, u)
    J, idx = terms.stance_jacobian(stance)
    np.testing.assert_allclose(res.tau, (terms.M @ res.qdd_cmd + terms.h - J.T @ u[idx])[6:], atol=1e-10)


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(kp_pos=(1.0, 1.0)),
        dict(kd_ori=(1.0, -1.0, 1.0)),
        dict(w_qdd_base=0.0),
        dict(w_du=-1.0),
        dict(damping=0.0),
        dict(eps_abs=0.0),
    ],
)
def test_bad_wbc_config_raises(kwargs) -> None:
    with pytest.raises(ConfigError):
        WbcConfig(**kwargs)


# ---------------------------------------------------------------------------------------- MuJoCo
def _standing_loop(robot: RobotModel, duration_s: float):
    """The robot standing under MPC+WBC on flat ground for ``duration_s`` (1 kHz)."""
    sim = Simulator(flat_terrain(), robot)
    st = sim.state()
    robot.update(st.q_pin)
    ref = HeightReference(p0=st.x[3:6].copy(), feet=robot.foot_positions(), amplitude_m=0.0, start_s=0.0)
    ctl = LocomotionController(robot, GaitSchedule.standing(duration_s + 1.0), ref, ControllerConfig())
    states = [st]
    for _ in range(round(duration_s / sim.config.control_dt_s)):
        tau, _ = ctl.step(st)
        sim.step(tau)
        st = sim.state()
        states.append(st)
    return sim, ctl, states


@pytest.fixture(scope="module")
def settled(robot):
    """1 s of standing: both feet in contact, at rest (|v| < 1e-4; measured 3e-6, 9e-4 after 0.5 s)."""
    sim, ctl, states = _standing_loop(robot, 1.0)
    st = states[-1]
    assert st.contact.all() and np.abs(st.v_pin).max() < 1e-4
    return sim, ctl, st


def _mujoco_base_acceleration(sim: Simulator, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World-frame linear and angular acceleration of the trunk for torques tau, state unchanged."""
    data = sim.data
    data.ctrl[:10] = tau
    mujoco.mj_forward(sim.model, data)
    R = data.xmat[sim.model.body("trunk").id].reshape(3, 3)
    return data.qacc[0:3].copy(), R @ data.qacc[3:6]  # free joint: linear world, angular body


def test_commanded_acceleration_appears_in_mujoco(robot, settled) -> None:
    """One control tick: a target 2 cm above the trunk asks for kp e = 2 m/s^2 upward.

    Tolerance 10 % of kp e on the vertical MuJoCo acceleration (measured 1.849 m/s^2, -7.6 %: the
    QP's relaxation trades 5.5 % of it for smaller du at these weights, w_du 0.01 vs w_qdd 10/100,
    and MuJoCo's soft contacts, solimp 0.95-0.99, give another 2.2 %), and 5 % of the WBC's own
    realized acceleration qdd_cmd + dqdd (measured 2.2 %). x and pitch targets: signs, and pitch
    within 10 % (measured -6.4 %); an x offset mostly becomes a pitch-up here, as the line feet
    cannot hold the moment of a 22 N horizontal push (0.74 of 2 m/s^2 forward).
    """
    sim, _, st = settled
    q, v = st.q_pin, st.v_pin
    wbc = Wbc(robot)
    terms = Terms(robot, q, v)
    u = _static_u(terms)  # forces that hold the robot still (what the standing MPC asks for)
    assert _within_limits(u, (True, True), ContactLimits(), 0.0)
    rpy = rpy_from_matrix(terms.R)
    contact = np.array([True, True])
    robot.update(q, v)
    base = wbc.solve(q, v, contact, u, BodyTarget(p=terms.p, rpy=rpy))
    lin0, ang0 = _mujoco_base_acceleration(sim, base.tau)
    assert np.abs(lin0).max() < 0.01 and np.abs(ang0).max() < 0.01  # at rest, and stays so

    cfg = wbc.config
    dz = 0.02
    up = BodyTarget(p=terms.p + np.array([0.0, 0.0, dz]), rpy=rpy)
    res = wbc.solve(q, v, contact, u, up)
    lin, _ = _mujoco_base_acceleration(sim, res.tau)
    commanded = cfg.kp_pos[2] * dz
    acc_des = wbc.task_acceleration(terms.R, terms.p, terms.R @ v[:3], terms.R @ v[3:6], up)
    assert acc_des[2] == pytest.approx(commanded, rel=1e-3)  # v ~ 0: the kd term is negligible
    assert lin[2] == pytest.approx(commanded, rel=0.10)
    realized = terms.R @ (res.qdd_cmd + res.dqdd)[0:3]
    assert lin[2] == pytest.approx(realized[2], rel=0.05)
    assert abs(lin[0]) < 0.05 * commanded and abs(lin[1]) < 1e-6
    down = wbc.solve(q, v, contact, u, BodyTarget(p=terms.p - np.array([0.0, 0.0, dz]), rpy=rpy))
    assert _mujoco_base_acceleration(sim, down.tau)[0][2] == pytest.approx(-lin[2], rel=0.02)

    fwd = wbc.solve(q, v, contact, u, BodyTarget(p=terms.p + np.array([dz, 0.0, 0.0]), rpy=rpy))
    lin_x, _ = _mujoco_base_acceleration(sim, fwd.tau)
    assert lin_x[0] > 0.25 * cfg.kp_pos[0] * dz  # forward (measured 0.74 m/s^2)
    pitch = 0.05
    nose = wbc.solve(q, v, contact, u, BodyTarget(p=terms.p, rpy=rpy + np.array([0.0, pitch, 0.0])))
    _, ang_p = _mujoco_base_acceleration(sim, nose.tau)
    assert ang_p[1] == pytest.approx(cfg.kp_ori[1] * pitch, rel=0.10)  # positive pitch: nose down
    assert abs(ang_p[0]) < 1e-6 and abs(ang_p[2]) < 1e-6


@pytest.mark.slow
def test_standing_two_seconds_keeps_the_trunk_still(robot) -> None:
    """2 s of standing under MPC+WBC: trunk within 1 mm of its start height, tilt within 5 mrad.

    Measured: 0.035 mm height excursion (the first 10 ms, settling on the contacts), 5e-5 rad tilt,
    14 um horizontal drift, no MPC or WBC failure. The issue asked for 5 mm and 0.02 rad; these
    bounds are five and four times tighter with a margin of 30x and 100x over the measurement.
    """
    _, ctl, states = _standing_loop(robot, 2.0)
    z0 = states[0].x[5]
    height = np.array([s.x[5] for s in states]) - z0
    tilt = np.array([np.abs(s.x[0:2]).max() for s in states])
    drift = states[-1].x[3:5] - states[0].x[3:5]
    assert np.abs(height).max() < 1e-3
    assert tilt.max() < 5e-3
    assert np.abs(drift).max() < 1e-3
    assert np.abs(states[-1].x[2]) < 1e-3  # yaw
    assert ctl.mpc_failures == 0 and ctl.wbc_failures == 0
    assert all(s.contact.all() for s in states[10:])


# ---------------------------------------------------------------------------------------- walking
WALK_DT_CYCLE_S = (0.03, 0.035, 0.025, 0.04)


@pytest.fixture(scope="module")
def walking_wbc_calls(robot):
    """Every tick's WBC input (all arguments: state, stance, MPC input, target, swing accelerations,
    centre-of-pressure ranges) of 3 s of flat walking at 1 m/s (step period changing every step)."""
    from afmpc.reference import SpeedProfile, VelocityReference

    terrain = Terrain(
        (
            Stone(x=10.0, top=0.0, size_x=20.4, size_y=1.0, shape="flat"),
            Stone(x=21.0, top=0.0, size_x=1.0, size_y=0.6, shape="flat"),
        )
    )
    sim = Simulator(terrain, robot)
    st = sim.state()
    settle = 0.2
    sched = GaitSchedule.walking([WALK_DT_CYCLE_S[i % 4] for i in range(40)], settle_s=settle)
    ref = VelocityReference(robot, sched, SpeedProfile(1.0, start_s=settle, ramp_s=1.0), st.x[3:6])
    ctl = LocomotionController(robot, sched, ref, ControllerConfig())
    calls = []
    solve = ctl.wbc.solve

    def recording(*args, **kwargs):
        calls.append(tuple(a.copy() if isinstance(a, np.ndarray) else a for a in args))
        return solve(*args, **kwargs)

    ctl.wbc.solve = recording
    for _ in range(3000):
        tau, _ = ctl.step(st)
        sim.step(tau)
        st = sim.state()
        assert sim.fall_reason() is None
    assert st.x[3] > 1.5  # it walked
    return calls


def _stance_switches(calls) -> list[int]:
    return [i for i in range(1, len(calls)) if not np.array_equal(calls[i][2], calls[i - 1][2])]


@pytest.mark.slow
def test_walking_wbc_inputs_solve_with_a_qp_per_stance_pattern(robot, walking_wbc_calls) -> None:
    """Replayed with one Wbc per stance pattern (so warm starts never cross a left/right switch),
    every WBC update of the walk succeeds."""
    assert len(_stance_switches(walking_wbc_calls)) >= 15
    per_pattern: dict[tuple, Wbc] = {}
    for call in walking_wbc_calls:
        wbc = per_pattern.setdefault(tuple(call[2]), Wbc(robot))
        assert _replay(robot, wbc, call).ok


@pytest.mark.slow
def test_walking_wbc_never_fails_at_stance_switches(robot, walking_wbc_calls) -> None:
    """Regression: with one warm-started ProxQP per QP size, a left/right single-support switch
    (same size, 21 x 6 x 14) warm-started from the other leg's solution, and 2 of the 18 switches
    of this walk hit max_iter (1.5-2 ms) and fell back on unrelaxed torques (fixed in b6a2372)."""
    wbc = Wbc(robot)  # as in LocomotionController: one Wbc for the whole walk
    failed = [i for i, c in enumerate(walking_wbc_calls) if not _replay(robot, wbc, c).ok]
    assert failed == [], f"failed ticks {failed}, stance switches {_stance_switches(walking_wbc_calls)}"


@pytest.mark.slow
def test_walking_ticks_follow_eq13_eq14(robot, walking_wbc_calls) -> None:
    """Every recorded tick of the walk (with the controller's CoP ranges), replayed through one Wbc,
    against the equations with terms computed apart from the WBC."""
    cfg = WbcConfig()
    wbc = Wbc(robot, cfg)
    for call in walking_wbc_calls:
        res = _replay(robot, wbc, call)
        assert res.ok, res.status
        _assert_eq13_eq14(robot, cfg, res, call, Terms(robot, call[0], call[1]))


def test_centre_of_pressure_ranges_bound_the_relaxed_moments(robot) -> None:
    """A per-foot CoP range (a narrow stone): the relaxed input keeps M_y = -d F_z with d inside it.

    The MPC inputs of these cases have M_y of either sign, so some lie outside the ranges and the
    WBC must move them onto a bound (counted, so the test cannot pass vacuously)."""
    cop = np.array([[0.0, 0.02], [0.01, 0.04]])
    wbc = Wbc(robot)
    on_bound = 0
    for q, v, stance, u, target, _ in _random_cases(robot, heavy=False):
        robot.update(q, v)
        res = wbc.solve(q, v, np.array(stance), u, target, None, cop)
        assert res.ok, res.status  # every case is feasible: none may be skipped
        for n in range(2):
            if not stance[n]:
                continue
            fz, my = res.u[3 * n + 2], res.u[6 + 2 * n]
            assert -cop[n, 1] * fz - 1e-4 <= my <= -cop[n, 0] * fz + 1e-4
            on_bound += min(abs(my + cop[n, 1] * fz), abs(my + cop[n, 0] * fz)) < 1e-3
    assert on_bound >= 3
