"""Offline kino-dynamic adaptive-frequency trajectory optimization (paper section III-B, Table I).

The NLP of eq. 4-6, transcribed by multiple shooting with CasADi (SX, exact derivatives) and solved
by IPOPT + MUMPS:

* Knots k = 0..N, N = 5 S for S steps of alternating single support (no double support, eq. 6d).
  Step l covers the intervals 5l..5l+4; its stance foot s_l stands at the foothold P_l, the other
  foot swings with zero input from P_{l-1} to P_{l+1} and touches down at knot 5(l+1).
* Decision variables per knot (eq. 4): the state x (12), both foot positions (2 x 3), the joint
  angles q (10), the input u (10, per interval) and dt. The five dt of a step are one variable
  ``dt_l`` (the paper requires them equal; one variable states it exactly), 0.02 <= dt_l <= 0.05
  (eq. 6h).
* Dynamics between knots: the force-and-moment model (eq. 1-3) discretized exactly (zero-order hold)
  with the interval's own dt, evaluated at the knot's own yaw, CoM and feet: the symbolic twin of
  :func:`afmpc.dynamics.discrete_step_matrices` (:func:`discrete_step`).
* Kinematics (eq. 6e): the knot's q must put each sole at its foot position for the knot's trunk
  pose (forward kinematics written in CasADi from ``RobotModel.leg_chains``), with the foot level and
  heading along world x (2 more equations, so q is determined by x and the feet), within
  ``q_min``/``q_max``.
* Torques (eq. 6f): |J_n(q)^T u_n| <= tau_max for the stance leg, J from the same FK.
* Footholds (eq. 6g): a touchdown on a stepping stone satisfies p_foot = p_hip + (5 dt_l / 2) pdot_c
  in x and y, with the foothold at the (nominal) stone centre in x and on its top in z. On the start
  and goal platforms the foothold is free within the platform: the run-up reaches speed from rest.
* Contact (eq. 9b-9d): friction pyramid, 0 <= F_z <= 500 N, line-foot moments (see
  :class:`TrajOptOptions`), zero input on the swing foot.

Everything that depends on the course (start state, foothold bounds, platform heights) enters as
variable bounds, so one built NLP (:class:`TrajOptProblem`) serves every course with the same gait
layout; :func:`plan_trajectory` caches it. Planning always uses the nominal map
(``terrain.nominal()``), never the true perturbed stones.
"""

from __future__ import annotations

import contextlib
import json
import math
import time
from dataclasses import dataclass, fields
from functools import cached_property

import casadi as ca
import numpy as np

from afmpc.dynamics import NU, NX, OMEGA, P_C, THETA, V_C, SrbParams, force_index, moment_index
from afmpc.errors import ConfigError, IKError, InfeasiblePlanError, SolverError
from afmpc.model import L_SELECT, LEG_JOINTS, LEGS, N_LEG, RobotModel
from afmpc.plan import Plan, SolverReport
from afmpc.terrain import Terrain

#: Knots of stance (and of swing) per step: fixed by the paper (5 + 5 = the MPC's 10-knot horizon).
KNOTS_PER_STEP = 5

_AXES = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2}


