"""The force-and-moment single-rigid-body model (paper eq. 1-3 and 7), shared by planner and MPC.

State x (12,) = [Theta (roll, pitch, yaw), p_c, omega (world), pdot_c]; the gravity-augmented state
(eq. 7) appends g (3,) as a constant "dummy" state, x_hat (15,). Input u (10,) = [F_1 (3), F_2 (3),
M_1 (2), M_2 (2)]: forces of foot 1 (left) and 2 (right) in the world frame, then each foot's two
moments about the yaw frame's y and z axes (the paper's L selection).

The legs are taken as massless: the planner and the MPC see the whole robot's mass on one body with
a (larger than the trunk's) inertia that stands in for the legs.

Discretization (:func:`discretize`, :func:`discrete_horizon_matrices`): exact (zero-order hold) for
the *linear* model of eq. 2-3 with the yaw and the lever arms p_foot - p_c frozen at the step's
start. It is not exact for eq. 1-3 themselves: over a step p_c moves by about pdot_c dt (3-7 cm at
walking speed), so the lever arm of each force changes while the input is held, and the nonlinear
model (:func:`srb_dynamics`) adds the full Euler-rate kinematics and the gyroscopic term;
``tests/test_trajopt_continuous.py`` measures how far a plan's knots are from a continuous
re-integration.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from afmpc.model import L_SELECT, rot_z

NX = 12
NX_AUG = 15
NU = 10
GRAVITY = np.array([0.0, 0.0, -9.81])
#: |g| [m/s^2], for the pendulum formulas (omega^2 = g / h).
GRAVITY_MPS2 = float(-GRAVITY[2])

# Slices of the state and input vectors, named after the paper's symbols.
THETA = slice(0, 3)
P_C = slice(3, 6)
OMEGA = slice(6, 9)
V_C = slice(9, 12)
G = slice(12, 15)


def force_index(foot: int) -> slice:
    """Slice of u holding foot ``foot``'s force (3)."""
    return slice(3 * foot, 3 * foot + 3)


def moment_index(foot: int) -> slice:
    """Slice of u holding foot ``foot``'s two moments (M_y, M_z)."""
    return slice(6 + 2 * foot, 8 + 2 * foot)


def _input_index(foot: int) -> np.ndarray:
    index = np.r_[3 * foot : 3 * foot + 3, 6 + 2 * foot : 8 + 2 * foot]
    index.flags.writeable = False  # shared by every caller
    return index


# built once: the controller asks every tick, and np.r_ costs ~10 us
_FOOT_INPUT_INDEX = (_input_index(0), _input_index(1))


def foot_input_index(foot: int) -> np.ndarray:
    """Indices into u of foot ``foot``'s 5-D input [F (3), M_y, M_z] (a shared read-only array)."""
    return _FOOT_INPUT_INDEX[foot]


@dataclass(frozen=True)
class SrbParams:
    """Parameters of the single rigid body.

    Attributes:
        mass_kg: mass carried by the contact forces (the whole robot: the legs are lumped in).
        inertia_body: (3, 3) rotational inertia about the CoM in the body frame [kg m^2]. The
            default is the authors' (0.54, 0.52, 0.069), twice the pitch and roll inertia of this
            robot held rigid in its nominal stance (Pinocchio's ccrba on the MJCF: 0.233, 0.222,
            0.061, I_xz -0.015). That composite inertia in both the planner and the MPC
            (2026-12-22, seeds 9570-9599 and 9600-9659): 0.5 m/s 23 + 56 -> 22 + 53, 2.0 m/s 27 +
            51 -> 29 + 50 of 30 + 60; in the MPC alone, seeds 9570-9599: 23 -> 24, 27 -> 25. With it
            the MPC-only height experiment stands (2.2 mm RMS, as with a trunk-like inertia)
            instead of falling. Not kept on these counts, which are within the decisions' noise.
        gravity: (3,) gravitational acceleration [m/s^2].
    """

    mass_kg: float = 11.0
    inertia_body: np.ndarray = field(
        default_factory=lambda: np.diag([0.5413, 0.5200, 0.0691])  # authors' MPC inertia
    )
    gravity: np.ndarray = field(default_factory=lambda: GRAVITY.copy())

    def inertia_world(self, yaw: float) -> np.ndarray:
        """I_G: inertia in the world frame under the small roll/pitch assumption."""
        Rz = rot_z(yaw)
        return Rz @ self.inertia_body @ Rz.T


