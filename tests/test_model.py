"""afmpc.model: Pinocchio and MuJoCo must describe the same robot; IK must invert FK; robot facts.

Conventions checked here (robot.md, model.py docstring). With R the trunk rotation and
T = blockdiag(R, I3, I10):

* velocities  v_mj = T v_pin  (MuJoCo free joint: world linear; Pinocchio: body linear)
* forces      tau_pin = Tᵀ tau_mj  (power v_mjᵀ tau_mj = v_pinᵀ tau_pin)
* Jacobians   J_pin = J_mj T
* mass matrix M_pin = Tᵀ M_mj T
* bias forces: v_mj' = T v_pin' + T' v_pin, so Tᵀ(M_mj v_mj' + b_mj) = tau_pin gives
      b_pin = Tᵀ (b_mj + M_mj T' v_pin),   T' v_pin = [R (omega_b x v_b); 0; 0].
  The T' term vanishes at v = 0 (gravity only) and whenever the body linear velocity v_b = 0, so
  there b_pin = Tᵀ b_mj exactly; at a general v the correction is needed (and tested as such).
* accelerations: qacc_mj = T a_pin + T' v_pin for the same applied generalized forces.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from afmpc.errors import IKError
from afmpc.mjcf import mjcf_motors, mjcf_site_positions, motor_limits, site_positions
from afmpc.model import (
    FOOT_SITES,
    HEEL_SITES,
    JOINT_NAMES,
    L_SELECT,
    TOE_SITES,
    TRUNK_BODY,
    RobotModel,
    apparent_mass,
    mj_to_pin,
    pin_to_mj,
    rot_z,
)

N_CONFIGS = 20
SEED = 20240611


# ------------------------------------------------------------------ helpers
def _random_mj_states(robot, seed: int = SEED, n: int = N_CONFIGS):
    """n MuJoCo (qpos, qvel): random trunk position, uniformly random orientation, joints uniform
    within their limits (shrunk by 1e-6 so no MuJoCo limit constraint is active), random qvel."""
    rng = np.random.default_rng(seed)
    states = []
    for _ in range(n):
        qpos = np.empty(17)
        qpos[0:3] = rng.uniform(-1.0, 1.0, 3)
        quat = rng.normal(size=4)
        qpos[3:7] = quat / np.linalg.norm(quat)  # wxyz, uniform on SO(3)
        qpos[7:] = rng.uniform(robot.q_min + 1e-6, robot.q_max - 1e-6)
        qvel = rng.normal(size=16) * np.r_[np.full(6, 1.0), np.full(10, 3.0)]
        states.append((qpos, qvel))
    return states


def _forward(robot, qpos, qvel, ctrl=None, qfrc_applied=None) -> mujoco.MjData:
    m = robot.mj_model
    d = mujoco.MjData(m)
    d.qpos[:] = qpos
    d.qvel[:] = qvel
    if ctrl is not None:
        d.ctrl[:] = ctrl
    if qfrc_applied is not None:
        d.qfrc_applied[:] = qfrc_applied
    mujoco.mj_forward(m, d)
    assert d.nefc == 0, "no contact or limit constraint may be active in these comparisons"
    return d


def _T(R: np.ndarray) -> np.ndarray:
    T = np.eye(16)
    T[:3, :3] = R
    return T


def _trunk_R(q_pin: np.ndarray) -> np.ndarray:
    return pin.Quaternion(q_pin[3:7]).toRotationMatrix()  # coeffs order xyzw


def _Tdot_v(R: np.ndarray, v_pin: np.ndarray) -> np.ndarray:
    """T' v_pin = [R (omega_body x v_body); 0]."""
    out = np.zeros(16)
    out[:3] = R @ np.cross(v_pin[3:6], v_pin[0:3])
    return out


def _mj_full_M(robot, d) -> np.ndarray:
    M = np.zeros((16, 16))
    mujoco.mj_fullM(robot.mj_model, d, M)
    return M


def _mj_site_jac(robot, d, site: str) -> np.ndarray:
    jacp = np.zeros((3, 16))
    jacr = np.zeros((3, 16))
    mujoco.mj_jacSite(robot.mj_model, d, jacp, jacr, robot.mj_model.site(site).id)
    return np.vstack([jacp, jacr])


def _report(name: str, err: float) -> None:
    print(f"\n[pin-vs-mujoco] max |{name}| over {N_CONFIGS} configs = {err:.3e}")