# ============================================================================ options
@dataclass(frozen=True)
class TrajOptOptions:
    """Parameters of the trajectory optimization (SI units; defaults reproduce the paper's setup).

    Contact model, line foot: the foot touches the ground from ``heel_m`` behind to ``toe_m`` ahead of
    foot_center. With M_y the moment the ground exerts on the robot about foot_center (u's M_y), a
    centre of pressure at d in [-heel, toe] gives M_y = -d F_z, so -toe F_z <= M_y <= heel F_z. The
    yaw moment is bounded by |M_z| <= mu * yaw_moment_arm_m * F_z (torsional friction of a contact
    patch of that radius).

    Cost (eq. 5 plus regularizers), summed over the knots (not weighted by dt, as eq. 5):
    ``w_speed`` (pdot_x - speed)^2 [(m/s)^-2] is the paper's alpha; ``w_force`` |F|^2 [N^-2] and
    ``w_moment`` |M|^2 [(N m)^-2] of the stance foot are its beta. The regularizers, each measured
    necessary on the default courses:

    * ``w_omega`` |omega|^2: the model assumes small roll and pitch; it also damps the yaw wobble
      that forward forces at the laterally offset feet excite (the line foot's M_z is small).
    * ``w_lateral_speed`` pdot_y^2, ``w_vertical_speed`` pdot_z^2: no sway or bobbing beyond what
      balance needs (a line foot takes no roll moment, so the CoM must sway: they stay small).
    * ``w_lateral_position`` (p_y - y_ref)^2: without it the first step from rest shifts the whole
      gait about 8 cm sideways.
    * ``w_height`` (p_z - z_ref)^2, z_ref the nominal CoM height above the stance foot's surface:
      without it the CoM crouched 9 cm during the run-up and rose 5 cm at the end.
    * ``w_attitude`` |Theta|^2 and a speed reference that ramps up over ``speed_ramp_steps``: with a
      constant reference the optimum leaps from standstill to full speed in half a second, pitching
      and yawing the body by 0.3 rad (the bound), which the robot cannot follow.
    * ``w_period_change`` (dt_l - dt_{l-1})^2 per step: eq. 6g fixes about the sum of consecutive
      periods (the step between two stones is ~ pdot_x (T_{l-1} + T_l) / 2), leaving an alternating
      short/long mode nearly free; without it the optimum alternated 0.10 s and 0.25 s steps.

    Initial condition: standing at rest (zero velocities, level) with both feet at
    ``terrain.start_foot_x`` (nominal lateral stance) and the CoM at the nominal standing height and
    offset above them. End condition, at the final touchdown on the goal platform: pdot_x = speed,
    pdot_z = 0, level (roll = pitch = yaw = 0) and omega = 0; pdot_y and the height stay free (a
    walking CoM sways laterally at every touchdown).
    """

    speed_mps: float = 1.5
    """Commanded forward speed pdot_x^ref."""
    mu: float = 0.5
    """Friction coefficient of the pyramid |F_x|, |F_y| <= mu F_z."""
    fz_max_n: float = 500.0
    """Upper bound of each stance foot's normal force."""
    toe_m: float = 0.08
    """Line foot: toe ahead of foot_center."""
    heel_m: float = 0.04
    """Line foot: heel behind foot_center."""
    yaw_moment_arm_m: float = 0.04
    """|M_z| <= mu * yaw_moment_arm_m * F_z."""
    stone_cop_half_m: float | None = 0.014
    """On a stepping stone the centre of pressure stays within this of the stone's centre [m] (the
    foot's middle is on it), and the moment cost is taken about that centre; None: the whole foot.
    0.014 = the tracker's range (``TrackingConfig.cop_stone_margin`` 0.4 of the nominal stone's half
    length 0.035). With the whole foot allowed and |M|^2 penalized about foot_center, the optimum put
    the centre of pressure at foot_center, 1.5 cm from the stone's rear edge and outside the
    tracker's range on every stone: the MPC sat on that bound and the robot fell behind the plan
    (8 courses: speed down to 0.3 m/s by the 4th stone)."""
    stone_foot_offset_m: float | None = None
    """A stepping stone's centre is this far ahead of the foot_center placed on it [m]; None: half
    the difference of toe and heel, the line foot's middle on the stone centre (0.02 m). Measured
    on 100 courses (seeds 2000-2099, earlier controller): 0.02 m 92 successes, 0.01 m 92, 0 m 89
    and 0.05 m/s faster (the ankle over the stone, the toe nearer the next one)."""
    dt_min_s: float = 0.02
    """Lower bound of every dt (eq. 6h)."""
    dt_max_s: float = 0.05
    """Upper bound of every dt (eq. 6h)."""
    runup_steps: int | None = None
    """Touchdowns on the start platform before the first stone; None: ``ceil(D / runup_step_m) - 1``
    (at least ``min_runup_steps``), D = distance from the start feet to the first stone centre."""
    runup_step_m: float = 0.25
    """Mean run-up step length the automatic run-up count assumes."""
    min_runup_steps: int = 2
    """Fewest run-up touchdowns of the automatic count."""
    goal_steps: int = 4
    platform_policy_tolerance_m: float = 0.05
    """On a platform, eq. 6g holds sideways and within this band along x."""
    """Touchdowns on the goal platform; the plan ends at the last one."""
    swing_height_m: float = 0.10
    """Apex of the swing foot's path above the straight line from lift-off to touchdown."""
    foot_margin_m: float = 0.01
    """A platform foothold keeps the whole line foot this far inside the platform edges; every
    foothold keeps this lateral margin to the stone's side edges."""
    joint_margin_rad: float = 1e-3
    """The plan keeps q this far inside q_min/q_max, so IPOPT's bound relaxation (1e-8) never puts
    a joint a hair outside its range for the controllers' IK checks."""
    max_angle_rad: float = 0.3
    """Bound on |roll|, |pitch|, |yaw| (the model's small-angle assumption)."""
    speed_tolerance: float = 0.25
    """Feasibility check: step lengths within speed (1 -+ tol) * 5 dt bounds are considered coverable."""
    max_step_m: float = 0.5
    """Feasibility check: longest foothold-to-foothold distance (leg reach)."""
    max_step_height_m: float = 0.10
    """Feasibility check: largest height change between consecutive footholds."""
    w_speed: float = 1.0
    w_force: float = 1e-5
    w_moment: float = 1e-3
    w_omega: float = 1e-2
    w_lateral_speed: float = 1e-1
    w_vertical_speed: float = 1e-1
    w_lateral_position: float = 1.0
    w_height: float = 10.0
    w_period_change: float = 1e3
    w_attitude: float = 20.0
    speed_ramp_steps: int = 4
    """Steps over which the speed reference of the cost ramps from 0 to ``speed_mps`` (by knot)."""
    ipopt_tol: float = 1e-6
    """IPOPT's ``tol`` (scaled NLP error)."""
    constr_viol_tol: float = 1e-6
    """IPOPT's ``constr_viol_tol`` (absolute constraint violation) [m, rad, m/s ...]."""
    max_iter: int = 500
    """IPOPT iteration limit."""
    max_wall_time_s: float = 120.0
    """IPOPT wall-clock limit."""
    first_stance_leg: int = 0
    """Stance foot of the first step: 0 = left (the right foot steps first), 1 = right."""

    @property
    def stone_offset_m(self) -> float:
        """Where a stepping stone's centre is relative to the foot_center on it, along x [m]."""
        if self.stone_foot_offset_m is None:
            return 0.5 * (self.toe_m - self.heel_m)
        return self.stone_foot_offset_m

    def __post_init__(self) -> None:
        def bad(name: str, rule: str) -> ConfigError:
            return ConfigError(f"TrajOptOptions: '{name}' must be {rule} (got {getattr(self, name)})")

        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool):
                raise bad(f.name, "a number")
            if isinstance(value, float) and not math.isfinite(value):
                raise bad(f.name, "finite")
        positive = (
            "speed_mps", "mu", "fz_max_n", "toe_m", "heel_m", "dt_min_s", "runup_step_m",
            "max_angle_rad", "max_step_m", "ipopt_tol", "constr_viol_tol", "max_wall_time_s",
        )
        for name in positive:
            if not getattr(self, name) > 0.0:
                raise bad(name, "> 0")
        nonneg = (
            "yaw_moment_arm_m", "joint_margin_rad", "swing_height_m", "foot_margin_m", "speed_tolerance",
            "max_step_height_m", "platform_policy_tolerance_m",
            "w_speed", "w_force", "w_moment", "w_omega", "w_lateral_speed",
            "w_vertical_speed", "w_lateral_position", "w_height",
            "w_period_change", "w_attitude",
        )
        for name in nonneg:
            if not getattr(self, name) >= 0.0:
                raise bad(name, ">= 0")
        if self.dt_max_s < self.dt_min_s:
            raise bad("dt_max_s", f">= dt_min_s = {self.dt_min_s}")
        if self.stone_foot_offset_m is not None and not -self.heel_m < self.stone_foot_offset_m < self.toe_m:
            raise bad("stone_foot_offset_m", f"inside the foot, in (-{self.heel_m}, {self.toe_m})")
        if self.speed_mps > 3.0:
            raise bad("speed_mps", "<= 3.0 (beyond the model's reach)")
        if self.max_angle_rad > 1.0:
            raise bad("max_angle_rad", "<= 1.0 (the model assumes small angles)")
        if self.speed_tolerance >= 1.0:
            raise bad("speed_tolerance", "< 1")
        for name in ("runup_steps", "min_runup_steps", "goal_steps", "max_iter", "speed_ramp_steps"):
            value = getattr(self, name)
            if value is None and name == "runup_steps":
                continue
            if not isinstance(value, int):
                raise bad(name, "an integer")
        if self.runup_steps is not None and self.runup_steps < 1:
            raise bad("runup_steps", ">= 1 or None")
        if self.min_runup_steps < 1:
            raise bad("min_runup_steps", ">= 1")
        if self.goal_steps < 1:
            raise bad("goal_steps", ">= 1")
        if self.max_iter < 1:
            raise bad("max_iter", ">= 1")
        if self.first_stance_leg not in (0, 1):
            raise bad("first_stance_leg", "0 or 1")


