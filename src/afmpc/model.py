"""The biped: one MJCF file, seen by MuJoCo (simulation) and Pinocchio (M, C, g, frames, Jacobians).

Conventions used throughout afmpc:

* Leg order L (index 0, +y) then R (index 1); per leg the joints are hip_yaw (z), hip_roll (x),
  thigh (y), knee (y), ankle (y). ``q`` (10,) is in that order.
* The floating base is the trunk, whose body origin is the trunk CoM; ``p_c`` is that point.
* Pinocchio configuration ``q_pin`` (17,) = [p (3), quat xyzw (4), q (10)], velocity ``v_pin`` (16,) =
  [v_lin body frame, omega body frame, qdot]. MuJoCo's ``qpos`` stores the quaternion as wxyz and
  ``qvel`` = [v_lin world frame, omega body frame, qdot]. :func:`mj_to_pin` converts.
* A foot is a line contact along its own x axis, from ``heel`` (-0.04 m) to ``toe`` (+0.08 m) about the
  ``foot_center`` site under the ankle. Its 5-D input is u_n = [F (3, world), M_y, M_z] where the two
  moments act about the axes of the yaw frame (the paper's L = [0,0; 1,0; 0,1]).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from afmpc.errors import IKError
from afmpc.mjcf import compiled_model, motor_limits

if TYPE_CHECKING:
    import mujoco

LEGS = ("L", "R")
LEG_JOINTS = ("hip_yaw", "hip_roll", "thigh", "knee", "ankle")
JOINT_NAMES = tuple(f"{leg}_{j}" for leg in LEGS for j in LEG_JOINTS)
FOOT_SITES = tuple(f"{leg}_foot_center" for leg in LEGS)
TOE_SITES = tuple(f"{leg}_toe" for leg in LEGS)
HEEL_SITES = tuple(f"{leg}_heel" for leg in LEGS)
HIP_SITES = tuple(f"{leg}_hip" for leg in LEGS)
FOOT_GEOMS = tuple(f"{leg}_foot" for leg in LEGS)
TRUNK_BODY = "trunk"
ROOT_JOINT = "root"
N_JOINTS = 10
N_LEG = 5
_IK_YAW_BRACKET_RAD = 1.0
_IK_YAW_SAMPLES = 41
#: Below the diagonal of a (nv, nv) matrix, as a mask: np.copyto(M, M.T, where=_LOWER) mirrors the
#: upper triangle in 1.3 us, indexing with np.tril_indices in 3.0 us (the same values).
_LOWER = np.tril(np.ones((16, 16), dtype=bool), -1)

#: Nominal standing joint angles of one leg [rad] (robot.md: thigh 45 deg, knee -90 deg, ankle 45 deg).
NOMINAL_LEG_Q = np.array([0.0, 0.0, np.pi / 4, -np.pi / 2, np.pi / 4])

#: The paper's selection matrix L: the two foot moments act about y (pitch) and z (yaw).
L_SELECT = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])


def robot_xml_path() -> Path:
    """Path of the robot's MJCF file inside the installed package."""
    return Path(str(resources.files("afmpc") / "assets" / "biped.xml"))


def rot_z(yaw: float) -> np.ndarray:
    """Rotation matrix about z by ``yaw`` [rad] (Pinocchio's; five times faster than building it)."""
    return pin.utils.rotate("z", float(yaw))


def yaw_of(R: np.ndarray) -> float:
    """Heading [rad] of a rotation matrix: the angle of its x axis about the world z axis (the yaw
    of :func:`rpy_from_matrix`, without the other two angles)."""
    return float(np.arctan2(R[1, 0], R[0, 0]))


def apparent_mass(J: np.ndarray, M_inv: np.ndarray) -> np.ndarray:
    """1 / diag(J M^-1 J^T) (k,) [kg]: the mass a force along each of the k rows of the Jacobian J
    (k, nv) meets, the robot otherwise free (row i's acceleration per newton along row i is
    (J M^-1 J^T)_ii). For the sole's linear rows, what eq. 16's PD drives along x, y and z."""
    return 1.0 / np.einsum("ij,jk,ik->i", J, M_inv, J)