@pytest.fixture(scope="module")
def states(robot):
    return _random_mj_states(robot)


# ------------------------------------------------------------------ conversions
def test_mj_pin_round_trip(robot, states):
    err = 0.0
    for qpos, qvel in states:
        q, v = mj_to_pin(qpos, qvel)
        assert np.isclose(np.linalg.norm(q[3:7]), 1.0)
        qpos2, qvel2 = pin_to_mj(q, v)
        err = max(err, np.abs(qpos2 - qpos).max(), np.abs(qvel2 - qvel).max())
        q2, v2 = mj_to_pin(qpos2, qvel2)
        err = max(err, np.abs(q2 - q).max(), np.abs(v2 - v).max())
    assert err < 1e-14


def test_quaternion_convention_matches_mujoco_rotation(robot, states):
    err = 0.0
    for qpos, qvel in states:
        q, _ = mj_to_pin(qpos, qvel)
        d = _forward(robot, qpos, qvel)
        err = max(
            err,
            np.abs(_trunk_R(q) - d.xmat[robot.mj_model.body(TRUNK_BODY).id].reshape(3, 3)).max(),
        )
    _report("R_pin - xmat_mj", err)
    assert err < 1e-14


def test_mj_to_pin_velocity_maps_site_velocities(robot, states):
    """J_pin(q) v_pin == J_mj(qpos) qvel for every foot site (linear and angular, world)."""
    err = 0.0
    for qpos, qvel in states:
        q, v = mj_to_pin(qpos, qvel)
        d = _forward(robot, qpos, qvel)
        robot.update(q)
        J = robot.foot_jacobians()
        for leg, site in enumerate(FOOT_SITES):
            err = max(err, np.abs(J[leg] @ v - _mj_site_jac(robot, d, site) @ qvel).max())
    _report("J_pin v_pin - J_mj qvel", err)
    assert err < 1e-12


# ------------------------------------------------------------------ Pinocchio vs MuJoCo
def test_total_mass_agrees(robot):
    mj_mass = float(np.sum(robot.mj_model.body_mass))
    _report("mass_pin - mass_mj", abs(robot.mass_kg - mj_mass))
    assert robot.mass_kg == pytest.approx(mj_mass, abs=1e-12)
    assert robot.trunk_mass_kg == pytest.approx(robot.mj_model.body(TRUNK_BODY).mass[0], abs=1e-12)


def test_com_agrees(robot, states):
    err = 0.0
    trunk = robot.mj_model.body(TRUNK_BODY).id
    for qpos, qvel in states:
        q, _ = mj_to_pin(qpos, qvel)
        d = _forward(robot, qpos, qvel)
        robot.update(q)
        err = max(err, np.abs(robot.com_position() - d.subtree_com[trunk]).max())
    _report("com_pin - subtree_com_mj", err)
    assert err < 1e-12


def test_mass_matrix_agrees(robot, states):
    err = 0.0
    for qpos, qvel in states:
        q, _ = mj_to_pin(qpos, qvel)
        d = _forward(robot, qpos, qvel)
        T = _T(_trunk_R(q))
        robot.update(q)
        M_pin = robot.mass_matrix()
        assert np.array_equal(M_pin, M_pin.T)
        err = max(err, np.abs(M_pin - T.T @ _mj_full_M(robot, d) @ T).max())
    _report("M_pin - T' M_mj T", err)
    assert err < 1e-10


@pytest.mark.parametrize(
    "sites", [FOOT_SITES, TOE_SITES, HEEL_SITES], ids=["center", "toe", "heel"]
)
def test_site_positions_agree(robot, states, sites):
    pm, pd = robot.pin_model, robot.pin_data
    err = 0.0
    for qpos, qvel in states:
        q, _ = mj_to_pin(qpos, qvel)
        d = _forward(robot, qpos, qvel)
        robot.update(q)
        for site in sites:
            p_pin = pd.oMf[pm.getFrameId(site)].translation
            err = max(err, np.abs(p_pin - d.site(site).xpos).max())
        if sites is FOOT_SITES:
            robot.update(q)
            err = max(err, np.abs(robot.foot_positions() - [d.site(s).xpos for s in sites]).max())
    _report(f"p_pin - p_mj ({sites[0]}, ...)", err)
    assert err < 1e-12