# ============================================================================ gait layout
@dataclass(frozen=True)
class GaitLayout:
    """How many steps land where; with the options it fixes the NLP's structure.

    Footholds P_0..P_S (P_l is the stance of step l, P_S the final touchdown): P_0 is the initial
    stance on the start platform, P_1..P_R are the run-up touchdowns, then one per stepping stone,
    then ``n_goal`` on the goal platform.
    """

    n_runup: int
    n_stones: int
    n_goal: int
    first_stance_leg: int = 0

    @property
    def n_steps(self) -> int:
        return self.n_runup + self.n_stones + self.n_goal

    @property
    def n_intervals(self) -> int:
        return KNOTS_PER_STEP * self.n_steps

    def stance_leg(self, step: int) -> int:
        return (self.first_stance_leg + step) % 2

    def foothold_kind(self, j: int) -> str:
        """'start', 'stone' or 'goal' for foothold P_j, j = 0..S."""
        if j <= self.n_runup:
            return "start"
        if j <= self.n_runup + self.n_stones:
            return "stone"
        return "goal"

    def foothold_stone(self, j: int, n_terrain_stones: int) -> int:
        """Index into ``Terrain.stones`` of the stone under foothold P_j."""
        kind = self.foothold_kind(j)
        if kind == "start":
            return 0
        if kind == "stone":
            return j - self.n_runup
        return n_terrain_stones - 1


def gait_layout(terrain: Terrain, options: TrajOptOptions) -> GaitLayout:
    """Number of run-up and goal steps for a course (see ``TrajOptOptions.runup_steps``)."""
    stones = terrain.stepping_stones
    if options.runup_steps is not None:
        n_runup = options.runup_steps
    else:
        first_x = stones[0].x if stones else terrain.goal.x_min + options.heel_m
        distance = first_x - terrain.start_foot_x
        n_runup = max(options.min_runup_steps, math.ceil(distance / options.runup_step_m) - 1)
    return GaitLayout(n_runup, len(stones), options.goal_steps, options.first_stance_leg)


# ============================================================================ symbolic model
def _rot(axis: int, angle: ca.SX) -> ca.SX:
    c, s = ca.cos(angle), ca.sin(angle)
    if axis == 0:
        return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))
    if axis == 1:
        return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


def euler_zyx_sx(rpy: ca.SX) -> ca.SX:
    """R = Rz(yaw) Ry(pitch) Rx(roll), as :func:`afmpc.dynamics.euler_zyx_matrix`."""
    return _rot(2, rpy[2]) @ _rot(1, rpy[1]) @ _rot(0, rpy[0])


def discrete_step(
    x: ca.SX, u: ca.SX, p_feet: ca.SX, dt: ca.SX, params: SrbParams
) -> ca.SX:
    """x[k+1] (12,) of the ZOH-discretized eq. 1-3: symbolic twin of ``discrete_step_matrices``.

    ``p_feet`` is (6,) = [p_L; p_R]. The block matrix [A B; 0 0] dt of the augmented model is
    nilpotent of order 3 (u -> omega -> Theta, g/u -> pdot_c -> p_c), so the exact exponential is
    I + Z + Z^2/2 and the step reads, with alpha = I_G^-1 tau and a = sum F / m + g:
    Theta+ = Theta + Rz^T (omega dt + alpha dt^2/2), p+ = p + pdot dt + a dt^2/2,
    omega+ = omega + alpha dt, pdot+ = pdot + a dt.
    """
    yaw = x[THETA][2]
    p_c = x[P_C]
    Rz = _rot(2, yaw)
    I_inv = Rz @ ca.DM(np.linalg.inv(params.inertia_body)) @ Rz.T
    Lw = Rz @ ca.DM(L_SELECT)
    torque = ca.SX.zeros(3)
    force = ca.SX.zeros(3)
    for n in range(2):
        f = u[force_index(n)]
        force += f
        torque += ca.cross(p_feet[3 * n : 3 * n + 3] - p_c, f) + Lw @ u[moment_index(n)]
    alpha = I_inv @ torque
    acc = force / params.mass_kg + ca.DM(params.gravity)
    omega = x[OMEGA]
    v = x[V_C]
    return ca.vertcat(
        x[THETA] + Rz.T @ (omega * dt + alpha * (dt**2 / 2)),
        p_c + v * dt + acc * (dt**2 / 2),
        omega + alpha * dt,
        v + acc * dt,
    )


def discrete_step_function(params: SrbParams | None = None) -> ca.Function:
    """:func:`discrete_step` as a CasADi Function (x (12), u (10), p_feet (6), dt) -> x_next (12)."""
    params = params if params is not None else SrbParams()
    x, u, p_feet, dt = ca.SX.sym("x", NX), ca.SX.sym("u", NU), ca.SX.sym("p_feet", 6), ca.SX.sym("dt")
    return ca.Function(
        "srb_step", [x, u, p_feet, dt], [discrete_step(x, u, p_feet, dt, params)],
        ["x", "u", "p_feet", "dt"], ["x_next"],
    )


