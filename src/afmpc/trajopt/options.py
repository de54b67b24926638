"""The trajectory optimization's parameters and the gait layout they fix with a course."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np

from afmpc.contact import DT_MIN_S, KNOTS_PER_STEP, MAX_STEP_LENGTH_M, MAX_STEP_PERIOD_S, ContactLimits
from afmpc.errors import ConfigError
from afmpc.terrain import NOMINAL_SIZE_X_M


@dataclass(frozen=True)
class TrajOptOptions:
    """Parameters of the trajectory optimization (SI units; defaults reproduce the paper's setup).

    Contact model: ``limits``, the same :class:`afmpc.contact.ContactLimits` the MPC and the WBC
    take (friction pyramid, f_min_n <= F_z <= f_max_n, the line foot's centre-of-pressure and
    yaw-moment rows); the planner imposes its :meth:`~afmpc.contact.ContactLimits.rows` and
    :meth:`~afmpc.contact.ContactLimits.bounds` on every stance interval. On a platform the centre of
    pressure stays within :meth:`~afmpc.contact.ContactLimits.cop_interval`; on a stepping stone
    within :meth:`~afmpc.contact.ContactLimits.stone_cop_interval` of the nominal stone (size
    ``nominal_stone_size_x_m``), and the moment cost is taken about the stone's centre. With the whole
    foot allowed and |M|^2 penalized about foot_center, the optimum put the centre of pressure at
    foot_center, 1.5 cm from the stone's rear edge and outside the tracker's range on every stone: the
    MPC sat on that bound and the robot fell behind the plan (8 courses: speed down to 0.3 m/s by the
    4th stone). The dt bounds (eq. 6h) are :data:`afmpc.contact.DT_MIN_S` and
    :data:`~afmpc.contact.DT_MAX_S`, as the gait's; each step's knot count and the footholds' stones
    come from the footstep selection (:mod:`afmpc.trajopt.footsteps`).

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
    * ``w_attitude`` |Theta|^2 and a speed reference that rises at the pendulum's largest
      acceleration (:func:`afmpc.trajopt.footsteps.speed_profile`, at the knots' estimated times):
      with a constant reference the optimum leaps from standstill to full speed in half a second,
      pitching and yawing the body by 0.3 rad (the bound), which the robot cannot follow.
    * ``w_period_change`` ((T_l - T_{l-1}) / 5)^2 per step, T_l = K_l dt_l (with five knots a step,
      (dt_l - dt_{l-1})^2): eq. 6g fixes about the sum of consecutive periods (the step between two
      stones is ~ pdot_x (T_{l-1} + T_l) / 2), leaving an alternating short/long mode nearly free;
      without it the optimum alternated 0.10 s and 0.25 s steps.

    Initial condition: standing at rest (zero velocities, level) with both feet at
    ``terrain.start_foot_x`` (nominal lateral stance) and the CoM at the nominal standing height and
    offset above them. End condition, at the final touchdown on the goal platform: pdot_x = the speed
    profile's there (the command unless the course is too short to reach it),
    pdot_z = 0, level (roll = pitch = yaw = 0) and omega = 0; pdot_y and the height stay free (a
    walking CoM sways laterally at every touchdown).
    """

    speed_mps: float = 1.5
    """Commanded forward speed pdot_x^ref."""
    limits: ContactLimits = field(default_factory=ContactLimits)
    """Contact limits of a stance foot, shared with the MPC and the WBC."""
    nominal_stone_size_x_m: float = NOMINAL_SIZE_X_M
    """Length of a stepping stone on the nominal map the planner sees (``Terrain.nominal``) [m]."""
    stone_foot_offset_m: float | None = None
    """A stepping stone's centre is this far ahead of the foot_center placed on it [m]; None: half
    the difference of toe and heel, the line foot's middle on the stone centre (0.02 m). Measured
    on 100 courses (seeds 2000-2099, earlier controller): 0.02 m 92 successes, 0.01 m 92, 0 m 89
    and 0.05 m/s faster (the ankle over the stone, the toe nearer the next one)."""
    stone_cop_share: float = 0.6
    """Share of a stepping stone's centre-of-pressure range (``limits.stone_cop_interval``, the one
    the MPC and the WBC keep to) the plan may use, about the stone's centre; the rest is left to the
    controller's feedback. With the whole range the plan braked on every stone with its centre of
    pressure on the range's front bound (0.5 m/s, seed 10700), so a robot a little fast had no
    ankle left to brake with and shortened its steps instead. Decided on seeds 10700-10759
    (optimized, platforms 0.6-1.6 m; 1.0 -> 0.6): 0.5 / 1.0 / 1.5 / 2.0 m/s 59 / 58 / 57 / 53 ->
    59 / 58 / 58 / 53 of 60, the robot at 0.5 m/s 0.65 -> 0.63 m/s; 0.3 on seed 10700 alone: 0.58
    m/s against 0.60 with 0.6 and 0.62 with 1.0. With ``TrackingConfig.no_faster_than_plan`` see
    there."""
    gravity_moment: bool = False
    """Add gravity's moment about p_c from the whole CoM's offset (the legs' weight, computed from
    each knot's q and held over the interval), as the MPC does (:func:`afmpc.dynamics.gravity_moment`).
    Off by default: measured on seeds 2000-2019 (``afmpc compare --modes optimized``) it gave 19/20
    successes as without it (another course failed: 2001 instead of 2003), while the dynamics then
    depend on q and the NLP took 1.8x as long to build and 1.2x to solve (seed 2001, 5 stones,
    both in one process); the MPC corrects for the legs' weight online either way."""
    runup_steps: int | None = None
    """Touchdowns on the start platform before the first stone; None: from the speed profile's time
    to the first selected stone (:mod:`afmpc.trajopt.footsteps`), at least ``min_runup_steps``."""
    min_runup_steps: int = 2
    """Fewest run-up touchdowns of the automatic count."""
    goal_steps: int = 4
    """Touchdowns on the goal platform; the plan ends at the last one."""
    platform_policy_tolerance_m: float = 0.05
    """On a platform, eq. 6g holds sideways and within this band along x."""
    swing_height_m: float = 0.10
    """Apex of the swing foot's path above the straight line from lift-off to touchdown."""
    foot_margin_m: float = 0.01
    """A platform foothold keeps the whole line foot this far inside the platform edges; every
    foothold keeps this lateral margin to the stone's side edges. Three of the seven failures at
    0.5 m/s on seeds 9570-9599 end with a calf on the goal platform's rear edge, the first
    foothold on it planned at its rearmost; their logs show sideways falls ending there (seed
    9577: the landing foot 0.24 m out to the side), so a margin treats the last symptom.
    0.03 / 0.05 (2026-12-22, seeds 9570-9599, of 30): 0.5 m/s 23 -> 25 / 25, 1.0 m/s 29 -> 29 /
    30, 2.0 m/s 27 -> 25 / 24 (79 -> 79 / 79): the longer step onto the platform costs at 2.0 m/s
    what it gains at 0.5; not kept."""
    joint_margin_rad: float = 1e-3
    """The plan keeps q this far inside q_min/q_max, so IPOPT's bound relaxation (1e-8) never puts
    a joint a hair outside its range for the controllers' IK checks."""
    max_angle_rad: float = 0.3
    """Bound on |roll|, |pitch|, |yaw| (the model's small-angle assumption)."""
    speed_tolerance: float = 0.25
    """Feasibility rule: a step between stones is coverable if its period at the profile's speed is
    within (1 -+ tol) of [5 DT_MIN_S, max_step_period_s]."""
    max_step_period_s: float = MAX_STEP_PERIOD_S
    """Longest single-support step period [s] (a step of period T has ceil(T / DT_MAX_S) knots):
    :data:`afmpc.contact.MAX_STEP_PERIOD_S`, where a line foot's sideways divergence sets it."""
    max_step_m: float = MAX_STEP_LENGTH_M
    """Feasibility check: longest foothold-to-foothold distance (leg reach)."""
    max_step_height_m: float = 0.10
    """Feasibility check: largest height change between consecutive footholds."""
    step_to: bool = True
    """The selection may put both feet on a stepping stone, the second beside the first (a
    "step-to" gait: the stones are 0.6 m wide), so that a gap the speed takes long to cross is
    walked in two steps of half its period; it does where the sum of their period terms is the
    smaller (:mod:`afmpc.trajopt.footsteps`): steps longer than about 0.34 s between stepping
    stones (2 log(T / 2 T_mid)^2 < log(T / T_mid)^2 for T > T_mid 2^(2 - sqrt 2) = 0.34 s,
    T_mid = sqrt(0.1 s x 0.5 s) = 0.22 s), and every step too slow for one single support
    (``max_step_period_s``): the period rule then holds for each half. It starts from the second
    stone (the step off the platform is free). The beside step's foothold is the stone's, so eq.
    6g holds there sideways only. (With single supports up to 0.8 s the split began at 0.42 s.)
    At 0.5 m/s the single supports over the stones shrink from 0.35-0.4 s to 0.25-0.3 s, and
    with them the growth of a sideways DCM error, exp(omega T), from about 5x to 3x. Optimized
    mode, 0.5 m/s, off/on: seeds 9460-9474 5/15 -> 7/15, 9475-9494 9/20 -> 14/20 (the falls that
    remain: a calf or thigh on a stone as the CoM stalls behind a stance foot and falls back). It
    changes no layout at 1.0, 1.5 or 2.0 m/s (0 of 100 courses each, seeds 7000-7099: a check of
    the rule, not a decision; at 1.0 m/s seeds 9460-9474 walked the same with it, 12/15)."""
    max_swing_knots: int | None = None
    """A step of more knots than this swings in its last ``max_swing_knots`` only and stands on
    both feet before (a planned double support, :class:`GaitLayout`): the CoM moves on between two
    footholds with the centre of pressure anywhere between them, instead of passing over one point
    foot in a long single support. None: single supports only (the paper's gait). The controller
    follows the plan's double supports (``Plan.step_swing_knots``, held steps of the gait).

    Off by default: on decision seeds 10200-10259 (start platforms 0.6-1.6 m) 5 crossed 55/60 at
    0.5 m/s as without it (won 1, lost 1; 0.62 m/s against 0.65) and 60/60 at 1.0 m/s: with
    ``step_to`` the slow steps are step-tos of 0.25-0.35 s, so the double supports are 1-2 knots.
    Without ``step_to`` and with ``max_step_period_s`` 0.8 (one step a stone, double supports of
    4-10 knots) it crossed 5/60 at 0.5 m/s (35 tilted, mostly sideways, 12 too low). Seed 10201:
    a foot that landed on a stone 4.5 cm above its nominal height in a planned double support
    took little of its planned load, its contact flickering for 0.6 s (a held step's stance is
    the measured contact), while the CoM drifted sideways until the step QP crossed the feet.
    With the run-up that leaves the platform from its edge (:mod:`afmpc.trajopt.footsteps`) the
    same variant crossed 3/60 (30 tilted, 19 with the trunk too low); seed 10204: every foot in
    a double support chattered on its stone (contact lost and regained for 0.5 s and more, the
    WBC's normal force jumping between 0 and 100 N) and the touchdowns ran 0.15 s ahead of the
    plan, then 0.5 s behind. Holding a touchdown until the scheduled lift-off (so that the WBC
    keeps a chattering foot in stance; ``ControllerConfig.touchdown_phase``) made seed 10201 fall
    where it crossed without."""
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
    compiled_derivatives: bool = True
    """Compile the NLP's derivative blocks to C with the system's C compiler, once, into the user
    cache folder (:mod:`afmpc.trajopt.compiled`); the same plan, bit for bit, from a faster solve.
    False, or no compiler: CasADi's virtual machine evaluates them."""

    @property
    def step_period_range_s(self) -> tuple[float, float]:
        """Shortest and longest single-support period of a step [s]: K_l dt with dt >= DT_MIN_S
        and K_l >= KNOTS_PER_STEP, up to ``max_step_period_s``."""
        return KNOTS_PER_STEP * DT_MIN_S, self.max_step_period_s

    @property
    def stone_offset_m(self) -> float:
        """Where a stepping stone's centre is relative to the foot_center on it, along x [m]."""
        if self.stone_foot_offset_m is None:
            return self.limits.foot.middle_m
        return self.stone_foot_offset_m

    def stone_cop(self) -> tuple[float, float]:
        """Centre-of-pressure range (d_min, d_max) along a foot on a nominal stepping stone, about
        the foot centre [m]: the stone's centre is ``stone_offset_m`` ahead of it."""
        lo, hi = self.limits.stone_cop_interval(self.stone_offset_m, self.nominal_stone_size_x_m, 0.0)
        shrink = 0.5 * (1.0 - self.stone_cop_share) * (hi - lo)
        return lo + shrink, hi - shrink

    def __post_init__(self) -> None:
        def bad(name: str, rule: str) -> ConfigError:
            return ConfigError(f"TrajOptOptions: '{name}' must be {rule} (got {getattr(self, name)})")

        if not isinstance(self.limits, ContactLimits):
            raise bad("limits", "a ContactLimits")
        flags = ("gravity_moment", "step_to", "compiled_derivatives")
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) != (f.name in flags):
                raise bad(f.name, "a bool" if f.name in flags else "a number")
            if isinstance(value, float) and not math.isfinite(value):
                raise bad(f.name, "finite")
        positive = (
            "speed_mps", "nominal_stone_size_x_m", "max_step_period_s", "max_angle_rad", "max_step_m",
            "ipopt_tol", "constr_viol_tol", "max_wall_time_s",
        )
        for name in positive:
            if not getattr(self, name) > 0.0:
                raise bad(name, "> 0")
        nonneg = (
            "joint_margin_rad", "swing_height_m", "foot_margin_m", "speed_tolerance",
            "max_step_height_m", "platform_policy_tolerance_m",
            "w_speed", "w_force", "w_moment", "w_omega", "w_lateral_speed",
            "w_vertical_speed", "w_lateral_position", "w_height",
            "w_period_change", "w_attitude",
        )
        for name in nonneg:
            if not getattr(self, name) >= 0.0:
                raise bad(name, ">= 0")
        toe, heel = self.limits.toe_m, self.limits.heel_m
        if self.stone_foot_offset_m is not None and not -heel < self.stone_foot_offset_m < toe:
            raise bad("stone_foot_offset_m", f"inside the foot, in (-{heel}, {toe})")
        if not 0.0 < self.stone_cop_share <= 1.0:
            raise bad("stone_cop_share", "in (0, 1]")
        if self.speed_mps > 3.0:
            raise bad("speed_mps", "<= 3.0 (beyond the model's reach)")
        if self.max_angle_rad > 1.0:
            raise bad("max_angle_rad", "<= 1.0 (the model assumes small angles)")
        if self.speed_tolerance >= 1.0:
            raise bad("speed_tolerance", "< 1")
        for name in ("runup_steps", "min_runup_steps", "goal_steps", "max_iter", "max_swing_knots"):
            value = getattr(self, name)
            if value is None and name in ("runup_steps", "max_swing_knots"):
                continue
            if not isinstance(value, int):
                raise bad(name, "an integer")
        if self.runup_steps is not None and self.runup_steps < 1:
            raise bad("runup_steps", ">= 1 or None")
        if self.max_swing_knots is not None and self.max_swing_knots < 1:
            raise bad("max_swing_knots", ">= 1 or None")
        if self.min_runup_steps < 1:
            raise bad("min_runup_steps", ">= 1")
        if self.goal_steps < 1:
            raise bad("goal_steps", ">= 1")
        if self.max_iter < 1:
            raise bad("max_iter", ">= 1")
        if self.first_stance_leg not in (0, 1):
            raise bad("first_stance_leg", "0 or 1")


@dataclass(frozen=True)
class GaitLayout:
    """Where each foothold lands and how many knots each step has; it fixes the NLP's structure.

    Footholds P_0..P_S (P_l is the stance of step l, P_S the final touchdown): ``stones[j]`` is the
    index into ``Terrain.stones`` of the stone under P_j: 0 the start platform (P_0, the initial
    stance, and the run-up touchdowns), then the selected stepping stones (some may be skipped),
    then ``n_terrain_stones - 1``, the goal platform. Step l has ``knots[l]`` sampling intervals.
    A stone that repeats carries two footholds: a step-to (the second foot lands beside the first)
    or the two ends of a long stone (both pinned to its centre by the NLP's foothold bounds, so
    both are treated as side by side).

    ``swing_knots[l]`` of step l's intervals swing (its last ones); the ``knots[l] -
    swing_knots[l]`` before are a double support: the foot that lifts off in step l stays on
    P_{l-1} and carries load beside the stance foot. None: every step swings throughout (single
    supports only, the paper's gait).
    """

    stones: tuple[int, ...]
    knots: tuple[int, ...]
    n_terrain_stones: int
    first_stance_leg: int = 0
    swing_knots: tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        if len(self.stones) != len(self.knots) + 1 or not self.knots:
            raise ValueError(f"{len(self.stones)} footholds for {len(self.knots)} steps")
        if self.swing_knots is not None and (
            len(self.swing_knots) != len(self.knots)
            or any(not 1 <= n <= k for n, k in zip(self.swing_knots, self.knots, strict=True))
        ):
            raise ValueError(f"swing knots {self.swing_knots} must be 1..K_l of the knots {self.knots}")
        if list(self.stones) != sorted(self.stones) or self.stones[0] != 0:
            raise ValueError(f"footholds' stones must start on the platform and go forward: {self.stones}")

    @property
    def n_steps(self) -> int:
        return len(self.knots)

    @property
    def n_intervals(self) -> int:
        return sum(self.knots)

    @property
    def n_runup(self) -> int:
        """Touchdowns on the start platform after the initial stance."""
        return self.stones.count(0) - 1

    @property
    def n_goal(self) -> int:
        return self.stones.count(self.n_terrain_stones - 1)

    def double_knots(self, l: int) -> int:
        """Double-support intervals at the start of step l (0 for l = S, the final touchdown)."""
        if self.swing_knots is None or l >= self.n_steps:
            return 0
        return self.knots[l] - self.swing_knots[l]

    def step_start(self, l: int) -> int:
        """Knot at which step l starts (l = S: the final touchdown)."""
        return sum(self.knots[:l])

    def contact(self) -> np.ndarray:
        """(N, 2) bool: foot n supports the body over interval k (each step's stance foot, and the
        other one over the step's double support)."""
        out = np.zeros((self.n_intervals, 2), dtype=bool)
        for l in range(self.n_steps):
            k0, s = self.step_start(l), self.stance_leg(l)
            out[k0 : k0 + self.knots[l], s] = True
            out[k0 : k0 + self.double_knots(l), 1 - s] = True
        return out

    def knot_times(self, step_dt: np.ndarray) -> np.ndarray:
        """(N+1,) knot times [s] for one dt per step (``step_dt`` (S,))."""
        return np.concatenate([[0.0], np.cumsum(np.repeat(step_dt, self.knots))])

    def interval_steps(self) -> list[int]:
        """The step each interval k = 0..N-1 belongs to."""
        return [l for l, n in enumerate(self.knots) for _ in range(n)]

    def stance_leg(self, step: int) -> int:
        return (self.first_stance_leg + step) % 2

    def foothold_kind(self, j: int) -> str:
        """'start', 'stone' or 'goal' for foothold P_j, j = 0..S."""
        i = self.stones[j]
        if i == 0:
            return "start"
        if i == self.n_terrain_stones - 1:
            return "goal"
        return "stone"

    def is_beside(self, j: int) -> bool:
        """Foothold P_j lands on the stepping stone of P_{j-1}, beside it (a step-to)."""
        return j > 0 and self.foothold_kind(j) == "stone" and self.stones[j] == self.stones[j - 1]

    def foothold_stone(self, j: int) -> int:
        """Index into ``Terrain.stones`` of the stone under foothold P_j."""
        return self.stones[j]