def test_foot_rotations_agree(robot, states):
    err = 0.0
    for qpos, qvel in states:
        q, _ = mj_to_pin(qpos, qvel)
        d = _forward(robot, qpos, qvel)
        robot.update(q)
        R_pin = robot.foot_rotations()
        for leg, site in enumerate(FOOT_SITES):
            err = max(err, np.abs(R_pin[leg] - d.site(site).xmat.reshape(3, 3)).max())
    _report("R_foot_pin - R_foot_mj", err)
    assert err < 1e-12


def test_foot_jacobians_agree(robot, states):
    """Pinocchio LOCAL_WORLD_ALIGNED Jacobian (w.r.t. v_pin) == mj_jacSite (w.r.t. qvel) @ T."""
    err = 0.0
    for qpos, qvel in states:
        q, _ = mj_to_pin(qpos, qvel)
        d = _forward(robot, qpos, qvel)
        T = _T(_trunk_R(q))
        robot.update(q)
        J = robot.foot_jacobians()
        assert J.shape == (2, 6, 16)
        for leg, site in enumerate(FOOT_SITES):
            err = max(err, np.abs(J[leg] - _mj_site_jac(robot, d, site) @ T).max())
    _report("J_pin - J_mj T", err)
    assert err < 1e-12


def test_gravity_forces_agree(robot, states):
    """At v = 0 the bias is gravity only and b_pin = Tᵀ b_mj."""
    err = 0.0
    for qpos, _ in states:
        q, v = mj_to_pin(qpos, np.zeros(16))
        d = _forward(robot, qpos, np.zeros(16))
        T = _T(_trunk_R(q))
        robot.update(q, v)
        err = max(err, np.abs(robot.nonlinear_effects() - T.T @ d.qfrc_bias).max())
    _report("g_pin - T' g_mj (v = 0)", err)
    assert err < 1e-10


def test_nonlinear_effects_agree_at_zero_base_linear_velocity(robot, states):
    """v_b = 0 (any omega, any qdot): T' v = 0, so b_pin = Tᵀ b_mj including the Coriolis terms."""
    err = 0.0
    for qpos, qvel in states:
        qvel = qvel.copy()
        qvel[0:3] = 0.0
        q, v = mj_to_pin(qpos, qvel)
        d = _forward(robot, qpos, qvel)
        T = _T(_trunk_R(q))
        robot.update(q, v)
        err = max(err, np.abs(robot.nonlinear_effects() - T.T @ d.qfrc_bias).max())
    _report("b_pin - T' b_mj (v_lin = 0)", err)
    assert err < 1e-10


def test_nonlinear_effects_agree_with_velocity_change_term(robot, states):
    """General v: b_pin = Tᵀ (b_mj + M_mj T' v_pin); without the T' term they differ."""
    err = 0.0
    naive = 0.0
    for qpos, qvel in states:
        q, v = mj_to_pin(qpos, qvel)
        d = _forward(robot, qpos, qvel)
        R = _trunk_R(q)
        T = _T(R)
        robot.update(q, v)
        b_pin = robot.nonlinear_effects()
        b_mj = d.qfrc_bias
        err = max(err, np.abs(b_pin - T.T @ (b_mj + _mj_full_M(robot, d) @ _Tdot_v(R, v))).max())
        naive = max(naive, np.abs(b_pin - T.T @ b_mj).max())
    _report("b_pin - T'(b_mj + M_mj Tdot v)", err)
    assert err < 1e-10
    assert naive > 1e-2  # the test would not see a missing T' term otherwise


def test_forward_dynamics_agree(robot, states):
    """Same actuator torques and base wrench: pin.aba's a maps to MuJoCo's qacc = T a + T' v.

    MuJoCo also applies joint damping (qfrc_passive), which Pinocchio's aba does not model, so it is
    passed to Pinocchio as part of the generalized force; armature is in both mass matrices.
    """
    rng = np.random.default_rng(SEED + 1)
    err = 0.0
    for qpos, qvel in states:
        ctrl = rng.uniform(-robot.tau_max, robot.tau_max)
        wrench = np.zeros(16)
        wrench[:6] = rng.normal(size=6) * 20.0
        d = _forward(robot, qpos, qvel, ctrl=ctrl, qfrc_applied=wrench)
        assert np.allclose(d.qfrc_actuator[6:], ctrl)
        q, v = mj_to_pin(qpos, qvel)
        R = _trunk_R(q)
        T = _T(R)
        tau_pin = T.T @ (d.qfrc_actuator + d.qfrc_applied + d.qfrc_passive)
        a = pin.aba(robot.pin_model, robot.pin_data, q, v, tau_pin)
        err = max(err, np.abs(d.qacc - (T @ a + _Tdot_v(R, v))).max())
    _report("qacc_mj - (T a_pin + Tdot v)", err)
    assert err < 1e-9