def continuous_ab(
    yaw: float, p_c: np.ndarray, p_feet: np.ndarray, params: SrbParams
) -> tuple[np.ndarray, np.ndarray]:
    """Continuous-time A (12, 12) and B (12, 10) of eq. 2-3 for a yaw angle and foot positions.

    Args:
        yaw: body yaw psi [rad].
        p_c: CoM position (3,) [m].
        p_feet: contact points (2, 3) [m] of the two feet, world frame.
        params: rigid-body parameters.
    """
    A = np.zeros((NX, NX))
    A[THETA, OMEGA] = rot_z(yaw).T  # Theta_dot = Rz^T omega for small roll and pitch
    A[P_C, V_C] = np.eye(3)
    B = np.zeros((NX, NU))
    I_inv = np.linalg.inv(params.inertia_world(yaw))
    Lw = rot_z(yaw) @ L_SELECT
    for n in range(2):
        B[OMEGA, force_index(n)] = I_inv @ skew(np.asarray(p_feet[n]) - np.asarray(p_c))
        B[OMEGA, moment_index(n)] = I_inv @ Lw
        B[V_C, force_index(n)] = np.eye(3) / params.mass_kg
    return A, B


def gravity_moment(yaw: float, com_offset: np.ndarray, params: SrbParams) -> np.ndarray:
    """(3, 3) map from g to the angular acceleration of gravity acting at an offset CoM.

    p_c is the trunk's CoM; the legs (47 % of this robot's mass) put the whole robot's CoM
    ``com_offset`` (3,) [m] away from it, world frame, so gravity has a moment m r x g about p_c.
    """
    return np.linalg.inv(params.inertia_world(yaw)) @ (params.mass_kg * skew(np.asarray(com_offset)))


