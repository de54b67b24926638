"""The symbolic robot model of the NLP (CasADi SX): rotations, the discrete eq. 1-3, leg kinematics
and the contact rows.

Each function is the symbolic twin of a numeric one, and tests check them against it: the rotations
against Pinocchio (``pinocchio.rpy``; CasADi has no rotation helpers for SX, so the three elementary
rotations are written here), :func:`discrete_step` against
:func:`afmpc.dynamics.discrete_step_matrices`, :class:`LegKinematics` against Pinocchio's
kinematics and Jacobians, :func:`contact_rows` against :meth:`afmpc.contact.ContactLimits.rows`.
"""

from __future__ import annotations

from functools import cached_property

import casadi as ca
import numpy as np

from afmpc.contact import ContactLimits
from afmpc.dynamics import NU, NX, OMEGA, P_C, THETA, V_C, SrbParams, force_index, moment_index
from afmpc.model import L_SELECT, LEG_JOINTS, LEGS, N_LEG, RobotModel

_AXES = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2}


def rot_sx(axis: int, angle: ca.SX) -> ca.SX:
    """Elementary rotation (3, 3) about x (0), y (1) or z (2) by ``angle`` [rad]."""
    c, s = ca.cos(angle), ca.sin(angle)
    if axis == 0:
        return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))
    if axis == 1:
        return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


def euler_zyx_sx(rpy: ca.SX) -> ca.SX:
    """R = Rz(yaw) Ry(pitch) Rx(roll), as ``pinocchio.rpy.rpyToMatrix``."""
    return rot_sx(2, rpy[2]) @ rot_sx(1, rpy[1]) @ rot_sx(0, rpy[0])


def discrete_step(
    x: ca.SX,
    u: ca.SX,
    p_feet: ca.SX,
    dt: ca.SX,
    params: SrbParams,
    com_offset: ca.SX | None = None,
) -> ca.SX:
    """x[k+1] (12,) of the ZOH-discretized eq. 1-3: symbolic twin of ``discrete_step_matrices``.

    ``p_feet`` is (6,) = [p_L; p_R]. The linear model's yaw, lever arms p_foot - p_c and (if given)
    ``com_offset`` (3,) [m], the whole CoM relative to p_c, are frozen at the interval's start knot;
    for that model the step is exact: the block matrix [A B; 0 0] dt of the augmented model is
    nilpotent of order 3 (u -> omega -> Theta, g/u -> pdot_c -> p_c), so the exponential is
    I + Z + Z^2/2 and the step reads, with alpha = I_G^-1 tau and a = sum F / m + g:
    Theta+ = Theta + Rz^T (omega dt + alpha dt^2/2), p+ = p + pdot dt + a dt^2/2,
    omega+ = omega + alpha dt, pdot+ = pdot + a dt. Over the interval p_c moves (about pdot dt =
    3-7 cm at walking speed), so the continuous eq. 1-3 with the moving lever arm differ from it
    (see ``tests/test_trajopt_continuous.py`` for the measured size).
    ``com_offset`` adds gravity's moment about p_c, m (r x g), as :func:`afmpc.dynamics.gravity_moment`.
    """
    yaw = x[THETA][2]
    p_c = x[P_C]
    Rz = rot_sx(2, yaw)
    I_inv = Rz @ ca.DM(np.linalg.inv(params.inertia_body)) @ Rz.T
    Lw = Rz @ ca.DM(L_SELECT)
    torque = ca.SX.zeros(3)
    force = ca.SX.zeros(3)
    for n in range(2):
        f = u[force_index(n)]
        force += f
        torque += ca.cross(p_feet[3 * n : 3 * n + 3] - p_c, f) + Lw @ u[moment_index(n)]
    gravity = ca.DM(params.gravity)
    if com_offset is not None:
        torque += ca.cross(com_offset, params.mass_kg * gravity)
    alpha = I_inv @ torque
    acc = force / params.mass_kg + gravity
    omega = x[OMEGA]
    v = x[V_C]
    return ca.vertcat(
        x[THETA] + Rz.T @ (omega * dt + alpha * (dt**2 / 2)),
        p_c + v * dt + acc * (dt**2 / 2),
        omega + alpha * dt,
        v + acc * dt,
    )