def test_apparent_mass_is_mujocos_response_to_a_force_at_the_sole(robot, states):
    """apparent_mass (Pinocchio's M^-1) against MuJoCo: a force f along axis i at a foot site,
    applied as qfrc = J_mj^T f e_i, changes that site's acceleration along i by f / m_i."""
    f = 10.0
    worst = 0.0
    for qpos, qvel in states:
        q, v = mj_to_pin(qpos, qvel)
        robot.update(q, v)
        d0 = _forward(robot, qpos, qvel)
        for leg, site in enumerate(FOOT_SITES):
            m = apparent_mass(robot.foot_jacobians()[leg, :3], robot.mass_matrix_inverse())
            J_mj = _mj_site_jac(robot, d0, site)[:3]
            for i in range(3):
                d = _forward(robot, qpos, qvel, qfrc_applied=J_mj[i] * f)
                response = J_mj[i] @ (d.qacc - d0.qacc)  # the site's extra acceleration along i
                worst = max(worst, abs(m[i] * response / f - 1.0))
                assert 0.0 < m[i] < robot.mass_kg
    _report("m_i a_i / f - 1", worst)
    assert worst < 1e-9


# ------------------------------------------------------------------ IK
def _foot_pose_in_trunk(robot, q_joints: np.ndarray, leg: int):
    """FK with the trunk at the identity: foot_center position, yaw and pitch of the foot x axis."""
    q = robot.standing_configuration()
    q[7:] = q_joints
    robot.update(q)
    p = robot.foot_positions()[leg]
    x = robot.foot_rotations()[leg][:, 0]
    return p, np.arctan2(x[1], x[0]), np.arctan2(-x[2], np.hypot(x[0], x[1]))


def _sample_ik_joints(robot, rng, leg: int, max_sagittal: float) -> np.ndarray:
    """Joints uniform within limits, rejected unless the IK's branch is the unique one: foot below
    the hip (|thigh| <= 1, knee in [-2.4, -0.4]) and a moderate foot pitch s = thigh+knee+ankle."""
    lo, hi = robot.q_min[5 * leg : 5 * leg + 5], robot.q_max[5 * leg : 5 * leg + 5]
    while True:
        qj = rng.uniform(lo, hi)
        if abs(qj[2]) <= 1.0 and -2.4 <= qj[3] <= -0.4 and abs(qj[2:].sum()) <= max_sagittal:
            return qj


@pytest.mark.parametrize("leg", [0, 1], ids=["L", "R"])
def test_leg_ik_round_trips_fk(robot, leg):
    rng = np.random.default_rng(SEED + 10 + leg)
    nominal = robot.nominal_q()
    err = 0.0
    for _ in range(40):
        qj = _sample_ik_joints(robot, rng, leg, max_sagittal=0.25)
        q_all = nominal.copy()
        q_all[5 * leg : 5 * leg + 5] = qj
        p, yaw, pitch = _foot_pose_in_trunk(robot, q_all, leg)
        err = max(err, np.abs(robot.leg_ik(leg, p, yaw, pitch) - qj).max())
    print(f"\n[ik] leg {leg}: max |q_ik - q| = {err:.2e}")
    assert err < 1e-9


# Poses produced by FK from joints inside the limits (foot ahead of the hip, toe up / down, some
# hip roll) on which an earlier fixed-point IK returned joints that missed the pose silently.
_IK_SILENT_MISS = [
    (1, [0.013, 0.086, -0.868, -0.717, 1.239]),
    (0, [-0.2262, -0.247, -0.2396, -1.4213, 0.9811]),
]