def augmented_ab(
    A: np.ndarray, B: np.ndarray, gravity_moment: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 7: A_hat (15, 15), B_hat (15, 10) with gravity as a constant state feeding pdot_c.

    ``gravity_moment`` (3, 3), from :func:`gravity_moment`, adds the moment of gravity about p_c
    when the CoM is offset from it (zero in the paper's model).
    """
    A_hat = np.zeros((NX_AUG, NX_AUG))
    A_hat[:NX, :NX] = A
    A_hat[V_C, G] = np.eye(3)
    if gravity_moment is not None:
        A_hat[OMEGA, G] = gravity_moment
    B_hat = np.zeros((NX_AUG, NU))
    B_hat[:NX] = B
    return A_hat, B_hat


def discretize(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretization: [Ad Bd; 0 I] = expm([A B; 0 0] dt).

    The block matrix of this model is nilpotent (inputs drive accelerations, which drive velocities,
    which drive positions and angles), so the exponential series ends after a few terms and is
    summed exactly here; tests check it against ``scipy.linalg.expm``.
    """
    n, m = B.shape
    Z = np.zeros((n + m, n + m))
    Z[:n, :n] = A * dt
    Z[:n, n:] = B * dt
    E = np.eye(n + m)
    term = np.eye(n + m)
    for k in range(1, n + m + 1):
        term = term @ Z / k
        if not term.any():
            break
        E += term
    else:  # pragma: no cover - guarded: only reached for a non-nilpotent A
        raise ValueError("discretize: A is not nilpotent; use scipy.linalg.expm")
    return E[:n, :n], E[:n, n:]


def discrete_step_matrices(
    yaw: float, p_c: np.ndarray, p_feet: np.ndarray, dt: float, params: SrbParams
) -> tuple[np.ndarray, np.ndarray]:
    """A[i], B[i] (15x15, 15x10) of eq. 9a: gravity-augmented model discretized with its own dt
    (exact for the linear model with ``yaw`` and the lever arms ``p_feet - p_c`` held over dt)."""
    Ad, Bd = discrete_horizon_matrices(
        np.array([yaw]), np.asarray(p_c)[None], np.asarray(p_feet)[None], np.array([dt]), params
    )
    return Ad[0], Bd[0]


def discrete_horizon_matrices(
    yaw: np.ndarray,
    p_c: np.ndarray,
    p_feet: np.ndarray,
    dt: np.ndarray,
    params: SrbParams,
    com_offset: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """A[i], B[i] for a whole horizon at once: (k, 15, 15) and (k, 15, 10).

    Args:
        yaw: (k,) yaw per step [rad]; p_c: (k, 3) CoM per step [m]; p_feet: (k, 2, 3) contact
            points per step [m]; dt: (k,) sampling time of each step [s]; com_offset: (3,) the
            whole robot's CoM relative to p_c [m] (see :func:`gravity_moment`), None: zero.

    Equal to ``discretize(*augmented_ab(*continuous_ab(...)), dt[i])`` (tests check it), written
    in closed form and vectorized because the MPC rebuilds the horizon every update: with
    Z = [A B; 0 0] dt, Z^3 = 0, so A_d = I + A dt + A^2 dt^2/2 and B_d = B dt + A B dt^2/2.
    """
    yaw = np.asarray(yaw, float)
    dt = np.asarray(dt, float)
    k = yaw.shape[0]
    c, s = np.cos(yaw), np.sin(yaw)
    Rz = np.zeros((k, 3, 3))
    Rz[:, 0, 0], Rz[:, 0, 1], Rz[:, 1, 0], Rz[:, 1, 1], Rz[:, 2, 2] = c, -s, s, c, 1.0
    Rz_T = np.transpose(Rz, (0, 2, 1))
    I_inv_body, B_v = body_constants(params)
    I_inv = Rz @ I_inv_body @ Rz_T  # inverse of the world inertia Rz I Rz^T
    dt3 = dt[:, None, None]
    h2 = 0.5 * dt * dt
    h23 = h2[:, None, None]
    Ad = _identity_stack(k).copy()
    Ad[:, THETA, OMEGA] = Rz_T * dt3
    Ad[:, P_C, V_C] = _EYE3 * dt3
    Ad[:, P_C, G] = _EYE3 * h23
    Ad[:, V_C, G] = Ad[:, P_C, V_C]  # the same products, eye * dt
    if com_offset is not None:  # gravity's moment about p_c (see gravity_moment)
        Gw = I_inv @ (params.mass_kg * skew(np.asarray(com_offset, float)))
        Ad[:, OMEGA, G] = Gw * dt3
        Ad[:, THETA, G] = (Rz_T @ Gw) * h23
    r = np.asarray(p_feet, float) - np.asarray(p_c, float)[:, None, :]  # (k, 2, 3) lever arms
    B_omega = np.empty((k, 3, NU))  # angular acceleration per unit input
    # both feet's moment columns are the same product, and both force columns one batched product
    B_omega[:, :, 6:8] = I_inv @ (Rz @ L_SELECT)
    B_omega[:, :, 8:10] = B_omega[:, :, 6:8]
    B_force = I_inv[:, None] @ skew_batch(r.reshape(2 * k, 3)).reshape(k, 2, 3, 3)  # (k, 2, 3, 3)
    B_omega[:, :, 0:3] = B_force[:, 0]
    B_omega[:, :, 3:6] = B_force[:, 1]
    Bd = np.zeros((k, NX_AUG, NU))
    Bd[:, THETA] = (Rz_T @ B_omega) * h23
    Bd[:, P_C] = B_v * h23
    Bd[:, OMEGA] = B_omega * dt3
    Bd[:, V_C] = B_v * dt3
    return Ad, Bd


_EYE3 = np.eye(3)
_EYE3.flags.writeable = False


@functools.lru_cache(maxsize=8)
def _identity_stack(k: int) -> np.ndarray:
    """(k, 15, 15) identities, read-only (copied by the caller): built once per horizon length."""
    stack = np.broadcast_to(np.eye(NX_AUG), (k, NX_AUG, NX_AUG)).copy()
    stack.flags.writeable = False
    return stack


def body_constants(params: SrbParams) -> tuple[np.ndarray, np.ndarray]:
    """The body-frame inverse inertia (3, 3) and the linear acceleration per unit input B_v (3, 10)
    of ``params``, computed once per (inertia, mass): the MPC asks for them every update."""
    key = (params.inertia_body.tobytes(), params.mass_kg)
    cached = _BODY_CONSTANTS.get(key)
    if cached is None:
        I_inv_body = np.linalg.inv(params.inertia_body)
        B_v = np.zeros((3, NU))
        B_v[:, 0:3] = B_v[:, 3:6] = np.eye(3) / params.mass_kg
        I_inv_body.flags.writeable = B_v.flags.writeable = False
        if len(_BODY_CONSTANTS) > 16:  # a sweep of inertias: do not grow without bound
            _BODY_CONSTANTS.clear()
        cached = _BODY_CONSTANTS[key] = (I_inv_body, B_v)
    return cached


_BODY_CONSTANTS: dict[tuple[bytes, float], tuple[np.ndarray, np.ndarray]] = {}


def skew_batch(v: np.ndarray) -> np.ndarray:
    """Cross-product matrices (k, 3, 3) of vectors (k, 3): ``pinocchio.skew`` of each row, in one
    vectorized step (the MPC builds a horizon's every update; a Python loop over pin.skew is
    slower)."""
    S = np.zeros((v.shape[0], 3, 3))
    S[:, 0, 1], S[:, 0, 2] = -v[:, 2], v[:, 1]
    S[:, 1, 0], S[:, 1, 2] = v[:, 2], -v[:, 0]
    S[:, 2, 0], S[:, 2, 1] = -v[:, 1], v[:, 0]
    return S


def srb_dynamics(x: np.ndarray, u: np.ndarray, p_feet: np.ndarray, params: SrbParams) -> np.ndarray:
    """Nonlinear rigid-body dynamics x_dot (12,): full Euler-rate kinematics, gyroscopic term.

    The reference model that eq. 2-3 linearize; used in tests and for re-simulation of plans.
    """
    roll, pitch, yaw = x[THETA]
    R = euler_zyx_matrix(roll, pitch, yaw)
    I_world = R @ params.inertia_body @ R.T
    omega = x[OMEGA]
    torque = np.zeros(3)
    force = np.zeros(3)
    Lw = rot_z(yaw) @ L_SELECT
    for n in range(2):
        f = u[force_index(n)]
        force += f
        torque += np.cross(np.asarray(p_feet[n]) - x[P_C], f) + Lw @ u[moment_index(n)]
    xdot = np.zeros(NX)
    xdot[THETA] = euler_rate_matrix(roll, pitch, yaw) @ omega
    xdot[P_C] = x[V_C]
    xdot[OMEGA] = np.linalg.solve(I_world, torque - np.cross(omega, I_world @ omega))
    xdot[V_C] = force / params.mass_kg + params.gravity
    return xdot


def skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrix: skew(a) @ b = a x b (``pinocchio.skew``)."""
    return pin.skew(np.asarray(v, float))


def euler_zyx_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) (``pinocchio.rpy.rpyToMatrix``)."""
    return pin.rpy.rpyToMatrix(float(roll), float(pitch), float(yaw))


def euler_rate_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """E^-1 with Theta_dot = E^-1 omega_world, ZYX Euler angles (singular at pitch = +-90 deg):
    ``pinocchio.rpy.computeRpyJacobianInverse`` in the world frame."""
    return pin.rpy.computeRpyJacobianInverse(np.array([roll, pitch, yaw], float), pin.WORLD)
