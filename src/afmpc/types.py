"""Core data types that flow between the layers: the feedback the controllers read and the body
target a reference gives. Kept apart from the simulator and the controllers, so that neither
imports the other to name them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: The torque mappings of the control loop: "mpc+wbc" (the paper's) or "mpc" (tau = -J^T u).
CONTROLLERS = ("mpc", "mpc+wbc")
#: How a walk picks its gait periods: one fixed period, the manual gap/speed rule, or the plan.
MODES = ("fixed", "manual", "optimized")
#: Engine names of ``afmpc compare --engine`` (:mod:`afmpc.engines`; here so that the CLI's parser
#: does not import multiprocessing and concurrent.futures with it).
ENGINES = ("local", "ray")


@dataclass
class RobotState:
    """Feedback the controllers see, at one control tick."""

    t: float
    x: np.ndarray  # (12,) [roll, pitch, yaw, p_c, omega world, pdot_c]
    q: np.ndarray  # (10,) joint angles [rad]
    qd: np.ndarray  # (10,) joint rates [rad/s]
    q_pin: np.ndarray  # (17,) Pinocchio configuration
    v_pin: np.ndarray  # (16,) Pinocchio velocity
    contact: np.ndarray  # (2,) bool, foot touching a stone
    stone: tuple[int | None, int | None]  # stone index under each foot contact, None if no contact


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


@dataclass(slots=True)  # made every tick: a slotted instance is the cheaper to create
class ControlInfo:
    """Signals of one control tick, for logging."""

    tau: np.ndarray
    u_mpc: np.ndarray
    u_applied: np.ndarray
    stance: np.ndarray
    swing_target: np.ndarray  # (2, 3) desired foot positions (stance feet: where they are)
    mpc_solved: bool
    mpc_ms: float
    wbc_ms: float
    mpc_ok: bool
    wbc_ok: bool
    target: BodyTarget
    p_feet: np.ndarray  # (2, 3) foot positions the tick read [m]
    foot_rotations: np.ndarray  # (2, 3, 3) foot orientations the tick read