@pytest.mark.parametrize(("leg", "qj"), _IK_SILENT_MISS, ids=["R-slow", "L-oscillating"])
def test_leg_ik_never_returns_a_pose_it_did_not_reach(robot, leg, qj):
    qj = np.asarray(qj)
    q_all = robot.nominal_q()
    q_all[5 * leg : 5 * leg + 5] = qj
    assert np.all(qj >= robot.q_min[5 * leg : 5 * leg + 5])
    assert np.all(qj <= robot.q_max[5 * leg : 5 * leg + 5])
    p, yaw, pitch = _foot_pose_in_trunk(robot, q_all, leg)
    try:
        sol = robot.leg_ik(leg, p, yaw, pitch)
    except IKError:
        return  # an honest refusal would satisfy the contract
    q_sol = q_all.copy()
    q_sol[5 * leg : 5 * leg + 5] = sol
    p2, yaw2, pitch2 = _foot_pose_in_trunk(robot, q_sol, leg)
    miss = max(np.abs(p2 - p).max(), abs(yaw2 - yaw), abs(pitch2 - pitch))
    assert miss < 1e-9, f"leg_ik solution misses the target pose by {miss:.2e}"


@pytest.mark.parametrize("leg", [0, 1], ids=["L", "R"])
def test_leg_ik_reaches_or_refuses_everywhere(robot, leg):
    """Over the whole joint box: leg_ik either raises IKError or reproduces the foot pose."""
    rng = np.random.default_rng(SEED + 30 + leg)
    lo, hi = robot.q_min[5 * leg : 5 * leg + 5], robot.q_max[5 * leg : 5 * leg + 5]
    worst, solved = 0.0, 0
    for _ in range(200):
        q_all = robot.nominal_q()
        q_all[5 * leg : 5 * leg + 5] = rng.uniform(lo, hi)
        p, yaw, pitch = _foot_pose_in_trunk(robot, q_all, leg)
        try:
            sol = robot.leg_ik(leg, p, yaw, pitch, check_limits=False)
        except IKError:
            continue
        solved += 1
        q_sol = q_all.copy()
        q_sol[5 * leg : 5 * leg + 5] = sol
        p2, yaw2, pitch2 = _foot_pose_in_trunk(robot, q_sol, leg)
        worst = max(worst, np.abs(p2 - p).max(), abs(yaw2 - yaw), abs(pitch2 - pitch))
    assert solved > 150
    assert worst < 1e-9


def test_whole_ik_nominal_stance(robot):
    rng = np.random.default_rng(SEED + 20)
    p_trunk = np.array([0.3, -0.2, 0.55])
    for rpy in (np.zeros(3), np.array([0.05, -0.08, rng.uniform(-np.pi, np.pi)])):
        q = robot.standing_configuration(p_trunk)
        q[3:7] = pin.Quaternion(pin.rpy.rpyToMatrix(*rpy)).coeffs()
        robot.update(q)
        feet = robot.foot_positions()
        q_ik = robot.whole_ik(p_trunk, rpy, feet)
        assert np.abs(q_ik[7:] - robot.nominal_q()).max() < 1e-9
        assert np.abs(q_ik[:3] - p_trunk).max() == 0.0
        assert np.abs(_trunk_R(q_ik) - _trunk_R(q)).max() < 1e-12
        robot.update(q_ik)
        assert np.abs(robot.foot_positions() - feet).max() < 1e-12


@pytest.mark.parametrize("leg", [0, 1], ids=["L", "R"])
def test_ik_out_of_reach_names_leg(robot, leg):
    robot.update(robot.standing_configuration())
    p = robot.foot_positions()[leg] + [0.0, 0.0, -0.3]
    with pytest.raises(IKError, match=rf"^leg {'LR'[leg]}: foot out of reach"):
        robot.leg_ik(leg, p)


@pytest.mark.parametrize(
    ("leg", "offset", "foot_yaw", "joint"),
    [
        (0, [0.0, 0.0, 0.0], 0.7, "L_hip_yaw"),
        (1, [0.0, 0.0, 0.0], -0.7, "R_hip_yaw"),
        (0, [0.0, 0.15, 0.0], 0.0, "L_hip_roll"),
        (1, [0.0, -0.15, 0.0], 0.0, "R_hip_roll"),
        (0, [0.0, 0.0, -0.127], 0.0, "L_knee"),  # nearly straight: knee above -0.26
    ],
)
def test_ik_joint_limit_names_joint(robot, leg, offset, foot_yaw, joint):
    robot.update(robot.standing_configuration())
    p = robot.foot_positions()[leg] + offset
    with pytest.raises(IKError, match=rf"^leg {'LR'[leg]}: joint {joint} = "):
        robot.leg_ik(leg, p, foot_yaw)
    q = robot.leg_ik(leg, p, foot_yaw, check_limits=False)  # reachable, only the limit is violated
    j = JOINT_NAMES.index(joint) - 5 * leg
    assert not robot.q_min[5 * leg + j] <= q[j] <= robot.q_max[5 * leg + j]