class LegKinematics:
    """Symbolic forward kinematics of one leg, built from ``RobotModel`` (never hard-coded).

    :meth:`function` is a CasADi Function (rpy (3), p_c (3), q_leg (5)) -> (p_sole (3), foot x axis
    (3), p_hip (3), J_lin (3x5), J_ang (3x5)), all in the world frame; J maps q_leg rates to the
    sole's linear and the foot's angular velocity with the trunk held still (the leg columns of
    Pinocchio's LOCAL_WORLD_ALIGNED frame Jacobian).
    """

    def __init__(self, model: RobotModel, leg: int) -> None:
        pm = model.pin_model
        chain = model.leg_chains[leg]
        self.leg = leg
        self.offsets = [np.asarray(getattr(chain, j)) for j in LEG_JOINTS]
        self.sole = np.asarray(chain.sole)
        self.axes = []
        for j in LEG_JOINTS:
            shortname = pm.joints[pm.getJointId(f"{LEGS[leg]}_{j}")].shortname()
            if shortname not in _AXES:
                raise ValueError(f"joint {LEGS[leg]}_{j}: unsupported joint type {shortname}")
            self.axes.append(_AXES[shortname])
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
        for i in range(N_LEG):
            if i > 0:
                p = p + Rj @ ca.DM(self.offsets[i])
            Rj = Rj @ _rot(self.axes[i], q[i])
            axes_world.append(R @ Rj[:, self.axes[i]])  # the joint axis is fixed in its own frame
            if i == 1:
                p_hip = p_c + R @ (p + Rj @ ca.DM(self.hip_site))
        p_sole = p_c + R @ (p + Rj @ ca.DM(self.sole))
        foot_axis = R @ Rj[:, 0]
        J_lin = ca.jacobian(p_sole, q)
        J_ang = ca.horzcat(*axes_world)
        return ca.Function(
            f"leg_fk_{LEGS[self.leg]}",
            [rpy, p_c, q],
            [p_sole, foot_axis, p_hip, J_lin, J_ang],
            ["rpy", "p_c", "q"],
            ["p_sole", "foot_axis", "p_hip", "J_lin", "J_ang"],
        )


# ============================================================================ the NLP
@dataclass
class _Index:
    """Where each block of the decision vector w lives (all column-major CasADi reshapes)."""

    n_knots: int
    n_steps: int

    def __post_init__(self) -> None:
        n = self.n_knots
        self.x = 0
        self.p_foot = self.x + NX * n
        self.q = self.p_foot + 6 * n
        self.u = self.q + 10 * n
        self.dt = self.u + NU * (n - 1)
        self.size = self.dt + self.n_steps

    def unpack(self, w: np.ndarray) -> dict[str, np.ndarray]:
        n = self.n_knots
        return {
            "x": w[self.x : self.p_foot].reshape(n, NX),
            "p_foot": w[self.p_foot : self.q].reshape(n, 2, 3),
            "q": w[self.q : self.u].reshape(n, 10),
            "u": w[self.u : self.dt].reshape(n - 1, NU),
            "step_dt": w[self.dt : self.size].copy(),
        }

    def pack(self, x, p_foot, q, u, step_dt) -> np.ndarray:
        return np.concatenate(
            [np.ravel(x), np.ravel(p_foot), np.ravel(q), np.ravel(u), np.ravel(step_dt)]
        )