def foot_pitch(rotations: np.ndarray) -> np.ndarray:
    """Pitch (2,) [rad] of each foot's x axis from its world rotation (2, 3, 3): positive = toe down."""
    ax = rotations[:, :, 0]
    return np.arctan2(-ax[:, 2], np.hypot(ax[:, 0], ax[:, 1]))


def rpy_from_matrix(R: np.ndarray) -> np.ndarray:
    """ZYX Euler angles (roll, pitch, yaw) [rad] of a rotation matrix: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    return pin.rpy.matrixToRpy(R)


def mj_to_pin(qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo (qpos (17,), qvel (16,)) of the robot -> Pinocchio (q (17,), v (16,))."""
    q = qpos[_MJ_TO_PIN_Q]  # a copy: (x, y, z, qw, qx, qy, qz, joints) -> (x, y, z, qx, qy, qz, qw, ...)
    w, x, y, z = qpos[3:7].tolist()  # Python floats: four numpy scalar reads cost more
    R = pin.Quaternion(w, x, y, z).toRotationMatrix()
    v = np.empty(16)
    v[0:3] = R.T @ qvel[0:3]
    v[3:] = qvel[3:]
    return q, v


#: qpos indices in Pinocchio's order (MuJoCo's quaternion is (w, x, y, z), Pinocchio's (x, y, z, w)).
_MJ_TO_PIN_Q = np.r_[0:3, 4:7, 3, 7:17]