# ------------------------------------------------------------------ robot facts
def test_masses(robot):
    assert robot.mass_kg == pytest.approx(11.0, abs=0.01)
    assert robot.trunk_mass_kg == pytest.approx(5.8, abs=1e-12)
    assert np.allclose(robot.trunk_inertia, np.diag([0.04435, 0.05315, 0.02139]), atol=1e-12)


def test_torque_limits_from_actuators(robot):
    expected = np.array([33.5, 33.5, 50.0, 50.0, 33.5] * 2)
    assert np.array_equal(robot.tau_max, expected)
    m = robot.mj_model
    assert np.array_equal(m.actuator_forcerange[:, 1], expected)
    assert np.array_equal(m.actuator_forcerange[:, 0], -expected)
    assert np.array_equal(m.actuator_ctrlrange, m.actuator_forcerange)


def test_joint_limits_match_robot_md(robot):
    lo = np.array([-0.52, -0.31, -2.09, -2.79, -1.31] * 2)
    hi = np.array([0.52, 0.31, 2.09, -0.26, 1.31] * 2)
    assert np.allclose(robot.q_min, lo, atol=1e-12)
    assert np.allclose(robot.q_max, hi, atol=1e-12)
    m = robot.mj_model
    rng_mj = np.array([m.joint(name).range for name in JOINT_NAMES])
    assert np.allclose(rng_mj, np.c_[lo, hi], atol=1e-12)


def test_nominal_com_height(robot):
    h = robot.nominal_com_height_m()
    assert h == pytest.approx(0.548, abs=1e-3)
    # Independently from MuJoCo: trunk CoM above both soles, soles level, at the nominal joints.
    qpos, _ = pin_to_mj(robot.standing_configuration(), np.zeros(16))
    d = _forward(robot, qpos, np.zeros(16))
    z_trunk = d.xipos[robot.mj_model.body(TRUNK_BODY).id][2]
    soles = np.array([d.site(s).xpos[2] for s in FOOT_SITES])
    assert np.allclose(z_trunk - soles, h, atol=1e-12)


def test_contact_jacobian_rows(robot, states):
    rng = np.random.default_rng(SEED + 30)
    for qpos, qvel in states[:5]:
        q, _ = mj_to_pin(qpos, qvel)
        yaw = rng.uniform(-np.pi, np.pi)
        robot.update(q)
        Jc = robot.contact_jacobians(yaw)
        assert Jc.shape == (2, 5, 16)
        d = _forward(robot, qpos, qvel)
        T = _T(_trunk_R(q))
        Lw = rot_z(yaw) @ L_SELECT
        for leg, site in enumerate(FOOT_SITES):
            J_mj = _mj_site_jac(robot, d, site) @ T
            assert np.abs(Jc[leg, :3] - J_mj[:3]).max() < 1e-12
            assert np.abs(Jc[leg, 3:] - Lw.T @ J_mj[3:]).max() < 1e-12
            # Moments about the yaw frame's y and z axes: rows are those axes dotted with omega.
            axes = np.array([[-np.sin(yaw), np.cos(yaw), 0.0], [0.0, 0.0, 1.0]])
            assert np.abs(Jc[leg, 3:] - axes @ J_mj[3:]).max() < 1e-12


def test_foot_drift_is_the_derivative_of_the_foot_velocity(robot, states):
    """Jdot v against central differences of J(q) v along q(t) = q (+) v t at constant v."""
    h = 1e-6
    for qpos, qvel in states[:8]:
        q, v = mj_to_pin(qpos, qvel)
        robot.update(q, v)
        drift = robot.foot_drift_accelerations().copy()

        velocities = []
        for step in (h, -h):
            robot.update(pin.integrate(robot.pin_model, q, v * step), v)
            velocities.append(np.einsum("fij,j->fi", robot.foot_jacobians(), v))
        fd = (velocities[0] - velocities[1]) / (2 * h)
        np.testing.assert_allclose(drift, fd, atol=1e-5 * (1.0 + np.abs(fd).max()))