class TrajOptProblem:
    """The NLP for one gait layout and one set of options, built once, solved for many courses.

    Build with ``TrajOptProblem(layout, options, model)``, then :meth:`solve` a course. Course data
    (start state, foothold bounds, platform heights) only sets variable bounds and the initial guess.
    """

    def __init__(
        self,
        layout: GaitLayout,
        options: TrajOptOptions = TrajOptOptions(),
        model: RobotModel | None = None,
        params: SrbParams | None = None,
    ) -> None:
        t0 = time.perf_counter()
        self.layout = layout
        self.options = options
        self.model = model if model is not None else _default_model()
        self.params = params if params is not None else SrbParams(mass_kg=self.model.mass_kg)
        self.legs = tuple(LegKinematics(self.model, n) for n in range(2))
        self.n_steps = layout.n_steps
        self.n_knots = layout.n_intervals + 1
        self.index = _Index(self.n_knots, self.n_steps)
        q_pin = self.model.standing_configuration()
        #: Nominal standing foot positions relative to the trunk CoM (2, 3).
        self.model.update(q_pin)
        self.foot_offset = self.model.foot_positions()
        self._build()
        self.build_time_s = time.perf_counter() - t0

    # ------------------------------------------------------------------ build
    def _knot_function(self) -> ca.Function:
        """Per knot: kinematics (eq. 6e) residuals (10), the state's cost terms, both hips (6)."""
        o = self.options
        x, pf, q = ca.SX.sym("x", NX), ca.SX.sym("p_feet", 6), ca.SX.sym("q", 10)
        y_ref, z_ref, v_ref = ca.SX.sym("y_ref"), ca.SX.sym("z_ref"), ca.SX.sym("v_ref")
        g, hips = [], []
        for n in range(2):
            p_sole, axis, p_hip, _, _ = self.legs[n].function(
                x[THETA], x[P_C], q[5 * n : 5 * n + 5]
            )
            # the joints put the sole at the foot position, the foot level and heading +x
            g += [p_sole - pf[3 * n : 3 * n + 3], axis[1:3]]
            hips.append(p_hip)
        v = x[V_C]
        cost = (
            o.w_speed * (v[0] - v_ref) ** 2
            + o.w_attitude * ca.sumsqr(x[THETA])
            + o.w_lateral_speed * v[1] ** 2
            + o.w_vertical_speed * v[2] ** 2
            + o.w_omega * ca.sumsqr(x[OMEGA])
            + o.w_lateral_position * (x[P_C][1] - y_ref) ** 2
            + o.w_height * (x[P_C][2] - z_ref) ** 2
        )
        return ca.Function(
            "knot", [x, pf, q, y_ref, z_ref, v_ref], [ca.vertcat(*g), cost, ca.vertcat(*hips)]
        )

    def _interval_function(
        self, s: int, on_stone: bool = False
    ) -> tuple[ca.Function, np.ndarray, np.ndarray]:
        """Per interval with stance foot ``s``: dynamics defect (12), friction pyramid (4),
        line-foot moments (4), stance-leg torques (5) with their bounds, and the input's cost.

        ``on_stone``: the stance foot stands on a stepping stone with its middle on the stone's centre:
        the centre of pressure stays within ``stone_cop_half_m`` of it, and the moment cost is about it.
        """
        o = self.options
        d_min, d_max, d_ref = -o.heel_m, o.toe_m, 0.0
        if on_stone and o.stone_cop_half_m is not None:
            d_ref = o.stone_offset_m
            d_min, d_max = d_ref - o.stone_cop_half_m, d_ref + o.stone_cop_half_m
        x, x_next = ca.SX.sym("x", NX), ca.SX.sym("x_next", NX)
        pf, q, u, dt = ca.SX.sym("p_feet", 6), ca.SX.sym("q", 10), ca.SX.sym("u", NU), ca.SX.sym("dt")
        f, m = u[force_index(s)], u[moment_index(s)]
        fz = f[2]
        mz_max = o.mu * o.yaw_moment_arm_m
        _, _, _, J_lin, J_ang = self.legs[s].function(x[THETA], x[P_C], q[5 * s : 5 * s + 5])
        Lw = _rot(2, x[THETA][2]) @ ca.DM(L_SELECT)
        tau = J_lin.T @ f + J_ang.T @ (Lw @ m)
        tau_max = self.model.tau_max[5 * s : 5 * s + 5]
        g = ca.vertcat(
            # eq. 1-3 discretized with this interval's dt (multiple-shooting defect)
            x_next - discrete_step(x, u, pf, dt, self.params),
            # friction pyramid (9b); F_z's bounds are variable bounds
            f[0] - o.mu * fz, -f[0] - o.mu * fz, f[1] - o.mu * fz, -f[1] - o.mu * fz,
            # line foot: centre of pressure on the sole, torsional friction
            -m[0] - d_max * fz, m[0] + d_min * fz, m[1] - mz_max * fz, -m[1] - mz_max * fz,
            # eq. 6f: joint torques of the stance leg
            tau,
        )
        lo = np.r_[np.zeros(NX), np.full(8, -np.inf), -tau_max]
        hi = np.r_[np.zeros(NX), np.zeros(8), tau_max]
        # M_y + d_ref F_z: the pitching moment about the point d_ref (the stone's centre on a stone)
        cost = o.w_force * ca.sumsqr(f) + o.w_moment * ((m[0] + d_ref * fz) ** 2 + m[1] ** 2)
        name = f"interval_{LEGS[s]}" + ("_stone" if on_stone else "")
        fn = ca.Function(name, [x, x_next, pf, q, u, dt], [g, cost])
        return fn, lo, hi

    def _build(self) -> None:
        o, lay = self.options, self.layout
        N, S, K = lay.n_intervals, self.n_steps, KNOTS_PER_STEP
        idx = self.index
        # One SX graph (the mapped per-knot functions are inlined): IPOPT then evaluates plain SX
        # derivatives. Measured on 4 stones: SX builds in 1.1 s and solves in 0.25 s; an MX graph of
        # the same mapped functions builds in 0.24 s but solves in 0.94 s (MX Hessian evaluation),
        # and the build is paid once per gait layout (see ``build_problem``).
        w = ca.SX.sym("w", idx.size)
        X = ca.reshape(w[idx.x : idx.p_foot], NX, N + 1)
        PF = ca.reshape(w[idx.p_foot : idx.q], 6, N + 1)
        Q = ca.reshape(w[idx.q : idx.u], 10, N + 1)
        U = ca.reshape(w[idx.u : idx.dt], NU, N)
        DT = w[idx.dt : idx.size]
        # parameters: the course's lateral line (the start platform's centre) and, per knot, the
        # nominal CoM height over the stance foot's surface (see ``references``)
        ref = ca.SX.sym("ref", 1 + 2 * (N + 1))

        g: list = []
        lbg: list[np.ndarray] = []
        ubg: list[np.ndarray] = []

        def add(expr, lo, hi) -> None:
            g.append(expr)
            m = expr.shape[0]
            lbg.append(np.broadcast_to(np.asarray(lo, float), (m,)).copy())
            ubg.append(np.broadcast_to(np.asarray(hi, float), (m,)).copy())

        knot = self._knot_function().map(N + 1)
        g_knot, c_knot, hips = knot(
            X, PF, Q, ca.repmat(ref[0], 1, N + 1), ref[1 : N + 2].T, ref[N + 2 :].T
        )
        add(ca.vec(g_knot), 0.0, 0.0)
        cost = ca.sum2(c_knot)

        dt_k = ca.vertcat(*[DT[k // K] for k in range(N)]).T  # (1, N): the step's dt per interval
        for s, on_stone in ((0, False), (1, False), (0, True), (1, True)):
            cols = [
                k for k in range(N)
                if lay.stance_leg(k // K) == s and (lay.foothold_kind(k // K) == "stone") == on_stone
            ]
            if not cols:
                continue
            fn, lo, hi = self._interval_function(s, on_stone)
            cols1 = [k + 1 for k in cols]
            g_int, c_int = fn.map(len(cols))(
                X[:, cols], X[:, cols1], PF[:, cols], Q[:, cols], U[:, cols], dt_k[:, cols]
            )
            add(ca.vec(g_int), np.tile(lo, len(cols)), np.tile(hi, len(cols)))
            cost += ca.sum2(c_int)

        for l in range(S):
            s = lay.stance_leg(l)
            sw = 1 - s
            if l > 0:
                cost += o.w_period_change * (DT[l] - DT[l - 1]) ** 2
            # the stance foot stays put
            ks = range(K * l + 1, K * l + K + 1)
            add(ca.vec(PF[3 * s : 3 * s + 3, ks] - ca.repmat(PF[3 * s : 3 * s + 3, K * l], 1, K)),
                0.0, 0.0)
            # the swing foot follows a fixed-shape arc from lift-off (knot Kl) to touchdown
            p_lo = PF[3 * sw : 3 * sw + 3, K * l]
            p_td = PF[3 * sw : 3 * sw + 3, K * (l + 1)]
            for j in range(1, K):
                r = j / K
                lift = ca.DM([0.0, 0.0, 4 * o.swing_height_m * r * (1 - r)])
                add(PF[3 * sw : 3 * sw + 3, K * l + j] - ((1 - r) * p_lo + r * p_td + lift), 0, 0)

        # eq. 6g at every touchdown (footholds P_l, l >= 1, land at knot K l), on the platforms too,
        # where along x it holds within a band. With the platform footholds left free the optimum
        # walked the run-up with crossed feet on the centre line and put each foot under the body,
        # so that it lifted off 0.3 m behind the hip with the knee straight, where the swing leg
        # cannot follow; held exactly along x, the run-up's speed jumped between two knots.
        for l in range(1, S + 1):
            k = K * l
            n = lay.stance_leg(l)
            t_stance = K * DT[min(l, S - 1)]
            p_hip = hips[3 * n : 3 * n + 2, k]
            v = X[9:11, k]
            residual = PF[3 * n : 3 * n + 2, k] - p_hip - (t_stance / 2) * v
            if lay.foothold_kind(l) == "stone":
                add(residual, 0.0, 0.0)
            else:  # a platform: sideways exact, along x within a band (the run-up accelerates)
                tol = o.platform_policy_tolerance_m
                add(residual, [-tol, 0.0], [tol, 0.0])

        self._g_lb = np.concatenate(lbg)
        self._g_ub = np.concatenate(ubg)
        nlp = {"x": w, "p": ref, "f": cost, "g": ca.vertcat(*g)}
        ipopt = {
            "print_level": 0,
            "sb": "yes",
            "linear_solver": "mumps",
            "tol": o.ipopt_tol,
            "constr_viol_tol": o.constr_viol_tol,
            "max_iter": o.max_iter,
            "max_wall_time": o.max_wall_time_s,
            "mu_strategy": "adaptive",
        }
        self.solver = ca.nlpsol("trajopt", "ipopt", nlp, {"ipopt": ipopt, "print_time": False})
        self.n_constraints = int(self._g_lb.size)

    # ------------------------------------------------------------------ course-dependent data
    def foothold_bounds(self, terrain: Terrain) -> tuple[np.ndarray, np.ndarray]:
        """Bounds (S + 1, 2, 3) of the footholds P_0..P_S [m]: per foothold, the stance foot's box."""
        o, lay = self.options, self.layout
        S = self.n_steps
        lo = np.zeros((S + 1, 3))
        hi = np.zeros((S + 1, 3))
        n_all = len(terrain.stones)
        for j in range(S + 1):
            stone = terrain.stones[lay.foothold_stone(j, n_all)]
            kind = lay.foothold_kind(j)
            if kind == "stone":
                # The line foot reaches 0.08 m ahead of foot_center and 0.04 m behind: centring the
                # foot's middle, not its ankle, on the stone keeps the toe off the next stone.
                lo[j, 0] = hi[j, 0] = stone.x - o.stone_offset_m
            else:
                lo[j, 0] = stone.x_min + o.heel_m + o.foot_margin_m
                hi[j, 0] = stone.x_max - o.toe_m - o.foot_margin_m
            half_y = 0.5 * stone.size_y - o.foot_margin_m
            lo[j, 1], hi[j, 1] = stone.y - half_y, stone.y + half_y
            lo[j, 2] = hi[j, 2] = stone.top
        lo[0, 0] = hi[0, 0] = terrain.start_foot_x  # the initial stance is given
        return lo, hi

    def references(self, terrain: Terrain) -> np.ndarray:
        """Cost parameters: [y_ref, z_ref (N+1), v_ref (N+1)]: the course's lateral line, the nominal
        CoM height above the surface of each knot's stance foothold, and the ramped speed."""
        lay, K = self.layout, KNOTS_PER_STEP
        h = -self.foot_offset[:, 2].mean()
        n_all = len(terrain.stones)
        z = [terrain.stones[lay.foothold_stone(k // K, n_all)].top + h for k in range(lay.n_intervals + 1)]
        ramp_knots = max(K * self.options.speed_ramp_steps, 1)
        v = self.options.speed_mps * np.minimum(np.arange(lay.n_intervals + 1) / ramp_knots, 1.0)
        return np.concatenate([[terrain.start.y], z, v])

    def initial_state(self, terrain: Terrain) -> tuple[np.ndarray, np.ndarray]:
        """Standing at rest: x0 (12,) and the two feet (2, 3) at ``terrain.start_foot_x``."""
        feet = self.foot_offset.copy()
        feet[:, 0] = terrain.start_foot_x
        feet[:, 2] = terrain.start.top
        x0 = np.zeros(NX)
        x0[P_C] = [
            terrain.start_foot_x - self.foot_offset[:, 0].mean(),
            -self.foot_offset[:, 1].mean(),
            terrain.start.top - self.foot_offset[:, 2].mean(),
        ]
        return x0, feet

    def bounds(self, terrain: Terrain) -> tuple[np.ndarray, np.ndarray]:
        """Variable bounds (lbx, ubx) for a (nominal) course."""
        o, lay, idx = self.options, self.layout, self.index
        N, S, K = lay.n_intervals, self.n_steps, KNOTS_PER_STEP
        inf = np.inf
        x_lo = np.full((N + 1, NX), -inf)
        x_hi = np.full((N + 1, NX), inf)
        x_lo[:, THETA], x_hi[:, THETA] = -o.max_angle_rad, o.max_angle_rad
        x0, feet0 = self.initial_state(terrain)
        x_lo[0], x_hi[0] = x0, x0
        # end condition: at the commanded speed, level and not turning, no vertical speed
        x_lo[N, V_C][[0, 2]] = x_hi[N, V_C][[0, 2]] = [o.speed_mps, 0.0]
        x_lo[N, THETA], x_hi[N, THETA] = 0.0, 0.0
        x_lo[N, OMEGA], x_hi[N, OMEGA] = 0.0, 0.0

        pf_lo = np.full((N + 1, 2, 3), -inf)
        pf_hi = np.full((N + 1, 2, 3), inf)
        P_lo, P_hi = self.foothold_bounds(terrain)
        pf_lo[0], pf_hi[0] = feet0, feet0
        for l in range(1, S + 1):
            n = lay.stance_leg(l)
            pf_lo[K * l, n], pf_hi[K * l, n] = P_lo[l], P_hi[l]

        q_lo = np.tile(self.model.q_min + o.joint_margin_rad, (N + 1, 1))
        q_hi = np.tile(self.model.q_max - o.joint_margin_rad, (N + 1, 1))

        u_lo = np.zeros((N, NU))
        u_hi = np.zeros((N, NU))
        for l in range(S):
            s = lay.stance_leg(l)
            rows = slice(K * l, K * l + K)
            fi, mi = force_index(s), moment_index(s)
            u_lo[rows, fi] = [-inf, -inf, 0.0]
            u_hi[rows, fi] = [inf, inf, o.fz_max_n]
            u_lo[rows, mi], u_hi[rows, mi] = -inf, inf
        dt_lo = np.full(S, o.dt_min_s)
        dt_hi = np.full(S, o.dt_max_s)
        lbx = idx.pack(x_lo, pf_lo, q_lo, u_lo, dt_lo)
        ubx = idx.pack(x_hi, pf_hi, q_hi, u_hi, dt_hi)
        return lbx, ubx

    def initial_guess(self, terrain: Terrain) -> np.ndarray:
        """A guess that is close in shape: footholds spread over the run-up, periods = gap / speed,
        the CoM over each stance foot at mid-stance, m g on the stance foot, q from ``leg_ik``."""
        o, lay, idx = self.options, self.layout, self.index
        N, S, K = lay.n_intervals, self.n_steps, KNOTS_PER_STEP
        P_lo, P_hi = self.foothold_bounds(terrain)
        x0, feet0 = self.initial_state(terrain)
        # foothold x: run-up evenly spread up to the first stone, stones fixed, goal at mean steps
        P = 0.5 * (P_lo + P_hi)
        first_target = P_lo[lay.n_runup + 1, 0]
        for j in range(lay.n_runup + 1):
            P[j, 0] = terrain.start_foot_x + (first_target - terrain.start_foot_x) * j / (
                lay.n_runup + 1
            )
        step_guess = o.speed_mps * K * 0.5 * (o.dt_min_s + o.dt_max_s)
        for j in range(lay.n_runup + lay.n_stones + 1, S + 1):
            P[j, 0] = max(P[j - 1, 0] + step_guess, P_lo[j, 0])
        for j in range(S + 1):
            n = lay.stance_leg(j)
            P[j, 1] = self.foot_offset[n, 1] + x0[P_C][1]
        P = np.clip(P, P_lo, P_hi)
        # periods: gap / speed with a speed ramp over the run-up
        T = np.empty(S)
        for l in range(S):
            v = o.speed_mps * min(1.0, (l + 1) / max(lay.n_runup, 1))
            T[l] = np.clip((P[l + 1, 0] - P[l, 0]) / v, K * o.dt_min_s, K * o.dt_max_s)
        step_dt = T / K
        t = np.concatenate([[0.0], np.cumsum(np.repeat(step_dt, K))])
        # CoM x through the stance foot at mid-stance; z at nominal height over the foothold
        off = -self.foot_offset[:, 0].mean()
        t_mid = np.array([t[K * l] + 0.5 * T[l] for l in range(S)])
        anchors_t = np.concatenate([[0.0], t_mid[1:], [t[-1]]])
        anchors_x = np.concatenate(
            [[x0[P_C][0]], P[1:S, 0] + off, [P[S, 0] + off - 0.5 * o.speed_mps * T[-1]]]
        )
        x = np.zeros((N + 1, NX))
        x[:, 3] = np.interp(t, anchors_t, anchors_x)
        x[:, 4] = x0[4]
        x[:, 5] = x0[5]
        x[1:, 9] = np.diff(x[:, 3]) / np.diff(t)
        x[0, 9] = 0.0
        x[N, 9] = o.speed_mps
        # feet: stance held, swing along the same arc as the constraint
        p_foot = np.zeros((N + 1, 2, 3))
        p_foot[0] = feet0
        prev = feet0.copy()  # last foothold of each foot
        for l in range(S):
            s = lay.stance_leg(l)
            sw = 1 - s
            stance = P[l] if l > 0 else feet0[s]
            target = P[l + 1]
            for j in range(K + 1):
                k = K * l + j
                r = j / K
                p_foot[k, s] = stance
                arc = (1 - r) * prev[sw] + r * target
                arc[2] += 4 * o.swing_height_m * r * (1 - r)
                p_foot[k, sw] = arc
            prev[s] = stance
            prev[sw] = target
        u = np.zeros((N, NU))
        for l in range(S):
            s = lay.stance_leg(l)
            u[K * l : K * l + K, force_index(s)] = [0.0, 0.0, -self.params.mass_kg * self.params.gravity[2]]
        q = np.tile(self.model.nominal_q(), (N + 1, 1))
        for k in range(N + 1):
            for n in range(2):
                # out of reach: keep the nominal angles, IPOPT only needs a rough start
                with contextlib.suppress(IKError):
                    q[k, 5 * n : 5 * n + 5] = self.model.leg_ik(
                        n, p_foot[k, n] - x[k, P_C], check_limits=False
                    )
        q = np.clip(q, self.model.q_min, self.model.q_max)
        return idx.pack(x, p_foot, q, u, step_dt)

    # ------------------------------------------------------------------ solve
    def solve(self, terrain: Terrain, course: Terrain | None = None) -> Plan:
        """Solve for a nominal map ``terrain``; ``course`` (default: ``terrain``) is stored in the
        plan as the terrain file's contents. Raises :class:`SolverError` if IPOPT fails."""
        check_feasibility(terrain, self.options, self.layout)
        lbx, ubx = self.bounds(terrain)
        w0 = np.clip(self.initial_guess(terrain), lbx, ubx)
        t0 = time.perf_counter()
        sol = self.solver(
            x0=w0, p=self.references(terrain), lbx=lbx, ubx=ubx, lbg=self._g_lb, ubg=self._g_ub
        )
        solve_time = time.perf_counter() - t0
        stats = self.solver.stats()
        w = np.asarray(sol["x"]).ravel()
        gval = np.asarray(sol["g"]).ravel()
        viol = max(
            float(np.max(np.maximum(self._g_lb - gval, gval - self._g_ub), initial=0.0)),
            float(np.max(np.maximum(lbx - w, w - ubx), initial=0.0)),
        )
        report = SolverReport(
            solver="ipopt",
            status=str(stats.get("return_status", "unknown")),
            success=bool(stats.get("success", False)),
            iterations=int(stats.get("iter_count", -1)),
            solve_time_s=solve_time,
            build_time_s=self.build_time_s,
            max_violation=viol,
            cost=float(sol["f"]),
        )
        if not report.success:
            raise SolverError(
                "ipopt",
                report.status,
                f"{report.iterations} iterations, worst constraint violation {viol:.2e}",
            )
        return self._to_plan(w, course if course is not None else terrain, report)

    def _to_plan(self, w: np.ndarray, course: Terrain, report: SolverReport) -> Plan:
        lay, K = self.layout, KNOTS_PER_STEP
        N, S = lay.n_intervals, self.n_steps
        v = self.index.unpack(w)
        dt = np.repeat(v["step_dt"], K)
        t = np.concatenate([[0.0], np.cumsum(dt)])
        contact = np.zeros((N + 1, 2), dtype=np.int8)
        for l in range(S + 1):
            contact[K * l : K * l + K, lay.stance_leg(l)] = 1
        n_all = len(course.stones)
        return Plan(
            t=t,
            dt=dt,
            x=v["x"].copy(),
            p_foot=v["p_foot"].copy(),
            q=v["q"].copy(),
            u=v["u"].copy(),
            contact=contact,
            step_dt=v["step_dt"],
            step_stance=np.array([lay.stance_leg(l) for l in range(S)], dtype=np.int64),
            step_stone=np.array(
                [lay.foothold_stone(l, n_all) for l in range(S + 1)], dtype=np.int64
            ),
            mass_kg=float(self.params.mass_kg),
            inertia=np.array(self.params.inertia_body, float),
            gravity=np.array(self.params.gravity, float),
            speed_mps=float(self.options.speed_mps),
            terrain_json=json.dumps(course.to_dict()),
            report=report,
        )


# ============================================================================ checks and entry
def check_feasibility(terrain: Terrain, options: TrajOptOptions, layout: GaitLayout) -> None:
    """Refuse, before solving, a (nominal) course no period in the dt bounds can cross at the speed.

    Between two stepping stones both footholds are fixed and both obey the foot-placement rule
    (6g), so the step is about pdot_x * 5 dt long. The rule is conservative (it refuses only what is
    clearly out of reach): that distance must lie in [(1 - tol) v 5 dt_min, min((1 + tol) v 5
    dt_max, max_step_m)], tol = ``speed_tolerance`` (the speed may deviate from the command). A
    platform foothold is free (anywhere on the platform, not bound to the rule), so the step off
    the start platform's usable front edge and the step onto the goal's usable rear edge only need
    to be within the leg's reach, ``max_step_m``. Consecutive footholds may differ in height by at
    most ``max_step_height_m``.
    """
    o = options
    v = o.speed_mps
    lo = (1.0 - o.speed_tolerance) * v * KNOTS_PER_STEP * o.dt_min_s
    hi = min((1.0 + o.speed_tolerance) * v * KNOTS_PER_STEP * o.dt_max_s, o.max_step_m)
    stones = terrain.stones
    start, goal = terrain.start, terrain.goal
    start_front = start.x_max - o.toe_m - o.foot_margin_m
    goal_rear = goal.x_min + o.heel_m + o.foot_margin_m
    if start_front <= terrain.start_foot_x:
        raise InfeasiblePlanError(
            f"stone 0: the start platform ends {start.x_max - terrain.start_foot_x:.3f} m ahead of "
            f"the feet, no room for a run-up step"
        )
    if goal.x_max - o.toe_m - o.foot_margin_m < goal_rear:
        raise InfeasiblePlanError(
            f"stone {len(stones) - 1}: the goal platform ({goal.size_x:.3f} m) is shorter than a foot"
        )
    first_x = stones[1].x if len(stones) > 2 else goal_rear
    reach = o.max_step_m
    if first_x - start_front > reach:
        raise InfeasiblePlanError(
            f"stone 1: {first_x - start_front:.3f} m from the start platform's usable front edge, "
            f"more than the longest step {reach:.3f} m (max_step_m)"
        )
    for i in range(2, len(stones) - 1):
        gap = stones[i].x - stones[i - 1].x
        if not lo <= gap <= hi:
            why = "shorter" if gap < lo else "longer"
            limit = lo if gap < lo else hi
            raise InfeasiblePlanError(
                f"stone {i}: {gap:.3f} m from stone {i - 1}, {why} than any step "
                f"({limit:.3f} m) at {v:g} m/s with dt in [{o.dt_min_s:g}, {o.dt_max_s:g}] s"
            )
    if len(stones) > 2 and goal_rear - stones[-2].x > reach:
        raise InfeasiblePlanError(
            f"stone {len(stones) - 1}: the goal platform's usable rear edge is "
            f"{goal_rear - stones[-2].x:.3f} m from stone {len(stones) - 2}, more than the longest "
            f"step {reach:.3f} m (max_step_m)"
        )
    for i in range(1, len(stones)):
        dz = abs(stones[i].top - stones[i - 1].top)
        if dz > o.max_step_height_m:
            raise InfeasiblePlanError(
                f"stone {i}: {dz:.3f} m height change from stone {i - 1}, more than "
                f"{o.max_step_height_m:g} m"
            )
    if layout.n_stones != len(terrain.stepping_stones):
        raise ValueError("gait layout does not match the terrain")


_MODEL: RobotModel | None = None
_PROBLEMS: dict[tuple[GaitLayout, TrajOptOptions], TrajOptProblem] = {}


def _default_model() -> RobotModel:
    global _MODEL
    if _MODEL is None:
        _MODEL = RobotModel()
    return _MODEL


def build_problem(layout: GaitLayout, options: TrajOptOptions) -> TrajOptProblem:
    """The NLP for a layout, built on first use and cached (the default robot model)."""
    key = (layout, options)
    if key not in _PROBLEMS:
        _PROBLEMS[key] = TrajOptProblem(layout, options)
    return _PROBLEMS[key]


def plan_trajectory(terrain: Terrain, options: TrajOptOptions = TrajOptOptions()) -> Plan:
    """Plan a course: its nominal map, the feasibility check, the (cached) NLP, IPOPT.

    Args:
        terrain: the course as loaded from its file (perturbed stones); the planner only sees
            ``terrain.nominal()``, and the plan stores ``terrain`` itself.
        options: the optimization's parameters.

    Raises:
        InfeasiblePlanError: a gap no period in the dt bounds covers (names the stone).
        SolverError: IPOPT did not converge (its status).
    """
    nominal = terrain.nominal()
    layout = gait_layout(nominal, options)
    check_feasibility(nominal, options, layout)
    problem = build_problem(layout, options)
    return problem.solve(nominal, course=terrain)


__all__ = [
    "KNOTS_PER_STEP",
    "GaitLayout",
    "LegKinematics",
    "TrajOptOptions",
    "TrajOptProblem",
    "build_problem",
    "check_feasibility",
    "discrete_step",
    "discrete_step_function",
    "euler_zyx_sx",
    "gait_layout",
    "plan_trajectory",
]
