"""Robot geometry and contact limits: the one place planner, MPC and WBC read them from.

* :class:`FootGeometry`: the line foot's toe and heel points about its ``foot_center`` site, read
  from the MJCF's ``*_toe`` / ``*_heel`` sites (so the simulator's foot and the controllers' agree).
* :class:`ContactLimits`: friction, normal-force, centre-of-pressure and yaw-moment limits on one
  stance foot's 5-D input u_n = [F_x, F_y, F_z, M_y, M_z] (paper eq. 9b-9c and the line foot), as
  constraint rows. The trajectory optimization, the MPC and the WBC all take the same instance
  (:func:`afmpc.trajopt.TrajOptOptions.limits`, :class:`afmpc.mpc.MpcConfig`,
  :class:`afmpc.wbc.WbcConfig`), and a test checks that they impose the same rows on the same
  contact.
* The gait's timing constants: knots (MPC samples) per step and the sampling-time bounds of eq. 6h.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cache

import numpy as np

from afmpc.errors import ConfigError

#: Sampling intervals (MPC knots) per stance phase of the paper's steps (5), and the fewest a step
#: has; a longer step takes more (:func:`knots_for_period`), one sampling time per step throughout.
KNOTS_PER_STEP = 5
#: Bounds of a step's MPC sampling time (eq. 6h) [s].
DT_MIN_S = 0.02
DT_MAX_S = 0.05
#: Longest single-support step period the planner uses [s] (10 knots of DT_MAX_S). A line foot
#: has no roll moment, so in single support a sideways error of the divergent component grows as
#: exp(omega T) (omega = sqrt(g / h) = 4.2 1/s) and only the next foothold, within the leg's
#: sideways reach, can take it back: over 0.5 s it grows 8-fold, over 0.8 s 29-fold. A gap that
#: takes longer is walked in two steps (``TrajOptOptions.step_to``), each at most this long. At
#: 0.5 m/s 0.8 s let single supports up to 0.42 s through (where the step-to split began), and 5
#: of the 9 failures on decision seeds 9700-9799 were sideways falls (peak sideways speed 0.9-1.5
#: m/s), a foot at the leg's sideways reach after a long single support (seed 9738: 0.41 s, the
#: DCM 0.38 m out of a stance foot it started 5 cm from). Decision seeds 9700-9799 at 0.5 m/s:
#: 0.8 s 91/100, 0.6 s 96, 0.5 s 95, 0.4 s 94 (its six failures all touchdowns off a top, no
#: fall); check seeds 9800-9899: 0.8 s 93, 0.5 s 96. 0.5 s was tried first, 0.4 and 0.6 measured
#: to see the plateau. Faster than 0.5 m/s no generated layout changes (seeds 7000-7099 and
#: 9700-9799 at 1.0, 1.5 and 2.0 m/s).
MAX_STEP_PERIOD_S = 0.5
#: Nearest a landing foot comes to the body's centre line, on its own side [m]: the feet must not
#: cross under the body (the tracker's foothold correction and the step QP both keep it).
MIN_STEP_WIDTH_M = 0.04
#: Longest foothold-to-foothold step the leg reaches [m] (the planner's feasibility rule and the
#: manual mode's longest step).
MAX_STEP_LENGTH_M = 0.5


def knots_for_period(period_s: float, dt_max_s: float = DT_MAX_S) -> int:
    """Knots of a step of ``period_s``: the fewest, at least :data:`KNOTS_PER_STEP`, that keep its
    sampling time period / K <= ``dt_max_s`` (so K = 5 for every step the paper's gait allows)."""
    return max(KNOTS_PER_STEP, math.ceil(period_s / dt_max_s - 1e-9))

#: Bound used for "no bound" in QP rows (solvers treat it as infinite).
INF = 1e20

# Row and column indices in ContactLimits.rows (the two centre-of-pressure rows and F_z).
ROW_COP_TOE, ROW_COP_HEEL, COL_FZ = 5, 6, 2
N_ROWS = 9
N_INPUT = 5


@dataclass(frozen=True)
class FootGeometry:
    """The line foot, along its own x axis about the ``foot_center`` site.

    Attributes:
        toe_m: toe point ahead of foot_center [m].
        heel_m: heel point behind foot_center [m] (a positive length).
    """

    toe_m: float
    heel_m: float

    @property
    def length_m(self) -> float:
        return self.toe_m + self.heel_m

    @property
    def middle_m(self) -> float:
        """Where the foot's middle is relative to foot_center, along the foot [m]."""
        return 0.5 * (self.toe_m - self.heel_m)


@cache
def foot_geometry(xml_path: str | None = None) -> FootGeometry:
    """The foot's toe and heel lengths read from the robot's MJCF sites (left foot; the right
    foot must match). ``xml_path`` None: the packaged model."""
    from afmpc.mjcf import site_positions
    from afmpc.model import FOOT_SITES, HEEL_SITES, TOE_SITES, robot_xml_path

    pos = site_positions(xml_path or robot_xml_path(), FOOT_SITES + TOE_SITES + HEEL_SITES)
    out = []
    for centre, toe, heel in zip(FOOT_SITES, TOE_SITES, HEEL_SITES, strict=True):
        c = pos[centre]
        t, h = pos[toe] - c, pos[heel] - c
        if abs(t[1]) + abs(t[2]) + abs(h[1]) + abs(h[2]) > 1e-12 or not t[0] > 0.0 > h[0]:
            raise ConfigError(f"{toe}/{heel}: toe and heel must lie on the foot's x axis, either side")
        out.append(FootGeometry(toe_m=float(t[0]), heel_m=float(-h[0])))
    if out[0] != out[1]:
        raise ConfigError(f"the two feet differ: {out[0]} vs {out[1]}")
    return out[0]


def _toe() -> float:
    return foot_geometry().toe_m


def _heel() -> float:
    return foot_geometry().heel_m


@dataclass(frozen=True)
class ContactLimits:
    """Limits on one stance foot's 5-D input (eq. 9b-9c and the line foot).

    Attributes:
        mu: friction coefficient of the pyramid |F_x|, |F_y| <= mu F_z (world axes), shared by the
            planner, the MPC and the WBC: the largest pyramid inside the simulated contact's
            friction cone, whose coefficient is 1.0 (the MJCF's foot geoms and the scene's stones;
            MuJoCo takes the larger of the two), is 1.0 / sqrt(2) = 0.707 at its corners: 0.7. The
            authors' MPC used 0.5 (robot.md), for their floor. At 2.0 m/s the MPC's forces sat on
            that cone (|F_x| = 0.5 F_z, and at f_max_n, in 17 % of a stance foot's ticks, seed
            9944): it asked up to 500 N of normal force to get the horizontal force it wanted and
            the trunk rose 5-11 cm above the plan. 0.5 -> 0.7 (``--set limits.mu=0.7``), decided on
            seeds 9900-9959 (start platforms 0.6-1.6 m, optimized mode), crossed 55 / 60 / 58 / 52
            -> 55 / 60 / 57 / 56 of 60 at 0.5 / 1.0 / 1.5 / 2.0 m/s; checked on 9960-10019: 59 /
            59 / 58 / 50 -> 58 / 59 / 58 / 47 (451 -> 450 of 480: no change in crossing). The
            median RMS height error of the crossings fell on all eight (0.8 / 1.5 / 2.2 / 2.6 ->
            0.6 / 1.2 / 1.8 / 2.1 cm and 0.8 / 1.5 / 2.2 / 2.4 -> 0.7 / 1.1 / 1.8 / 2.0 cm) and the
            mean speed came nearer the command at 1.0-2.0 m/s (+0.01 to +0.05 m/s). Measured after
            the decision on the reporting seeds 7000-7099: 90 / 99 / 96 / 80 -> 90 / 99 / 97 / 96, and
            at 2.0 m/s on seeds 10100-10199 81 -> 80 of 100: the crossings do not change.
        f_min_n, f_max_n: normal force bounds of a stance foot [N] (0 < f_min: a stance foot
            presses, so its friction and moment limits are never all zero).
        toe_m, heel_m: line-foot extent ahead of / behind the foot centre [m] (default: the MJCF's
            sites); the ground's pitching moment on the robot is then -toe_m F_z <= M_y <= heel_m F_z.
        yaw_moment_arm_m: |M_z| <= mu * yaw_moment_arm_m * F_z: the yaw moment friction can give,
            here that of the line foot's two ends (toe and heel, 0.12 m apart) sliding sideways in
            opposite directions, so half the foot length. MuJoCo's foot contact gives less: its
            torsional friction, 0.02 m (the foot geom's), is all there is on a stone shorter than the
            foot, and the WBC asked more than 0.02 F_z in 20-48 % of the stance ticks (stance feet
            turned a median 0.02-0.05 rad, at most 0.2-0.4 rad, per contact). Limiting the MPC and the
            WBC to 0.02 F_z (arm 0.04) crossed 27 instead of 30 of 45 courses (seeds 9320-9334 at
            0.5/1.0/2.0 m/s: 1 vs 5, 13 vs 14, 13 vs 11): not kept. Again on the mesh stones at
            2.0 m/s (2026-12-24, ``--set limits.yaw_moment_arm_m=0.0286``, 0.02 F_z, the
            planner's limit as well): decision seeds 11000-11199 173 -> 150, 11200-11399 186 ->
            161 of 200 (won 18, lost 66). There the falls sideways follow trunk yaw excursions
            (|yaw| > 0.5 rad 0.4-0.8 s before the fall in all 5 inspected, the MPC asking up to
            21 N m of the stance foot while the WBC gets 4-9 N m through it); the tighter limit
            won 5 of those and lost others by landings off a stone top.
        cop_margin: fraction of the toe and heel lengths the centre of pressure may use on a
            platform or flat ground; 1 allows it at the very edge, where any disturbance tips the
            foot.
        stone_cop_margin: share of a stepping stone's (nominal) half length the centre of pressure
            may use about the stone's centre. True stones are 0.04-0.10 m long, the nominal map says
            0.07 m: 0.4 (+-1.4 cm) keeps it on a 4 cm stone with a few mm to spare; 0.6 (+-2.1 cm,
            past the edge of the smallest stones) reached 84/96 stones and 6/16 goals on 16 true
            courses, 0.4 96/96 and 9/16.
    """

    mu: float = 0.7
    f_min_n: float = 1.0
    f_max_n: float = 500.0
    toe_m: float = field(default_factory=_toe)
    heel_m: float = field(default_factory=_heel)
    yaw_moment_arm_m: float = 0.06
    cop_margin: float = 0.7
    stone_cop_margin: float = 0.4

    def __post_init__(self) -> None:
        if not 0.0 < self.mu <= 2.0:
            raise ConfigError(f"mu must be in (0, 2], got {self.mu}")
        if not 0.0 < self.f_min_n < self.f_max_n:
            raise ConfigError(f"force bounds need 0 < f_min_n < f_max_n, got {self.f_min_n}, {self.f_max_n}")
        if self.toe_m <= 0.0 or self.heel_m <= 0.0 or self.yaw_moment_arm_m < 0.0:
            raise ConfigError("toe_m and heel_m must be > 0 and yaw_moment_arm_m >= 0")
        if not 0.0 <= self.cop_margin <= 1.0:
            raise ConfigError(f"cop_margin must be in [0, 1], got {self.cop_margin}")
        if not 0.0 < self.stone_cop_margin <= 1.0:
            raise ConfigError(f"stone_cop_margin must be in (0, 1], got {self.stone_cop_margin}")

    @property
    def foot(self) -> FootGeometry:
        return FootGeometry(self.toe_m, self.heel_m)

    @property
    def yaw_moment_coefficient(self) -> float:
        """c with |M_z| <= c F_z [m]."""
        return self.mu * self.yaw_moment_arm_m

    def foot_range(self, x_min_m: float, x_max_m: float, margin_m: float) -> tuple[float, float]:
        """Where the foot's centre may stand along x so that the whole line foot (heel behind,
        toe ahead) stays ``margin_m`` inside [x_min_m, x_max_m]: (rear, front) [m]; rear > front
        when the surface is too short for the foot."""
        return x_min_m + self.heel_m + margin_m, x_max_m - self.toe_m - margin_m

    def sole_over_range(self, x_min_m: float, x_max_m: float, margin_m: float) -> tuple[float, float]:
        """Where the foot's centre may stand along x so that the sole (heel behind, toe ahead)
        reaches ``margin_m`` past both ends of a top [x_min_m, x_max_m] shorter than the foot, so
        the whole top carries it: (rear, front) [m]; rear > front when the top is longer than the
        foot less twice the margin (then :meth:`foot_range` applies)."""
        return x_max_m + margin_m - self.toe_m, x_min_m - margin_m + self.heel_m

    def cop_interval(self) -> tuple[float, float]:
        """Where the centre of pressure may be along the foot on flat ground [m] (heel negative)."""
        return -self.cop_margin * self.heel_m, self.cop_margin * self.toe_m

    def stone_cop_half_m(self, stone_size_x_m: float) -> float:
        """Half range of the centre of pressure about a stepping stone's centre [m]."""
        return 0.5 * stone_size_x_m * self.stone_cop_margin

    def stone_cop_interval(
        self, stone_x_m: float, stone_size_x_m: float, foot_x_m: float
    ) -> tuple[float, float]:
        """Centre-of-pressure range on a stepping stone relative to a foot centre at ``foot_x_m``."""
        centre = stone_x_m - foot_x_m
        half = self.stone_cop_half_m(stone_size_x_m)
        return centre - half, centre + half

    def rows(self, cop: tuple[float, float] | None = None) -> np.ndarray:
        """Constraint rows (9, 5) on u_n = [F_x, F_y, F_z, M_y, M_z]; bounds in :meth:`bounds`.

        ``cop`` = (d_min, d_max): the centre of pressure's range along the foot [m] relative to the
        foot centre; the default is :meth:`cop_interval`. A centre of pressure d gives
        M_y = -d F_z, so d_min F_z <= -M_y <= d_max F_z.
        """
        mu, mz = self.mu, self.yaw_moment_coefficient
        d_min, d_max = self.cop_interval() if cop is None else cop
        return np.array(
            [
                [1.0, 0.0, -mu, 0.0, 0.0],  # F_x - mu F_z <= 0
                [-1.0, 0.0, -mu, 0.0, 0.0],  # -F_x - mu F_z <= 0
                [0.0, 1.0, -mu, 0.0, 0.0],
                [0.0, -1.0, -mu, 0.0, 0.0],
                [0.0, 0.0, 1.0, 0.0, 0.0],  # F_z in [f_min, f_max]
                [0.0, 0.0, -d_max, -1.0, 0.0],  # -M_y - d_max F_z <= 0
                [0.0, 0.0, d_min, 1.0, 0.0],  # M_y + d_min F_z <= 0
                [0.0, 0.0, -mz, 0.0, 1.0],
                [0.0, 0.0, -mz, 0.0, -1.0],
            ]
        )

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds (9,) of :meth:`rows` for a stance foot."""
        lo = np.full(N_ROWS, -INF)
        hi = np.zeros(N_ROWS)
        lo[4], hi[4] = self.f_min_n, self.f_max_n
        return lo, hi



def patch_cop_rows(C: np.ndarray, feet_cop: list[tuple[int, tuple[float, float]]]) -> np.ndarray:
    """A copy of stacked :meth:`ContactLimits.rows` blocks (9 rows x 5 columns per stance foot, in
    ``C``'s top-left) with foot ``j``'s centre-of-pressure rows set to the range ``cop``.

    Only the F_z coefficients of the two centre-of-pressure rows depend on the range, so a cached
    constraint matrix is patched instead of rebuilt (the MPC and the WBC both do this).
    """
    C = C.copy()
    for j, (d_min, d_max) in feet_cop:
        C[N_ROWS * j + ROW_COP_TOE, N_INPUT * j + COL_FZ] = -d_max
        C[N_ROWS * j + ROW_COP_HEEL, N_INPUT * j + COL_FZ] = d_min
    return C