def test_foot_poses_follow_every_update(robot):
    """The feet's positions and rotations are read once per update (one placement read for both):
    each update gives the new configuration's, as Pinocchio's frames have them, in new arrays."""
    q = robot.standing_configuration()
    for k in range(3):
        q = q.copy()
        q[7 + k] += 0.1
        robot.update(q)
        p, R = robot.foot_positions(), robot.foot_rotations()
        for n, f in enumerate(robot.foot_frame_ids):
            assert p[n].tobytes() == robot.pin_data.oMf[f].translation.tobytes()
            assert R[n].tobytes() == robot.pin_data.oMf[f].rotation.tobytes()
        p[:] = 0.0  # a caller's array: the model's next answer is unchanged
        assert robot.foot_positions().tobytes() != p.tobytes()


def test_mjcf_reads_agree_with_mujoco(robot, tmp_path):
    """The torque limits and the foot sites read from the MJCF file itself (so that planning does
    not import MuJoCo) are MuJoCo's compiled values, bit for bit; a file the reader cannot take
    as written is refused, not misread."""
    m = robot.mj_model
    joints, tau_max = mjcf_motors(robot.xml_path)
    assert joints == tuple(m.joint(int(m.actuator_trnid[a, 0])).name for a in range(m.nu))
    assert tau_max.tobytes() == np.array(m.actuator_forcerange[:, 1]).tobytes()
    assert robot.tau_max.tobytes() == tau_max.tobytes()
    names = FOOT_SITES + TOE_SITES + HEEL_SITES
    for name, pos in mjcf_site_positions(robot.xml_path, names).items():
        assert pos.tobytes() == np.array(m.site(name).pos).tobytes(), name
    text = robot.xml_path.read_text()
    no_range = tmp_path / "no_range.xml"
    no_range.write_text(text.replace('forcerange="-50 50" ', "", 1))
    with pytest.raises(ValueError, match="forcerange"):
        mjcf_motors(no_range)
    with pytest.raises(ValueError, match="no site"):
        mjcf_site_positions(robot.xml_path, ("no_such_site",))


def test_a_file_the_plain_reader_refuses_is_read_by_mujoco(robot, tmp_path):
    """Torque limits and foot sites given through default classes (which the plain MJCF reader
    does not resolve) still come out as MuJoCo compiles them."""
    text = robot.xml_path.read_text()
    motor_class = '<default class="yaw_motor"><motor forcerange="-33.5 33.5"/></default>'
    text = text.replace("<default>", "<default>\n    " + motor_class, 1)
    text = text.replace('joint="L_hip_yaw" ctrlrange="-33.5 33.5" forcerange="-33.5 33.5"',
                        'joint="L_hip_yaw" class="yaw_motor" ctrlrange="-33.5 33.5"', 1)
    site_class = '<default class="toe"><site pos="0.08 0 -0.04"/></default>'
    text = text.replace("<default>", "<default>\n    " + site_class, 1)
    text = text.replace('<site name="L_toe" pos="0.08 0 -0.04"', '<site name="L_toe" class="toe"', 1)
    path = tmp_path / "classes.xml"
    path.write_text(text)
    with pytest.raises(ValueError):
        mjcf_motors(path)
    with pytest.raises(ValueError):
        mjcf_site_positions(path, TOE_SITES)
    joints, tau_max = motor_limits(path)
    assert joints == JOINT_NAMES and tau_max.tobytes() == robot.tau_max.tobytes()
    assert site_positions(path, TOE_SITES)["L_toe"].tolist() == [0.08, 0.0, -0.04]
    assert RobotModel(path).tau_max.tobytes() == robot.tau_max.tobytes()


def test_planning_does_not_import_mujoco():
    """A robot model and the planner's NLP module load without MuJoCo (its import was a tenth of a
    cold ``afmpc plan``); the simulator's first use of ``mj_model`` loads it."""
    code = (
        "import sys; from afmpc.model import RobotModel; import afmpc.trajopt; from afmpc.contact import "
        "ContactLimits; r = RobotModel(); ContactLimits(); print('mujoco' in sys.modules); "
        "r.mj_model; print('mujoco' in sys.modules)"
    )
    src = Path(__file__).resolve().parents[1] / "src"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(src), os.environ.get("PYTHONPATH", "")]))
    out = subprocess.run([sys.executable, "-c", code], env=env, check=True, capture_output=True, text=True)
    assert out.stdout.split() == ["False", "True"]
