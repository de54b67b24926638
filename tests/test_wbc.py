"""afmpc.wbc: the whole-body controller (paper eq. 10-14) against Pinocchio terms and MuJoCo physics.

Every check recomputes M, h = C + g and the contact Jacobians J_c with its own ``pin.Data`` (not the
robot's, which the WBC uses), from Pinocchio's frame Jacobians and the paper's L selection
(:mod:`wbc_reference`). The QP itself is checked in test_wbc_qp.py.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from wbc_reference import (
    BASE_RESIDUAL_N,
    LIMIT_TOL,
    SEED,
    Terms,
    assert_eq13_eq14,
    contact_acceleration,
    random_cases,
    random_state,
    replay,
    stance_joints,
    static_u,
    within_limits,
)

from afmpc.contact import ContactLimits
from afmpc.controller import ControllerConfig, LocomotionController
from afmpc.errors import ConfigError
from afmpc.gait import GaitSchedule
from afmpc.model import RobotModel, rpy_from_matrix
from afmpc.reference import HeightReference
from afmpc.sim import Simulator
from afmpc.terrain import Stone, Terrain
from afmpc.types import BodyTarget
from afmpc.wbc import Wbc, WbcConfig


def flat_terrain() -> Terrain:
    return Terrain(
        (
            Stone(x=0.8, top=0.0, size_x=2.0, size_y=0.6, shape="flat"),
            Stone(x=3.0, top=0.0, size_x=1.0, size_y=0.6, shape="flat"),
        )
    )


# ---------------------------------------------------------------------------------------- statics
@pytest.mark.parametrize("case", range(4))
def test_zero_task_error_with_balancing_forces_needs_no_relaxation(robot, case: int) -> None:
    rng = np.random.default_rng(SEED + case)
    if case == 0:
        q = robot.standing_configuration(np.array([0.0, 0.0, 0.55]))
    else:
        q, _ = random_state(robot, rng, 0.0)
    v = np.zeros(16)
    terms = Terms(robot, q, v)
    u = static_u(terms)
    assert within_limits(u, (True, True), ContactLimits(), 0.0)  # the statics are feasible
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
@pytest.mark.parametrize("heavy", [False, True])
def test_torques_follow_eq14_within_limits(robot, heavy: bool) -> None:
    """Random states, patterns, inputs and targets; heavy: 350 N of MPC normal force with force
    relaxation made expensive (w_du = 1e4; at the default 0.01 the QP sheds up to 260 N of du
    rather than touch a torque limit), so that eq. 13c binds."""
    # heavy: with the stance feet's pitch brought back as well (kp_foot_pitch, off by default)
    cfg = WbcConfig(w_du=1e4, kp_foot_pitch=2500.0) if heavy else WbcConfig()
    wbc = Wbc(robot, cfg)  # one instance through all cases: warm starts and pattern changes
    lim = ContactLimits()
    binding = 0
    for q, v, stance, u, target, terms in random_cases(robot, heavy):
        robot.update(q, v)
        res = wbc.solve(q, v, np.array(stance), u, target)
        assert res.ok, res.status
        J, idx = terms.stance_jacobian(stance)
        generalized = terms.M @ (res.qdd_cmd + res.dqdd) + terms.h - J.T @ res.u[idx]
        assert np.abs(generalized[:6]).max() <= BASE_RESIDUAL_N  # eq. 13a
        np.testing.assert_allclose(res.tau, generalized[6:], rtol=1e-12, atol=1e-10)  # eq. 14
        joints = stance_joints(stance)
        tau_max = robot.tau_max[joints]
        assert np.all(np.abs(res.tau[joints]) <= tau_max + LIMIT_TOL)  # eq. 13c
        binding += int(np.any(np.abs(res.tau[joints]) >= tau_max - 1e-4))
        assert within_limits(res.u, stance, lim, LIMIT_TOL)  # eq. 13b
        swing = np.setdiff1d(np.arange(10), idx)
        np.testing.assert_array_equal(res.u[swing], u[swing])  # only stance inputs are relaxed
        # qdd_cmd keeps the stance feet still but for their damped pitch rate (rows 3::5) and a pitch
        # beyond the free range brought back, and it realizes the task acceleration exactly.
        a_contact = contact_acceleration(robot, cfg, J, v, stance)
        assert np.abs(J @ res.qdd_cmd - a_contact).max(initial=0.0) <= 1e-6
        v_lin, omega = terms.R @ v[0:3], terms.R @ v[3:6]
        acc_des = wbc.task_acceleration(terms.R, terms.p, v_lin, omega, target)
        Jb_qdd = np.r_[terms.R @ res.qdd_cmd[0:3], terms.R @ res.qdd_cmd[3:6]]
        bias = np.r_[terms.R @ np.cross(v[3:6], v[0:3]), np.zeros(3)]
        np.testing.assert_allclose(Jb_qdd + bias, acc_des, rtol=0, atol=1e-5)
    if heavy:
        assert binding >= 3, binding  # the torque limits really bind in this set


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


@pytest.mark.parametrize(
    ("solver", "status"), [("daqp", "DAQP_ITERLIMIT"), ("proxqp", "PROXQP_MAX_ITER_REACHED")]
)
def test_solver_failure_falls_back_on_the_unrelaxed_input(robot, solver: str, status: str) -> None:
    q, v, stance, u, target, terms = random_cases(robot, heavy=True)[1]
    robot.update(q, v)
    res = Wbc(robot, WbcConfig(max_iter=1, qp_solver=solver)).solve(q, v, np.array(stance), u, target)
    assert not res.ok and res.status == status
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
    u = static_u(terms)  # forces that hold the robot still (what the standing MPC asks for)
    assert within_limits(u, (True, True), ContactLimits(), 0.0)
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
    from afmpc.factory import WalkOptions, policy_controller

    terrain = Terrain(
        (
            Stone(x=10.0, top=0.0, size_x=20.4, size_y=1.0, shape="flat"),
            Stone(x=21.0, top=0.0, size_x=1.0, size_y=0.6, shape="flat"),
        )
    )
    sim = Simulator(terrain, robot)
    st = sim.state()
    settle = 0.2
    options = WalkOptions(mode="fixed", speed_mps=1.0, settle_s=settle)
    ctl = policy_controller(robot, st, options, terrain, [WALK_DT_CYCLE_S[i % 4] for i in range(40)])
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
        assert replay(robot, wbc, call).ok


@pytest.mark.slow
def test_walking_wbc_never_fails_at_stance_switches(robot, walking_wbc_calls) -> None:
    """Regression: with one warm-started ProxQP per QP size, a left/right single-support switch
    (same size, 21 x 6 x 14) warm-started from the other leg's solution, and 2 of the 18 switches
    of this walk hit max_iter (1.5-2 ms) and fell back on unrelaxed torques (fixed in b6a2372)."""
    wbc = Wbc(robot)  # as in LocomotionController: one Wbc for the whole walk
    failed = [i for i, c in enumerate(walking_wbc_calls) if not replay(robot, wbc, c).ok]
    assert failed == [], f"failed ticks {failed}, stance switches {_stance_switches(walking_wbc_calls)}"


@pytest.mark.slow
def test_walking_ticks_follow_eq13_eq14(robot, walking_wbc_calls) -> None:
    """Every recorded tick of the walk (with the controller's CoP ranges), replayed through one Wbc,
    against the equations with terms computed apart from the WBC."""
    cfg = WbcConfig()
    wbc = Wbc(robot, cfg)
    for call in walking_wbc_calls:
        res = replay(robot, wbc, call)
        assert res.ok, res.status
        assert_eq13_eq14(robot, cfg, res, call, Terms(robot, call[0], call[1]))


def test_centre_of_pressure_ranges_bound_the_relaxed_moments(robot) -> None:
    """A per-foot CoP range (a narrow stone): the relaxed input keeps M_y = -d F_z with d inside it.

    The MPC inputs of these cases have M_y of either sign, so some lie outside the ranges and the
    WBC must move them onto a bound (counted, so the test cannot pass vacuously)."""
    cop = np.array([[0.0, 0.02], [0.01, 0.04]])
    wbc = Wbc(robot)
    on_bound = 0
    for q, v, stance, u, target, _ in random_cases(robot, heavy=False):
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
