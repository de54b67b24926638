"""What the controller tracks: body trajectory for MPC and WBC, and the foothold of every step.

* :class:`HeightReference`: double stance, sinusoidal CoM height (the Fig. 5 experiment).
* :class:`VelocityReference`: walking at a commanded forward speed (ramped up from standstill), with
  footholds from the inverted-pendulum policy of eq. 6g plus velocity feedback (robot.md).
* ``PlanReference`` in :mod:`afmpc.tracking`: the optimized plan, interpolated to 1 kHz.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from afmpc.contact import DT_MAX_S, DT_MIN_S, KNOTS_PER_STEP, ContactLimits
from afmpc.dynamics import GRAVITY_MPS2
from afmpc.gait import GaitSchedule
from afmpc.model import RobotModel, rot_z
from afmpc.swing import foothold
from afmpc.terrain import Terrain
from afmpc.types import BodyTarget, RobotState


class Reference(ABC):
    """What the controller tracks: a body trajectory and the footholds of every step.

    Every method the controller calls is declared here; a reference is read, never written, by the
    controller. The gait schedule the controller runs (it resizes steps online) is passed to each
    query, so a reference that follows the plan by step phase sees the same steps as the MPC.
    """

    @abstractmethod
    def body(self, t: float, state: RobotState, gait: GaitSchedule) -> BodyTarget:
        """Desired trunk CoM and orientation at time t (the 1 kHz reference)."""

    @abstractmethod
    def x_ref(self, t: np.ndarray, state: RobotState, gait: GaitSchedule) -> np.ndarray:
        """MPC reference states (len(t), 12) at the given times."""

    @abstractmethod
    def foothold(self, step_index: int, foot: int, state: RobotState, gait: GaitSchedule) -> np.ndarray:
        """Touchdown point (3,) of ``foot`` at the end of the swing in step ``step_index``."""

    def stance_cop(
        self, step_index: int, foot: int, foot_x: float | None = None, gait: GaitSchedule | None = None
    ) -> tuple[float, float] | None:
        """Centre-of-pressure range of ``foot`` standing during step ``step_index`` of ``gait``,
        relative to its foot_center at ``foot_x`` (None: where planned); None: the whole foot (flat
        ground)."""
        return None

    def nominal_terrain(self) -> Terrain | None:
        """The stones as the robot knows them (:meth:`afmpc.terrain.Terrain.nominal`), which the
        swings clear; None: unknown (flat ground, or a policy mode that reads only a height)."""
        return None

    def touchdown_dcm(
        self, step_index: int, omega: float, gait: GaitSchedule, axis: int = 0
    ) -> float | None:
        """The planned divergent component x + v/omega at the touchdown ending step
        ``step_index``, along ``axis`` (0: x, 1: y) relative to that touchdown's foothold [m]; None:
        the reference has no plan to time steps by (the controller then keeps the scheduled
        durations)."""
        return None

    def step_plan(self, step_index: int, gait: GaitSchedule) -> StepPlan | None:
        """The plan of the touchdown ending step ``step_index`` (for the step QP,
        :class:`afmpc.step_events.StepQp`); None: no plan."""
        return None

    def plan_dcm(
        self, t: float, step_index: int, omega: float, gait: GaitSchedule
    ) -> tuple[np.ndarray, float] | None:
        """The plan's divergent component x + v/omega (2,) [m] at controller time ``t`` and the plan
        time [s] from there to the touchdown ending step ``step_index``; None: no plan."""
        return None


@dataclass(frozen=True)
class StepPlan:
    """A planned touchdown, uncorrected.

    Attributes:
        foothold: the planned landing point (3,) [m].
        foothold_x_range: where the foot's centre may land along x (rear, front) [m]: the sole over
            the nominal stone top, or the foot on its platform, with the footholds' margin.
        width_m: the planned sideways step from the stance foothold to this one [m] (signed: + when
            this foothold is to the stance foot's left).
        next_duration_s: the planned duration of the step this touchdown begins [s].
    """

    foothold: np.ndarray
    foothold_x_range: tuple[float, float]
    width_m: float
    next_duration_s: float


@dataclass(frozen=True)
class HeightReference(Reference):
    """Double stance, feet fixed, z(t) = z0 + e(t) amplitude sin(2 pi f (t - start)) after ``start_s``.

    The envelope e rises smoothly from 0 to 1 over ``ramp_s`` (a smoothstep), so the command starts
    without a jump in velocity; position, velocity and acceleration are exact derivatives.
    """

    p0: np.ndarray  # initial CoM position (3,) [m]
    feet: np.ndarray  # (2, 3) foot positions [m] (they do not move)
    amplitude_m: float = 0.05
    frequency_hz: float = 1.0
    start_s: float = 0.5
    ramp_s: float = 0.5

    def height(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Commanded height, vertical velocity and acceleration at times t."""
        t = np.asarray(t, float)
        w = 2.0 * np.pi * self.frequency_hz
        tau = np.maximum(t - self.start_s, 0.0)
        r = np.clip(tau / self.ramp_s, 0.0, 1.0) if self.ramp_s > 0.0 else np.ones_like(tau)
        ramping = (r < 1.0) & (tau > 0.0)
        e = 3 * r**2 - 2 * r**3
        de = np.where(ramping, (6 * r - 6 * r**2) / max(self.ramp_s, 1e-12), 0.0)
        dde = np.where(ramping, (6 - 12 * r) / max(self.ramp_s, 1e-12) ** 2, 0.0)
        s, c = np.sin(w * tau), np.cos(w * tau)
        A = self.amplitude_m
        z = self.p0[2] + A * e * s
        dz = A * (de * s + e * w * c)
        ddz = A * (dde * s + 2 * de * w * c - e * w * w * s)
        return z, dz, ddz

    def body(self, t: float, state: RobotState, gait: GaitSchedule) -> BodyTarget:
        z, dz, ddz = self.height(np.array([t]))
        p = self.p0.copy()
        p[2] = z[0]
        return BodyTarget(p=p, v=np.array([0.0, 0.0, dz[0]]), a=np.array([0.0, 0.0, ddz[0]]))

    def x_ref(self, t: np.ndarray, state: RobotState, gait: GaitSchedule) -> np.ndarray:
        z, dz, _ = self.height(t)
        x = np.zeros((len(t), 12))
        x[:, 3:6] = self.p0
        x[:, 5] = z
        x[:, 11] = dz
        return x

    def foothold(self, step_index: int, foot: int, state: RobotState, gait: GaitSchedule) -> np.ndarray:
        return self.feet[foot]


#: Standing CoM height of the robot (robot.md) [m]: the pendulum length of the speed-up ramp.
NOMINAL_COM_HEIGHT_M = 0.55
#: Step length of the policy modes' gait [m]: 1.5 m/s with dt = 0.03 s, the operating point the
#: stepping-stone modes were validated at. Flat walking at 2.5 m/s needs dt <= 0.02 s (0.25 m
#: steps; 0.375 m steps with dt = 0.03 s fell at 3.4 s); at 2.0 m/s 0.3 m steps still walk.
STEP_LENGTH_M = 0.225


def step_dt_for_speed(speed_mps: float, step_length_m: float = STEP_LENGTH_M) -> float:
    """MPC sampling time of a gait walking ``speed_mps`` with steps of ``step_length_m``:
    dt = L / (5 v), clipped to the adaptive-frequency bounds [DT_MIN_S, DT_MAX_S] (eq. 6h)."""
    return float(np.clip(step_length_m / (KNOTS_PER_STEP * speed_mps), DT_MIN_S, DT_MAX_S))


def max_ramp_acceleration(
    com_height_m: float = NOMINAL_COM_HEIGHT_M, limits: ContactLimits | None = None
) -> float:
    """Largest speed-up the footholds may be asked for [m/s^2]: omega^2 toe cop_margin.

    A linear inverted pendulum accelerates at a = omega^2 (x - p), so the footholds of a ramp land
    a / omega^2 behind the neutral point (VelocityReference's acceleration feedforward). When the
    ramp ends, the last of them is still that far back, and the MPC can only cancel it by moving the
    centre of pressure forward within the stance foot, at most toe_m * cop_margin (5.6 cm): hence
    a <= g / h * toe_m * cop_margin = 1.0 m/s^2 for h = 0.55 m.
    """
    limits = limits if limits is not None else ContactLimits()
    return GRAVITY_MPS2 / com_height_m * limits.toe_m * limits.cop_margin


def ramp_for_speed(speed_mps: float, com_height_m: float = NOMINAL_COM_HEIGHT_M) -> float:
    """Duration of the speed-up ramp from standstill to ``speed_mps`` [s]: v / a_max."""
    return float(speed_mps / max_ramp_acceleration(com_height_m))


@dataclass(frozen=True)
class SpeedProfile:
    """Forward speed command: 0 until ``start_s``, linear ramp over ``ramp_s``, then ``speed_mps``."""

    speed_mps: float
    start_s: float = 0.0
    ramp_s: float = 1.0

    def speed(self, t: float | np.ndarray) -> float | np.ndarray:
        """Commanded speed at time t [m/s] (a float for a float, an array for an array)."""
        return self._per_time(self._speed, t)

    def distance(self, t: float | np.ndarray) -> float | np.ndarray:
        """Distance covered by the command from time 0 to t [m] (as :meth:`speed`)."""
        return self._per_time(self._distance, t)

    @staticmethod
    def _per_time(f: Callable[[float], float], t: float | np.ndarray) -> float | np.ndarray:
        # Python floats, one time at a time: the loop asks for one time a tick (ten per MPC
        # update), where numpy's per-call overhead (np.clip alone ~5 us) is ten times the arithmetic
        if isinstance(t, float):
            return f(t)
        t = np.asarray(t, float)
        return np.array([f(ti) for ti in t.ravel().tolist()]).reshape(t.shape)

    def _speed(self, t: float) -> float:
        if self.ramp_s <= 0.0:
            return self.speed_mps if t >= self.start_s else 0.0
        return self.speed_mps * min(max((t - self.start_s) / self.ramp_s, 0.0), 1.0)

    def _distance(self, t: float) -> float:
        tr = max(t - self.start_s, 0.0)
        if self.ramp_s <= 0.0:
            return self.speed_mps * tr
        ramp = min(tr, self.ramp_s)
        return self.speed_mps * (0.5 * (ramp * ramp) / self.ramp_s + max(tr - self.ramp_s, 0.0))


class VelocityReference(Reference):
    """Walking at a commanded speed along +x at constant height, footholds from the policy.

    The position reference integrates the speed command but is kept within ``max_lead_m`` of the
    robot, so a robot that falls behind is not yanked forward. With ``accel_feedforward`` the
    footholds also carry the command's acceleration (the pendulum's a / omega^2): with velocity
    feedback alone (gain k) the speed lags a ramp of acceleration a by a / (k omega^2), 0.56 s
    behind it with k = 0.1 s, and the robot hit the 0.1 m lead limit in every ramp to >= 1 m/s,
    then ran with the MPC pushing against a position error it could not remove. Foot heights come from
    ``ground_height`` (the nominal map: the robot does not know the true stone tops).
    """

    def __init__(
        self,
        robot: RobotModel,
        profile: SpeedProfile,
        p0: np.ndarray,
        feedback_gain_s: float,
        ground_height: Callable[[float], float] = lambda x: 0.0,
        max_lead_m: float = 0.10,
        accel_feedforward: bool = False,
    ) -> None:
        self.profile = profile
        self.p0 = np.asarray(p0, float).copy()
        self.ground_height = ground_height
        self.feedback_gain_s = feedback_gain_s
        self.max_lead_m = max_lead_m
        self.accel_feedforward = accel_feedforward
        # the pendulum of the feedforward: the start height above the ground under it
        self._omega2 = GRAVITY_MPS2 / max(self.p0[2] - ground_height(float(self.p0[0])), 0.2)
        q = robot.standing_configuration()
        robot.update(q)
        hips = robot.hip_positions()
        self._hip_offset = hips - q[0:3]  # (2, 3) hips relative to the trunk CoM, trunk frame

    def _p_ref(self, t: np.ndarray, state: RobotState) -> np.ndarray:
        p = np.empty((len(t), 3))
        p[:, 0] = self._x_ref_at(t, state)
        p[:, 1] = self.p0[1]
        p[:, 2] = self.p0[2]
        return p

    def _x_ref_at(self, t: float | np.ndarray, state: RobotState) -> float | np.ndarray:
        """The reference's x at time(s) t: the command's distance, kept within ``max_lead_m`` of
        the robot (so a robot that falls behind is not yanked forward)."""
        lead = self.max_lead_m
        x0 = float(self.p0[0])
        now = x0 + self.profile.distance(float(state.t))
        ahead = float(state.x[3]) - now
        shift = min(max(ahead, -lead), lead) - ahead
        return x0 + self.profile.distance(t) - shift

    def body(self, t: float, state: RobotState, gait: GaitSchedule) -> BodyTarget:
        p = np.array([self._x_ref_at(float(t), state), self.p0[1], self.p0[2]])
        v = np.array([self.profile.speed(float(t)), 0.0, 0.0])
        return BodyTarget(p=p, v=v)

    def x_ref(self, t: np.ndarray, state: RobotState, gait: GaitSchedule) -> np.ndarray:
        x = np.zeros((len(t), 12))
        x[:, 3:6] = self._p_ref(t, state)
        x[:, 9] = self.profile.speed(t)
        return x

    def foothold(self, step_index: int, foot: int, state: RobotState, gait: GaitSchedule) -> np.ndarray:
        """Touchdown point of ``foot`` at the end of step ``step_index``'s swing (eq. 6g + feedback).

        The policy modes do not know stone sizes: :meth:`stance_cop` keeps the whole foot."""
        sched = gait
        t_td = sched.step_end(step_index)
        t_stance = sched.step_duration(step_index + 1)
        t_prev = sched.step_duration(step_index)
        phase = sched.phase_at(state.t)
        yaw = state.x[2]
        offset = rot_z(yaw) @ self._hip_offset[foot]
        v_des = np.array([self.profile.speed(float(t_td)), 0.0])
        if step_index <= phase.step_index:
            # The current swing: hip where it will be at touchdown, at the measured speed.
            remaining = max(t_td - state.t, 0.0)
            v = state.x[9:11]
            p_hip = state.x[3:5] + offset[:2] + v * remaining
            xy = foothold(p_hip, v, v_des, t_stance, t_prev, self.feedback_gain_s)
        else:
            # Later steps (MPC prediction): the reference body at that touchdown.
            p = np.array([self._x_ref_at(float(t_td), state), self.p0[1]])
            xy = foothold(p + offset[:2], v_des, v_des, t_stance, t_prev, self.feedback_gain_s)
        if self.accel_feedforward:
            # LIP: xdd = omega^2 (x - p): to follow the command's mean acceleration over the next
            # stance the foot lands a_des / omega^2 behind the neutral point.
            a_des = (self.profile.speed(float(t_td + t_stance)) - self.profile.speed(float(t_td))) / t_stance
            xy[0] += -a_des / self._omega2
        return np.array([xy[0], xy[1], self.ground_height(xy[0])])
