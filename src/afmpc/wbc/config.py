"""The whole-body controller's settings and its per-tick result."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from afmpc.contact import ContactLimits
from afmpc.errors import ConfigError
from afmpc.qp import QpSettings


@dataclass(frozen=True)
class WbcConfig:
    """Gains and weights of the whole-body controller.

    Attributes:
        kp_pos, kd_pos: PD gains of the CoM position task (eq. 11) [1/s^2], [1/s].
        kp_ori, kd_ori: PD gains of the trunk orientation task [1/s^2], [1/s].
        w_qdd_base: diagonal of H on the floating-base relaxation dqdd_b.
        w_qdd_joint: diagonal of H on the joint relaxation dqdd_j.
        w_du: diagonal of K on the force relaxation du (per N^2 / (N m)^2). At 2.0 m/s the WBC
            gives about a third of the MPC's normal force (100-200 N of 300-500 N, seed 9592) with
            the stance legs' torques at 40-60 % of their limits: its body PD outweighs the MPC's
            input. Holding the WBC closer to it is worse (seeds 9570-9599, 2.0 / 0.5 m/s, of 30):
            0.001: 25 / -, 0.01: 27 / 23, 0.1: 24 / 25, 1.0: 9 / 22. The MPC's rigid-body
            prediction, not the legs' torque, is what fails there: the MPC given the stance legs'
            torque limits at the current posture (tau = h - J^T u, over the steps a foot stays
            down; ``ControllerConfig.mpc_torque_limits``) made 2.0 m/s 27 -> 26 and 0.5 m/s
            23 -> 23, and 51 -> 51 of 60 on seeds 10400-10459.
        damping: Tikhonov term of the pseudo-inverses (keeps them defined near singularities).
        limits: contact limits the relaxed input u + du must respect (eq. 13b).
        eps_abs: the QP solver's absolute tolerance; max_iter: its iteration limit (a 1 kHz loop
            cannot wait).
        qp_solver: "daqp" or "proxqp" (:class:`afmpc.qp.QpSettings`).
        compiled: build the QP with the numba kernel of :mod:`afmpc.wbc.compiled` (the same
            mathematics as the NumPy reference, to rounding) when there is no swing feedforward.
        kd_foot_pitch: damping of a stance foot's pitch rate [1/s]: its contact task asks for the
            angular acceleration -kd * omega_pitch instead of 0. A line foot that lands rotating on a
            stone 4-10 cm long touches it at one edge; with a zero-acceleration contact task nothing
            stops the rotation, the foot rolls over the edge and slides off (measured: 37/50 courses
            of seeds 1000-1049 and 83/100 of seeds 2000-2099 without, 43/50 and 92/100 with 100;
            30 and 300 gave 42/50 and 41/50). Only damping: a tilted stone's surface is unknown.
        kp_foot_pitch: stiffness [1/s^2] bringing a stance foot's pitch back within
            foot_pitch_free_rad of level: the contact task asks for -kp_foot_pitch * (theta -
            clip(theta, -free, free)) more pitch acceleration (theta: the foot's pitch, toe down
            positive, :func:`afmpc.wbc.tasks.pitch_excess`). No stone top is steeper than the
            generator's tilt (``CourseParams.tilt_max_rad`` 0.15), so a foot pitched beyond it
            cannot lie flat on its stone: it touches with one edge, and damping alone held it so.
            At 2.0 m/s feet land 0.27 rad toe down (median), on a short stone's front corner, and
            slid 4-6 cm forward over it during the stance (seed 11052: from 1.581 to 1.641 m, past
            the front edge at 1.638); the next lift-off's toe then caught the next stone's rear
            face, or the foot slid off the front (most touchdowns off a top at 1.5 and 2.0 m/s).
            2500 = kd_foot_pitch^2 / 4, critically damped: the same foot lies flat in 30 ms and
            stays at 1.587 m. On the box stones of then, seeds 11000-11199 at 2.0 m/s crossed 159
            -> 174 of 200 (p = 0.003). But much of that slide was MuJoCo's capsule-box collider
            losing the foot in the corner (``afmpc.scene``). On the mesh stones, 0 -> 2500 gives
            196 / 198 / 200 / 174 -> 195 / 199 / 200 / 174 at 0.5 / 1.0 / 1.5 / 2.0 m/s, and costs 5
            us a tick, so it is off (0) by default. See BENCHMARKS.md (eleventh session). With
            the landing gate (twelfth session) at 2.0 m/s: 185 / 189 -> 185 / 186 of 200 on seeds
            11000-11199 / 11200-11399.
        foot_pitch_free_rad: the stance foot's pitch left free (damped only) [rad]: the steepest
            stone top the controller expects.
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
    eps_abs: float = 1e-6
    max_iter: int = 200
    kd_foot_pitch: float = 100.0
    kp_foot_pitch: float = 0.0
    foot_pitch_free_rad: float = 0.15
    qp_solver: str = "daqp"
    compiled: bool = True

    def __post_init__(self) -> None:
        for name in ("kp_pos", "kd_pos", "kp_ori", "kd_ori"):
            if len(getattr(self, name)) != 3 or min(getattr(self, name)) < 0.0:
                raise ConfigError(f"WBC {name} needs 3 non-negative gains")
        if min(self.w_qdd_base, self.w_qdd_joint, self.w_du) <= 0.0:
            raise ConfigError("WBC weights must be > 0")
        _ = self.qp  # the solver settings check eps_abs and max_iter now, not at the first tick
        if not self.damping > 0.0:  # it keeps J M^-1 J^T + damping I positive definite
            raise ConfigError(f"WBC damping must be > 0, got {self.damping}")
        if self.kd_foot_pitch < 0.0:
            raise ConfigError(f"WBC kd_foot_pitch must be >= 0, got {self.kd_foot_pitch}")
        if self.kp_foot_pitch < 0.0:
            raise ConfigError(f"WBC kp_foot_pitch must be >= 0, got {self.kp_foot_pitch}")
        free = self.foot_pitch_free_rad
        if not 0.0 <= free < 1.5:
            raise ConfigError(f"WBC foot_pitch_free_rad must be in [0, 1.5) rad, got {free:g}")

    @property
    def qp(self) -> QpSettings:
        """The QP solver's settings."""
        return QpSettings(eps_abs=self.eps_abs, max_iter=self.max_iter, solver=self.qp_solver)


@dataclass
class WbcResult:
    """One WBC update."""

    tau: np.ndarray  # (10,) eq. 14 torques of every joint [N m]
    u: np.ndarray  # (10,) relaxed input u + du
    qdd_cmd: np.ndarray  # (16,) task-space command
    dqdd: np.ndarray  # (16,)
    ok: bool
    status: str
    solve_ms: float  # the QP set-up and solve [ms]
    total_ms: float  # the whole update: dynamics terms, projections, QP [ms]