def pin_to_mj(q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pinocchio (q, v) -> MuJoCo (qpos, qvel); the inverse of :func:`mj_to_pin`."""
    qpos = np.empty(17)
    qpos[0:3] = q[0:3]
    qpos[3] = q[6]
    qpos[4:7] = q[3:6]
    qpos[7:] = q[7:]
    R = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()
    qvel = np.empty(16)
    qvel[0:3] = R @ v[0:3]
    qvel[3:] = v[3:]
    return qpos, qvel


def _nearest_root(f, x0: float, half_width: float) -> float | None:
    """Root of a scalar function nearest to x0 within x0 +- half_width (sampled, then Brent)."""
    if f(x0) == 0.0:
        return x0
    xs = x0 + np.linspace(-half_width, half_width, _IK_YAW_SAMPLES)
    fs = np.array([f(x) for x in xs])
    brackets = [i for i in range(len(xs) - 1) if fs[i] == 0.0 or fs[i] * fs[i + 1] < 0.0]
    if not brackets:
        return None
    i = min(brackets, key=lambda i: abs(0.5 * (xs[i] + xs[i + 1]) - x0))
    if fs[i] == 0.0:
        return float(xs[i])
    # imported here: scipy.optimize costs 0.3-0.6 s to import, and a cold 'afmpc plan' (which
    # imports this module for the robot's kinematics) never solves IK
    from scipy.optimize import brentq

    return float(brentq(f, xs[i], xs[i + 1], xtol=1e-15, rtol=1e-15, maxiter=200))


@dataclass(frozen=True)
class LegChain:
    """Fixed geometry of one leg, read from the model (all joint frames are unrotated here).

    Offsets [m] are each joint's origin in its parent joint frame; ``sole`` is the foot_center site in
    the ankle frame. Axes are the joint axes in their own frames.
    """

    hip_yaw: np.ndarray
    hip_roll: np.ndarray
    thigh: np.ndarray
    knee: np.ndarray
    ankle: np.ndarray
    sole: np.ndarray

    @property
    def thigh_length_m(self) -> float:
        return float(np.linalg.norm(self.knee))

    @property
    def calf_length_m(self) -> float:
        return float(np.linalg.norm(self.ankle))


class RobotModel:
    """The biped's MuJoCo and Pinocchio models built from the one MJCF file.

    Model math (kinematics, Jacobians, IK) takes Pinocchio configurations and uses an internal
    ``pin.Data``; the class is cheap to copy per process but not thread-safe.
    """

    def __init__(self, xml_path: str | Path | None = None) -> None:
        self.xml_path = Path(xml_path) if xml_path is not None else robot_xml_path()
        self.pin_model = pin.buildModelFromMJCF(str(self.xml_path))
        self.pin_data = self.pin_model.createData()
        pm = self.pin_model
        names = [pm.names[i] for i in range(2, pm.njoints)]
        if tuple(names) != JOINT_NAMES:
            raise ValueError(f"unexpected joint order in {self.xml_path}: {names}")
        self.foot_frame_ids = tuple(pm.getFrameId(s) for s in FOOT_SITES)
        self.hip_frame_ids = tuple(pm.getFrameId(s) for s in HIP_SITES)
        self.trunk_frame_id = pm.getFrameId(TRUNK_BODY)
        self.mass_kg = float(sum(inertia.mass for inertia in pm.inertias))
        self.trunk_mass_kg = float(pm.inertias[1].mass)
        self.trunk_inertia = np.array(pm.inertias[1].inertia)
        self.q_min = np.array(pm.lowerPositionLimit[7:])
        self.q_max = np.array(pm.upperPositionLimit[7:])
        act_joint, self.tau_max = motor_limits(self.xml_path)
        if act_joint != JOINT_NAMES:
            raise ValueError(f"actuators must drive the joints in order {JOINT_NAMES}: {list(act_joint)}")
        self.gravity = np.array(pm.gravity.linear)
        self._q: np.ndarray | None = None  # the configuration of the last update
        self._M_inv: np.ndarray | None = None  # M^-1 of it, computed when first asked for
        self._J_feet: np.ndarray | None = None  # the foot Jacobians of it, likewise
        self._v: np.ndarray | None = None
        self._drift: np.ndarray | None = None  # the feet's Jdot v, computed when first asked for
        self._foot_placements: np.ndarray | None = None  # the feet's (2, 4, 4), likewise

    @cached_property
    def mj_model(self) -> mujoco.MjModel:
        """MuJoCo's model of the file, loaded on first use (planning needs only Pinocchio's)."""
        return compiled_model(self.xml_path)

    # ------------------------------------------------------------------ configurations
    def nominal_q(self) -> np.ndarray:
        """The 10 nominal standing joint angles [rad]."""
        return np.concatenate([NOMINAL_LEG_Q, NOMINAL_LEG_Q])

    def standing_configuration(self, p_trunk: np.ndarray | None = None) -> np.ndarray:
        """Pinocchio q with the trunk level at ``p_trunk`` (default: origin) and nominal joints."""
        q = pin.neutral(self.pin_model)
        if p_trunk is not None:
            q[0:3] = p_trunk
        q[7:] = self.nominal_q()
        return q

    def nominal_com_height_m(self) -> float:
        """Height of the trunk CoM above the soles in the nominal stance."""
        self.update(self.standing_configuration())
        return float(-self.foot_positions()[:, 2].mean())

    # ------------------------------------------------------------------ kinematics and dynamics
    def update(self, q: np.ndarray, v: np.ndarray | None = None) -> None:
        """Kinematics and dynamics terms of the Pinocchio state (q (17,), v (16,); None: at rest) in
        one pass; every query below reads them, so a control tick updates the model once and the
        MPC, WBC and swing legs all see the same state.

        One pass costs about 11 us (computeAllTerms and frame placements on this robot), so a caller
        that needs only one frame of a configuration calls it too; M^-1 (6 us more) is computed
        only when :meth:`mass_matrix_inverse` is first asked for it (the WBC).
        """
        pm, pd = self.pin_model, self.pin_data
        v = np.zeros(pm.nv) if v is None else np.asarray(v, float)
        pin.computeAllTerms(pm, pd, q, v)  # M, nle, joint Jacobians, CoM and its velocity
        pin.updateFramePlacements(pm, pd)
        M = pd.M
        np.copyto(M, M.T, where=_LOWER)  # crba fills the upper triangle only
        self._q = np.array(q, float)
        self._v = v
        self._M_inv = None
        self._drift = None
        self._J_feet = None
        self._foot_placements = None

    def _data(self) -> pin.Data:
        if self._q is None:
            raise RuntimeError("RobotModel.update(q, v) must be called before its queries")
        return self.pin_data

    def _feet(self) -> np.ndarray:
        """The feet's world placements (2, 4, 4), read from Pinocchio once per update: a tick asks
        for their positions and rotations, and each read of a frame costs a Python SE3 object."""
        if self._foot_placements is None:
            pd = self._data()
            self._foot_placements = np.array([pd.oMf[f].homogeneous for f in self.foot_frame_ids])
        return self._foot_placements

    def foot_positions(self) -> np.ndarray:
        """World positions (2, 3) [m] of the two foot_center sites (a new array)."""
        return self._feet()[:, :3, 3].copy()

    def foot_rotations(self) -> np.ndarray:
        """World rotation matrices (2, 3, 3) of the two feet (a new array)."""
        return self._feet()[:, :3, :3].copy()

    def hip_positions(self) -> np.ndarray:
        """World positions (2, 3) [m] of the two thigh-joint (hip) sites."""
        pd = self._data()
        return np.array([pd.oMf[f].translation for f in self.hip_frame_ids])

    def trunk_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Trunk rotation (3, 3) and CoM position (3,) [m] (the floating base's placement)."""
        placement = self._data().oMi[1]
        return placement.rotation, placement.translation

    def foot_jacobians(self) -> np.ndarray:
        """Jacobians (2, 6, 16) of the foot sites, [linear; angular] in the world-aligned frame.

        They map Pinocchio's v to the foot's world-frame linear and angular velocity. Computed once
        per update (the controller's swing legs and the WBC's contact rows both read them): the
        array is shared, read-only, and valid until the next update.
        """
        if self._J_feet is None:
            pm, pd = self.pin_model, self._data()
            frame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
            J = np.array([pin.getFrameJacobian(pm, pd, f, frame) for f in self.foot_frame_ids])
            J.flags.writeable = False
            self._J_feet = J
        return self._J_feet

    def contact_jacobians(self, yaw: float, J: np.ndarray | None = None) -> np.ndarray:
        """Jacobians (2, 5, 16) mapping v to the rates dual to the 5-D foot input u_n.

        Rows: foot linear velocity (3, world) and the angular velocity about the yaw frame's y and z
        axes, so that the generalized force of a foot input is ``J_c[n].T @ u_n``. ``J``: the
        :meth:`foot_jacobians` when the caller has them already.
        """
        J = self.foot_jacobians() if J is None else J
        c, s = np.cos(yaw), np.sin(yaw)
        out = np.empty((2, 5, J.shape[2]))
        out[:, :3] = J[:, :3]
        # (Rz(yaw) L)^T J_angular: the yaw frame's y axis (-s, c, 0) and the z axis
        out[:, 3] = -s * J[:, 3] + c * J[:, 4]
        out[:, 4] = J[:, 5]
        return out

    def com_position(self) -> np.ndarray:
        """Whole-body centre of mass [m] (world)."""
        return np.array(self._data().com[0])

    def com_velocity(self) -> np.ndarray:
        """Whole-body centre-of-mass velocity [m/s] (world)."""
        return np.array(self._data().vcom[0])

    def foot_drift_accelerations(self) -> np.ndarray:
        """The feet's accelerations at zero generalized acceleration, Jdot v (2, 6) [linear; angular]
        in the world-aligned frame (as :meth:`foot_jacobians`): a foot's acceleration is
        J qdd + Jdot v. For a swing leg whose thigh turns at 40 rad/s the drift is of the order of
        the planned acceleration itself (omega^2 r ~ 300 m/s^2)."""
        if self._drift is None:
            pm, pd = self.pin_model, self._data()
            pin.forwardKinematics(pm, pd, self._q, self._v, np.zeros(pm.nv))
            frame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
            self._drift = np.array(
                [pin.getFrameClassicalAcceleration(pm, pd, f, frame).vector for f in self.foot_frame_ids]
            )
        return self._drift

    def mass_matrix(self) -> np.ndarray:
        """Joint-space mass matrix M(q) (16, 16) in Pinocchio's velocity convention (a view of the
        model's data: copy it to keep it past the next update)."""
        return self._data().M

    def mass_matrix_inverse(self) -> np.ndarray:
        """M(q)^-1 (16, 16) (a view, as :meth:`mass_matrix`), computed once per update."""
        if self._M_inv is None:
            M_inv = pin.computeMinverse(self.pin_model, self._data(), self._q)
            np.copyto(M_inv, M_inv.T, where=_LOWER)  # Pinocchio fills the upper triangle only
            self._M_inv = M_inv
        return self._M_inv

    def nonlinear_effects(self) -> np.ndarray:
        """C(q, v) v + g(q) (16,)."""
        return np.array(self._data().nle)

    # ------------------------------------------------------------------ leg geometry and IK
    @cached_property
    def leg_chains(self) -> tuple[LegChain, LegChain]:
        """Fixed offsets of both legs, read from the Pinocchio model (so from the MJCF)."""
        pm = self.pin_model
        chains = []
        for leg_index, leg in enumerate(LEGS):
            ids = [pm.getJointId(f"{leg}_{j}") for j in LEG_JOINTS]
            offsets = []
            for jid in ids:
                placement = pm.jointPlacements[jid]
                if not np.allclose(placement.rotation, np.eye(3)):
                    raise ValueError(f"joint {pm.names[jid]} has a rotated frame; IK assumes none")
                offsets.append(np.array(placement.translation))
            sole = pm.frames[self.foot_frame_ids[leg_index]].placement
            chains.append(LegChain(*offsets, sole=np.array(sole.translation)))
        return chains[0], chains[1]

    def leg_ik(
        self,
        leg: int,
        p_foot_trunk: np.ndarray,
        foot_yaw: float = 0.0,
        foot_pitch: float = 0.0,
        check_limits: bool = True,
    ) -> np.ndarray:
        """Joint angles (5,) [rad] that put the sole of leg ``leg`` at a pose given in the trunk frame.

        Args:
            leg: 0 (left) or 1 (right).
            p_foot_trunk: foot_center position (3,) [m] in the trunk frame.
            foot_yaw: heading of the foot's x axis in the trunk frame [rad].
            foot_pitch: pitch of the foot's x axis in the trunk frame [rad], positive = toe down.
            check_limits: raise :class:`IKError` when a joint leaves its range.

        The leg has 5 joints, so the foot's roll is not a free target; it follows from the hip roll.
        Raises :class:`IKError` naming the leg and the reason when the pose is out of reach.
        """
        c = self.leg_chains[leg]
        name = LEGS[leg]
        # Target direction of the foot's x axis in the trunk frame. It equals
        # Rz(q1) Rx(q2) Ry(s) e_x with s = q3 + q4 + q5, and the hip roll q2 follows from the position
        # once q1 is known, so the whole problem reduces to one equation in the hip yaw q1:
        #   -sin(q1) d_x + cos(q1) d_y = sin(q2(q1)) sin(s(q1))   (the foot axis in the yaw frame),
        # solved by bracketing around the flat-foot answer atan2(d_y, d_x).
        d = np.array(
            [
                np.cos(foot_pitch) * np.cos(foot_yaw),
                np.cos(foot_pitch) * np.sin(foot_yaw),
                -np.sin(foot_pitch),
            ]
        )
        p_target = np.asarray(p_foot_trunk, float)

        def roll_and_pitch(q1: float) -> tuple[float, float]:
            q2 = self._hip_roll(c, name, q1, p_target)
            return q2, float(np.arcsin(np.clip(-d[2] / np.cos(q2), -1.0, 1.0)))

        def residual(q1: float) -> float:
            q2, s = roll_and_pitch(q1)
            return -np.sin(q1) * d[0] + np.cos(q1) * d[1] - np.sin(q2) * np.sin(s)

        q1 = _nearest_root(residual, float(np.arctan2(d[1], d[0])), _IK_YAW_BRACKET_RAD)
        if q1 is None:
            raise IKError(f"leg {name}: no hip yaw gives the requested foot heading")
        q2, s = roll_and_pitch(q1)
        cr, sr = np.cos(q2), np.sin(q2)
        Rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
        r = rot_z(q1).T @ (p_target - c.hip_yaw) - c.hip_roll
        p = Rx.T @ r - c.thigh  # sole in the thigh-joint frame; p[1] = 0
        # Remove the sole offset (rotated by the total sagittal angle s) to get the ankle.
        Ry = np.array([[np.cos(s), 0.0, np.sin(s)], [0.0, 1.0, 0.0], [-np.sin(s), 0.0, np.cos(s)]])
        a = p - Ry @ c.sole
        l1, l2 = c.thigh_length_m, c.calf_length_m
        d2 = a[0] ** 2 + a[2] ** 2
        cos_knee = (d2 - l1**2 - l2**2) / (2.0 * l1 * l2)
        if cos_knee > 1.0:
            raise IKError(
                f"leg {name}: foot out of reach ({np.sqrt(d2):.3f} m from the hip, "
                f"longest {l1 + l2:.3f} m)"
            )
        if cos_knee < -1.0:
            raise IKError(f"leg {name}: foot too close to the hip ({np.sqrt(d2):.3f} m)")
        q4 = -np.arccos(cos_knee)  # knee bends backwards (negative range)
        q3 = np.arctan2(-a[0], -a[2]) - np.arctan2(l2 * np.sin(q4), l1 + l2 * np.cos(q4))
        q5 = s - q3 - q4
        q = np.array([q1, q2, q3, q4, q5])
        if check_limits:
            lo, hi = self.q_min[5 * leg : 5 * leg + 5], self.q_max[5 * leg : 5 * leg + 5]
            bad = np.flatnonzero((q < lo - 1e-9) | (q > hi + 1e-9))
            if bad.size:
                j = int(bad[0])
                raise IKError(
                    f"leg {name}: joint {name}_{LEG_JOINTS[j]} = {q[j]:.3f} rad outside "
                    f"[{lo[j]:.2f}, {hi[j]:.2f}]"
                )
        return q

    @staticmethod
    def _hip_roll(c: LegChain, name: str, q1: float, p_target: np.ndarray) -> float:
        """Hip roll that puts the sole in the sagittal plane of the thigh, for a given hip yaw."""
        r = rot_z(q1).T @ (p_target - c.hip_yaw) - c.hip_roll
        radius = np.hypot(r[1], r[2])
        if radius < abs(c.thigh[1]) + 1e-9:
            raise IKError(f"leg {name}: foot too close to the hip-roll axis")
        phi = np.arctan2(r[2], r[1])
        candidates = [phi + sgn * np.arccos(c.thigh[1] / radius) for sgn in (1.0, -1.0)]
        return float(min((np.arctan2(np.sin(a), np.cos(a)) for a in candidates), key=abs))

    def whole_ik(
        self,
        p_trunk: np.ndarray,
        rpy_trunk: np.ndarray,
        p_feet: np.ndarray,
        foot_yaw: tuple[float, float] = (0.0, 0.0),
        foot_pitch: tuple[float, float] = (0.0, 0.0),
    ) -> np.ndarray:
        """Pinocchio q (17,) for a trunk pose and world foot positions (2, 3) [m]."""
        R = pin.rpy.rpyToMatrix(*rpy_trunk)
        q = pin.neutral(self.pin_model)
        q[0:3] = p_trunk
        q[3:7] = pin.Quaternion(R).coeffs()
        for leg in range(2):
            p_local = R.T @ (np.asarray(p_feet[leg]) - np.asarray(p_trunk))
            q[7 + 5 * leg : 12 + 5 * leg] = self.leg_ik(
                leg, p_local, foot_yaw[leg], foot_pitch[leg]
            )
        return q
