"""WBC tasks (paper eq. 10-11): each gives its error, Jacobian, commanded acceleration and objective.

A task is a set of rows x_t of the robot's motion with Jacobian J_t (xdot_t = J_t v). Its
acceleration command is the ``a_t`` with which the generalized acceleration should satisfy
J_t qdd = a_t, that is the desired task acceleration minus the bias Jdot_t v (eq. 10). The tasks are
realized in priority order by :func:`afmpc.wbc.problem.prioritized_acceleration`.

``error`` is measured from the task's reference (touchdown pose, swing pose, body target) as
x_t(q) - x_ref, so that ``jacobian`` is its derivative along v (checked by finite differences with
:func:`afmpc.testing.check_jacobian`). For the orientation rows this holds at zero error: the WBC
uses the plain angular-velocity Jacobian (as the paper), which differs from the derivative of the
rotation's logarithm by a factor I + O(|e|).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from afmpc.model import L_SELECT, RobotModel, foot_pitch, rot_z, yaw_of
from afmpc.types import BodyTarget

NV = 16
N_BASE = 6
#: Row of a foot's 5 contact rows (linear x, y, z, angular about the yaw frame's y and z) that is the
#: pitch rate (see :meth:`RobotModel.contact_jacobians`).
ROW_PITCH = 3
N_FOOT_ROWS = 5


@dataclass(slots=True)
class TickState:
    """What the tasks and limits read of one control tick: the Pinocchio state and the robot's
    dynamics terms for it (views of the model's data: valid until its next update).

    Attributes:
        robot: the model, updated for (q, v).
        q, v: Pinocchio configuration (17,) and velocity (16,).
        M, M_inv, h: mass matrix, its inverse and C v + g (eq. 10).
        R, p: trunk rotation and CoM position (the floating base).
        yaw: the trunk's yaw [rad], which orients the feet's moment axes.
        Jc: contact Jacobians (2, 5, 16) of both feet (:meth:`RobotModel.contact_jacobians`).
    """

    robot: RobotModel
    q: np.ndarray
    v: np.ndarray
    M: np.ndarray
    M_inv: np.ndarray
    h: np.ndarray
    R: np.ndarray
    p: np.ndarray
    yaw: float
    Jc: np.ndarray
    _feet_jacobians: dict[tuple[int, ...], np.ndarray] = field(default_factory=dict)

    def feet_jacobian(self, feet: tuple[int, ...]) -> np.ndarray:
        """The stacked contact rows (5 per foot, 16) of ``feet`` (cached: the contact task, its
        command and the limits all read the stance feet's)."""
        J = self._feet_jacobians.get(feet)
        if J is None:
            J = self._feet_jacobians[feet] = self.Jc[list(feet)].reshape(-1, NV)
        return J

    def feet_drift(self, feet: tuple[int, ...]) -> np.ndarray:
        """Jdot v of the contact rows of ``feet`` (5 per foot): the linear drift and the angular
        drift about the yaw frame's y and z axes (:meth:`RobotModel.foot_drift_accelerations`)."""
        drift = self.robot.foot_drift_accelerations()
        c, sn = np.cos(self.yaw), np.sin(self.yaw)
        return np.concatenate(
            [np.r_[drift[f, :3], -sn * drift[f, 3] + c * drift[f, 4], drift[f, 5]] for f in feet]
        )

    @classmethod
    def of(cls, robot: RobotModel, q: np.ndarray, v: np.ndarray) -> TickState:
        """The state of a model already updated for (q, v) (:meth:`RobotModel.update`)."""
        R, p = robot.trunk_pose()
        yaw = yaw_of(R)
        return cls(
            robot=robot,
            q=q,
            v=v,
            M=robot.mass_matrix(),
            M_inv=robot.mass_matrix_inverse(),
            h=robot.nonlinear_effects(),
            R=R,
            p=p,
            yaw=yaw,
            Jc=robot.contact_jacobians(yaw),
        )


class Task(ABC):
    """One task of the WBC's prioritized stack (built per tick with its reference: the task classes
    are slotted, not frozen, dataclasses, which cost a tenth as much to create)."""

    __slots__ = ()

    @abstractmethod
    def error(self, s: TickState) -> np.ndarray:
        """x_t(q) - x_ref."""

    @abstractmethod
    def jacobian(self, s: TickState) -> np.ndarray:
        """J_t (m, 16): xdot_t = J_t v."""

    @abstractmethod
    def acceleration(self, s: TickState) -> np.ndarray:
        """a_t (m,): the command J_t qdd = a_t (desired task acceleration minus Jdot_t v)."""

    def objective(self, s: TickState) -> tuple[np.ndarray, np.ndarray]:
        """(H, c) of 1/2 |J_t qdd - a_t|^2 = 1/2 qdd^T H qdd + c^T qdd + const: the least-squares form
        of the task, which the prioritized projection drives to zero level by level."""
        J = self.jacobian(s)
        return J.T @ J, -J.T @ self.acceleration(s)


@dataclass(frozen=True)
class FootPose:
    """A foot's position (3,) and rotation (3, 3) in the world, the reference of a foot task."""

    p: np.ndarray
    R: np.ndarray


def foot_poses(robot: RobotModel) -> tuple[FootPose, FootPose]:
    """Both feet's current poses (a model updated for the configuration)."""
    p, R = robot.foot_positions(), robot.foot_rotations()
    return FootPose(p[0], R[0]), FootPose(p[1], R[1])


@dataclass(slots=True)
class FootTask(Task):
    """The 5 contact rows of some feet: linear velocity (world) and the angular velocity about the
    yaw frame's y and z axes, dual to the foot input u_n = [F, M_y, M_z] (so eq. 14's J_c).

    Attributes:
        feet: the feet (0 left, 1 right), in row order.
        reference: the poses ``error`` is measured from, per foot (None: no error to report; the
            acceleration command does not need it).
    """

    feet: tuple[int, ...]
    reference: tuple[FootPose, ...] | None = None

    def error(self, s: TickState) -> np.ndarray:
        if self.reference is None:
            raise ValueError(f"{type(self).__name__} has no reference pose to measure an error from")
        p, R = s.robot.foot_positions(), s.robot.foot_rotations()
        Lw = rot_z(s.yaw) @ L_SELECT
        return np.concatenate(
            [
                np.concatenate([p[f] - ref.p, Lw.T @ pin.log3(R[f] @ ref.R.T)])
                for f, ref in zip(self.feet, self.reference, strict=True)
            ]
        )

    def jacobian(self, s: TickState) -> np.ndarray:
        return s.feet_jacobian(self.feet)


@dataclass(slots=True)
class ContactTask(FootTask):
    """The stance feet stay still (paper: J_c qdd = 0, Jdot_c neglected), but for their pitch rate,
    damped with ``kd_pitch`` [1/s], and a pitch beyond ``pitch_free_rad`` of level, brought back with
    ``kp_pitch`` [1/s^2] (see :attr:`WbcConfig.kd_foot_pitch` and ``kp_foot_pitch``)."""

    kd_pitch: float = 0.0
    kp_pitch: float = 0.0
    pitch_free_rad: float = 0.0

    def acceleration(self, s: TickState) -> np.ndarray:
        a = np.zeros(N_FOOT_ROWS * len(self.feet))
        if self.kd_pitch > 0.0:
            a[ROW_PITCH::N_FOOT_ROWS] = -self.kd_pitch * (self.jacobian(s)[ROW_PITCH::N_FOOT_ROWS] @ s.v)
        if self.kp_pitch > 0.0:
            excess = pitch_excess(s.robot.foot_rotations(), self.pitch_free_rad)
            for k, f in enumerate(self.feet):
                a[N_FOOT_ROWS * k + ROW_PITCH] -= self.kp_pitch * excess[f]
        return a


def pitch_excess(rotations: np.ndarray, free_rad: float) -> np.ndarray:
    """How far (2,) [rad] each foot's pitch (:func:`afmpc.model.foot_pitch`, from its world rotation
    (2, 3, 3)) lies beyond +-``free_rad``; 0 within it."""
    theta = foot_pitch(rotations)
    return theta - np.clip(theta, -free_rad, free_rad)


@dataclass(slots=True)
class SwingFootTask(FootTask):
    """The swing feet follow their planned 5-D accelerations ``acc`` (5 per foot, in ``feet``'s order),
    so that eq. 14 anticipates the swinging legs' reaction on the trunk. Unlike a stance foot's, a
    swinging foot's drift Jdot v is not small (a thigh turning at 40 rad/s gives the foot ~300
    m/s^2), so it is subtracted."""

    acc: np.ndarray | None = None

    def acceleration(self, s: TickState) -> np.ndarray:
        if self.acc is None:
            raise ValueError("SwingFootTask needs its feet's accelerations")
        return np.asarray(self.acc, float) - s.feet_drift(self.feet)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """3-vector cross product (numpy's general one costs more than the whole product here), on
    Python floats (indexing numpy arrays element by element costs more than the arithmetic)."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def _pd(kp: np.ndarray, kd: np.ndarray, e: np.ndarray, de: np.ndarray) -> np.ndarray:
    """Eq. 11's PD law on an error x - x_ref and its rate: -kp e - kd de."""
    return -(kp * e + kd * de)


@dataclass(slots=True)
class BodyPositionTask(Task):
    """The trunk CoM p_c follows the target (eq. 11): pdd = a_ref + kp (p_ref - p) + kd (v_ref - pdot).

    J v = R v_lin (the base velocity is in the trunk frame), and Jdot v = R (omega x v_lin).
    """

    target: BodyTarget
    kp: np.ndarray
    kd: np.ndarray

    def error(self, s: TickState) -> np.ndarray:
        return s.p - self.target.p

    def jacobian(self, s: TickState) -> np.ndarray:
        J = np.zeros((3, NV))
        J[:, 0:3] = s.R
        return J

    def desired(self, R: np.ndarray, p: np.ndarray, v_lin: np.ndarray) -> np.ndarray:
        """Eq. 11 for trunk rotation R, CoM p and world velocity v_lin."""
        t = self.target
        return _pd(self.kp, self.kd, p - t.p, v_lin - t.v) + t.a

    def acceleration(self, s: TickState) -> np.ndarray:
        v_lin_b, omega_b = s.v[0:3], s.v[3:6]
        bias = s.R @ _cross(omega_b, v_lin_b)
        return self.desired(s.R, s.p, s.R @ v_lin_b) - bias


@dataclass(slots=True)
class BodyOrientationTask(Task):
    """The trunk orientation follows the target's roll-pitch-yaw (eq. 11): omegadot = kp log(R_ref
    R^T) + kd (omega_ref - omega), world frame. J v = R omega_body, Jdot v = 0."""

    target: BodyTarget
    kp: np.ndarray
    kd: np.ndarray

    def error(self, s: TickState) -> np.ndarray:
        return pin.log3(s.R @ pin.rpy.rpyToMatrix(*self.target.rpy).T)

    def jacobian(self, s: TickState) -> np.ndarray:
        J = np.zeros((3, NV))
        J[:, 3:6] = s.R
        return J

    def desired(self, R: np.ndarray, omega: np.ndarray) -> np.ndarray:
        """Eq. 11 for trunk rotation R and world angular velocity omega."""
        # = log(R R_ref^T) as in ``error``; this form rounds as the WBC always did, bit for bit
        e = -pin.log3(pin.rpy.rpyToMatrix(*self.target.rpy) @ R.T)
        return _pd(self.kp, self.kd, e, omega - self.target.omega)

    def acceleration(self, s: TickState) -> np.ndarray:
        return self.desired(s.R, s.R @ s.v[3:6])