def discrete_step_function(params: SrbParams | None = None) -> ca.Function:
    """:func:`discrete_step` as a CasADi Function (x (12), u (10), p_feet (6), dt, com_offset (3))
    -> x_next (12)."""
    params = params if params is not None else SrbParams()
    x, u, p_feet, dt = ca.SX.sym("x", NX), ca.SX.sym("u", NU), ca.SX.sym("p_feet", 6), ca.SX.sym("dt")
    r = ca.SX.sym("com_offset", 3)
    return ca.Function(
        "srb_step", [x, u, p_feet, dt, r], [discrete_step(x, u, p_feet, dt, params, r)],
        ["x", "u", "p_feet", "dt", "com_offset"], ["x_next"],
    )


def contact_rows(limits: ContactLimits, cop: tuple[float, float], u_n: ca.SX) -> ca.SX:
    """``limits.rows(cop) @ u_n`` (9,) for one foot's symbolic 5-D input [F (3), M_y, M_z]: the very
    rows of the MPC and the WBC; their bounds are ``limits.bounds()``."""
    return ca.DM(limits.rows(cop)) @ u_n


class LegKinematics:
    """Symbolic forward kinematics of one leg, built from ``RobotModel`` (never hard-coded).

    :meth:`function` is a CasADi Function (rpy (3), p_c (3), q_leg (5)) -> (p_sole (3), foot x axis
    (3), p_hip (3), J_lin (3x5), J_ang (3x5), com_moment (3)), all in the world frame; J maps q_leg
    rates to the sole's linear and the foot's angular velocity with the trunk held still (the leg
    columns of Pinocchio's LOCAL_WORLD_ALIGNED frame Jacobian); com_moment = sum_i m_i (c_i - p_c)
    over the leg's links (c_i a link's CoM) [kg m], the leg's share of the whole CoM's offset from
    p_c times the robot's mass.
    """

    def __init__(self, model: RobotModel, leg: int) -> None:
        pm = model.pin_model
        chain = model.leg_chains[leg]
        self.leg = leg
        self.offsets = [np.asarray(getattr(chain, j)) for j in LEG_JOINTS]
        self.sole = np.asarray(chain.sole)
        self.axes = []
        #: per joint: the mass [kg] and CoM (3,) [m] in the joint's frame of the bodies it carries
        self.links: list[tuple[float, np.ndarray]] = []
        for j in LEG_JOINTS:
            joint_id = pm.getJointId(f"{LEGS[leg]}_{j}")
            shortname = pm.joints[joint_id].shortname()
            if shortname not in _AXES:
                raise ValueError(f"joint {LEGS[leg]}_{j}: unsupported joint type {shortname}")
            self.axes.append(_AXES[shortname])
            inertia = pm.inertias[joint_id]
            self.links.append((float(inertia.mass), np.array(inertia.lever)))
        hip = pm.frames[model.hip_frame_ids[leg]]
        if pm.names[hip.parentJoint] != f"{LEGS[leg]}_hip_roll":
            raise ValueError(f"hip site of leg {LEGS[leg]} must sit on the hip-roll link")
        self.hip_site = np.array(hip.placement.translation)

    @cached_property
    def function(self) -> ca.Function:
        rpy, p_c, q = ca.SX.sym("rpy", 3), ca.SX.sym("p_c", 3), ca.SX.sym("q", N_LEG)
        R = euler_zyx_sx(rpy)
        p = ca.SX(ca.DM(self.offsets[0]))
        Rj = ca.SX.eye(3)
        axes_world = []
        p_hip = None
        com_moment = ca.SX.zeros(3)
        for i in range(N_LEG):
            if i > 0:
                p = p + Rj @ ca.DM(self.offsets[i])
            Rj = Rj @ rot_sx(self.axes[i], q[i])
            axes_world.append(R @ Rj[:, self.axes[i]])  # the joint axis is fixed in its own frame
            mass, lever = self.links[i]
            com_moment += mass * (R @ (p + Rj @ ca.DM(lever)))
            if i == 1:
                p_hip = p_c + R @ (p + Rj @ ca.DM(self.hip_site))
        p_sole = p_c + R @ (p + Rj @ ca.DM(self.sole))
        foot_axis = R @ Rj[:, 0]
        J_lin = ca.jacobian(p_sole, q)
        J_ang = ca.horzcat(*axes_world)
        return ca.Function(
            f"leg_fk_{LEGS[self.leg]}",
            [rpy, p_c, q],
            [p_sole, foot_axis, p_hip, J_lin, J_ang, com_moment],
            ["rpy", "p_c", "q"],
            ["p_sole", "foot_axis", "p_hip", "J_lin", "J_ang", "com_moment"],
        )
