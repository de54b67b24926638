"""When steps begin and end: the settings of the controller's online step timing and lift-off holds.

Both read the linear inverted pendulum about the stance foot's centre of pressure (its divergent
component xi = x + v / omega) against the plan's (see ``LocomotionController``): the step timing
moves a touchdown, the lift-off hold keeps the old stance foot down.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from afmpc.contact import DT_MAX_S, DT_MIN_S, MIN_STEP_WIDTH_M
from afmpc.errors import ConfigError
from afmpc.qp import QpSettings
from afmpc.reference import StepPlan

__all__ = [
    "LiftoffHold", "StepProblem", "StepQp", "StepSolution", "StepTiming", "can_lift_off", "solve_step_qp",
    "step_problem", "step_qp_matrices", "time_to_reach",
]

#: Lowest CoM height above the stance foot the pendulum's omega = sqrt(g / h) reads [m].
MIN_PENDULUM_HEIGHT_M = 0.2
#: The step QP's solver settings (three variables, box bounds: DAQP ends on its exact optimum).
STEP_QP_SETTINGS = QpSettings(eps_abs=1e-9, max_iter=100)


@dataclass(frozen=True)
class StepTiming:
    """Online step timing: the touchdown moves so the CoM meets the next foothold as planned.

    On stepping stones the footholds cannot move (a few cm of stone) and a line foot's centre of
    pressure has only +-2 cm on a stone, so a robot a few cm behind its time-indexed plan lands its
    foot too far ahead of its CoM, brakes, and falls further behind (measured: the lag grew from
    3 cm to 25 cm over 4 stones and the speed from 1.4 to 0.4 m/s). The remaining part of the step
    is instead sized, once per MPC sample, with the linear inverted pendulum about the stance foot's
    centre of pressure c: its divergent component xi = x + v/omega grows as
    c + (xi - c) exp(omega t), so the touchdown comes when xi reaches the next foothold plus the
    plan's offset of xi from it at that touchdown. The plan's reference is then followed by step phase.
    These are the rules :class:`StepQp` replaces when it is enabled.

    Attributes:
        enabled: adapt the step durations of a reference that provides ``touchdown_dcm``.
        max_lengthen_s: largest lengthening of a step [s]. Sideways the divergent component
            grows by exp(omega dT) over a lengthening dT, however long the step, and the next
            foothold must take that error: 0.045 s is the 30 % that was measured on the 0.15 s
            steps of 1.5 m/s (exp(4.2 x 0.045) = 1.2). As a share, 30 % of a 0.35 s step of
            0.5 m/s (0.105 s, x 1.55) landed feet at the 0.10 m sideways slack and the body drifted
            off (seed 6000); no lengthening at all took 2.0 m/s from 8/10 to 2/10 (6000-6009).
        max_shorten: largest shortening of a step, as a fraction of the planned duration. Smaller:
            a swing cut short lands late (the foot hovered while the next step began and the gait
            lost its order with the footholds on 16/16 courses with swing kd 30).
        freeze_phase: no resizing after this phase of the step, so the swing can land where and
            when its trajectory says.
        min_remaining_s: a step never ends sooner than this from now [s].
    """

    enabled: bool = True
    max_lengthen_s: float = 0.045
    max_shorten: float = 0.15
    freeze_phase: float = 0.6
    min_remaining_s: float = 0.02

    def duration_s(
        self, omega: float, gap: float, reach: float, planned_s: float, elapsed_s: float, n_samples: int
    ) -> float:
        """The step's new duration [s] when xi - c is ``gap`` now, ``elapsed_s`` into a step of
        ``n_samples`` planned to last ``planned_s``, and must be ``reach`` at touchdown."""
        if gap <= 1e-3:  # the CoM will not pass the centre of pressure: as long as allowed
            T = planned_s + self.max_lengthen_s
        elif reach <= gap:  # already there
            T = elapsed_s
        else:
            T = elapsed_s + np.log(reach / gap) / omega
        T = np.clip(T, planned_s * (1.0 - self.max_shorten), planned_s + self.max_lengthen_s)
        T = max(T, elapsed_s + self.min_remaining_s)
        # the sampling time stays inside the MPC's bounds (eq. 6h), whatever the pendulum says
        return float(np.clip(T, n_samples * DT_MIN_S, n_samples * DT_MAX_S))


@dataclass(frozen=True)
class LiftoffHold:
    """Lift-off by the state, not the clock: the rear foot stays down while the CoM is too far back.

    In single support on a stone the centre of pressure c has +-1.4 cm, so the CoM moves as an
    inverted pendulum about a point and the divergent component xi = x + v/omega runs away from
    c as (xi - c) exp(omega t). At 0.5 m/s the plan's 0.2 m, 0.35 s steps leave xi only 5-6 cm
    ahead of c at touchdown (L / (exp(omega T) - 1)); robots 3-5 cm behind that stalled over the
    stance foot and fell back (seeds 6000-6009: 0/10, touchdowns on stones 1-2 with xi at the foot).
    So when the swing foot has touched down and xi is too close behind the next foothold for the
    coming single support to reach the plan's touchdown offset within the longest step the step
    timing allows, the old stance foot stays down: a double-support step (one sample at a time)
    in which both stones carry the robot and the MPC pushes the CoM forward from the rear one,
    until xi - c >= (p_next + d_plan - c) exp(-omega T_max). The plan follows: a hold and the
    step after it are one planned step, its reference advancing over both.
    Measured at 0.5 m/s, seeds 6000-6009: without holds every course fell on stones 1-3 (22/78
    stones); with them 3/10 crossed and 64/78 stones were reached. Only with both feet down: a
    variant that also held a lift-off until a late swing foot touched down (stance by measured
    contact only) crossed 2/10 at 0.5 m/s but 2/10 instead of 9/10 at 1.0 m/s (the landing foot
    bounced, contact flickering in and out of stance). A second test, the sideways DCM error
    grown over the step within the foothold's 0.10 m slack, cost a course at 1.0 m/s (2 seeds).
    With :class:`StepQp` the test reads the QP's bounds: the longest step n DT_MAX_S, the foothold
    as far back as the stone lets it go (the QP cannot then meet the touchdown condition).

    A late landing: when the swing foot is still in the air at the lift-off, the same test decides,
    with the late foot's planned foothold as the next stance (``late_landing``). Before, the clock
    lifted the only foot on the ground; at 0.5 m/s the robot then stood on a foot coming down
    behind its DCM and fell back (seed 9523: lifted 25 ms before the front foot landed, the DCM
    3.5 cm ahead of the stance foot where 33 cm were needed). Held, the old stance foot carries the
    robot while the late foot keeps descending (it counts as stance only once it touches, not at
    the ``touchdown_phase`` of the hold), and the next sample tests again with both feet down.
    Where the coming step can carry the CoM on, the clock lifts the foot as before, so at 2.0 m/s
    no lift-off is held (decision seeds 9500-9529: 25/30 crossed, the same courses, with it and
    without). Measured with it / without (optimized mode, start platforms 0.6-1.6 m): 0.5 m/s
    seeds 9500-9539 34/40 / 26/40. A variant that held every lift-off until the late foot
    touched (no DCM test): 0.5 m/s 29/40, 2.0 m/s 6/30 (a 20-40 ms hold at every landing a few ms
    late broke the fast gait's timing).

    Attributes:
        enabled: hold lift-offs (only with a reference that provides ``touchdown_dcm``).
        max_s: longest hold of one lift-off [s].
        lengthening: the T_max of the test as a share of the step timing's own largest
            lengthening (``StepTiming.max_lengthen_s``; 0: the planned duration).
        late_landing: test (and hold) also when the landing foot is still in the air.

    No hold brakes. A hold when the robot is too fast (the coming single support shorter than
    planned by more than a sample) was tried at 0.5 m/s (seed 9901): the robot held for 0.5 s
    and sped up from 0.7 to 1.8 m/s. Once the landing foot is down the DCM is ahead of both feet,
    so no centre of pressure between them can brake it; only a foothold ahead of the DCM can,
    which is what the step QP's shorter step gives.
    """

    enabled: bool = True
    max_s: float = 0.6
    lengthening: float = 1.0
    late_landing: bool = True


def time_to_reach(gap_m: float, reach_m: float, omega: float) -> float:
    """Time [s] the pendulum's divergent component takes from ``gap_m`` ahead of the centre of
    pressure to ``reach_m`` ahead of it: xi - c grows as exp(omega t), so ln(reach / gap) / omega
    (inf when it never gets there: gap <= 0 < reach; 0 when it is there already)."""
    if reach_m <= gap_m:
        return 0.0
    if gap_m <= 0.0:
        return float("inf")
    return float(np.log(reach_m / gap_m) / omega)


def can_lift_off(gap_m: float, reach_m: float, omega: float, longest_step_s: float) -> bool:
    """Whether a single support of at most ``longest_step_s`` brings the divergent component from
    ``gap_m`` to ``reach_m`` ahead of the stance foot's centre of pressure (:class:`LiftoffHold`)."""
    return time_to_reach(gap_m, reach_m, omega) <= longest_step_s


@dataclass(frozen=True)
class StepQp:
    """Step adaptation as one small QP per MPC sample (Khadiv et al. 2016, Griffin et al. 2017).

    In single support the divergent component xi = x + v/omega of the linear inverted pendulum about
    the stance foot's centre of pressure c runs away as xi(t) - c = (xi - c) exp(omega t), on both
    axes (a line foot has no roll moment: sideways c is the foot itself). With sigma =
    exp(omega T_remaining) and the next foothold p_next = p_plan + d, the touchdown condition
    xi_td = p_next + b (b: the DCM's offset from the foothold the gait needs at that touchdown) is
    linear in (sigma, d_x, d_y):  (xi - c) sigma - d = p_plan + b - c.  The QP

        min ((T - T_plan) / duration_scale_s)^2 + sum_a (d_a / foothold_scale_a)^2
            + sum_a (r_a / dcm_scale_m)^2,   r = (xi - c) sigma - d - (p_plan + b - c),

    with T - T_plan linearised as (sigma - sigma_plan) / (omega sigma_plan), trades a longer or
    shorter step against a moved foothold and a DCM offset missed at touchdown. Every term is a
    squared deviation over the deviation counted as "one unit" of cost, so only the ratios of the
    scales matter; they were set a priori (not tuned on any seed). Bounds are physical: sigma
    within exp(omega [T_min, T_max] remaining), T_max from the MPC's longest sampling time
    (n DT_MAX_S for a step of n samples) and T_min the rest of the swing at the MPC's shortest
    (1 - phase) n DT_MIN_S, so a swing far along is not cut short (what the old freeze guarded);
    d_x keeps the sole over the nominal stone top with a margin (or on its platform); d_y keeps the
    foot within the leg's sideways reach of the body. b is the plan's along x; sideways the
    nominal LIP gait's: for feet alternating w apart, the DCM lands w / (1 + exp(omega T_next))
    inside the new foothold.

    Measured (decision seeds 9200-9239, generated courses of 6-10 stones, start platform 0.6-1.6 m,
    optimized mode; off/on): 0.5 m/s 4/40 -> 14/40 crossed, 1.0 m/s 36/40 -> 37/40, 2.0 m/s
    28/40 -> 34/40 (trunk tilted 6 -> 1, too low 1 -> 0, touchdowns off a stone top 5 -> 5). The
    median touchdown foot pitch of the crossings rose at 1.0 m/s (0.055 -> 0.086 rad; 2.0 m/s: 0.140
    -> 0.122; counting every contact onset, bounces included). Check seeds 9400-9414 (off/on):
    0.5 m/s 0/15 -> 1/15, 1.0 m/s 14/15 -> 14/15, 1.5 m/s 14/15 -> 13/15, 2.0 m/s 12/15 -> 14/15
    (40 -> 42 of 60). On by default since then (``--no-step-qp``: the rules). It was off while
    the end-to-end test's foot-pitch bound, then counting the first contact and the bounces as
    touchdowns, held for the rules only through those extra contacts (over landings both land at
    a median 0.24 rad on seed 5017 at 2.0 m/s). Anchoring the touchdown target along x to the
    plan's DCM at the current step phase, carried to touchdown by the pendulum (so only the
    robot's deviation from its plan would move the step), instead of the plan's touchdown offset:
    seeds 9440-9454, 1.0/1.5/2.0 m/s, 15+15+12 -> 14+15+11 of 45, mean speed of the crossings
    0.98/1.39/1.72 -> 0.96/1.42/1.71 m/s; not kept (now ``touchdown_target`` "phase", measured
    again there at four speeds). The plan's sideways DCM offset instead of the LIP
    gait's ("plan") crossed 0/10, 8/10, 10/10 on 9200-9209 (lip: 4/10, 10/10, 8/10).
    Over the stones the robot runs 12 % faster than its plan at 0.5 m/s and 8 % slower at 2.0 m/s
    (seeds 11400-11407): this QP ends the single supports early at 0.5 m/s and lengthens the
    run-up's at 2.0 m/s. Neither a term pulling each touchdown to the plan's clock
    (((T - T_clock) / 0.02 s)^2, the double supports before it counted) nor the pendulum pivoting
    at the last MPC solution's centre of pressure over the rest of the step moved those speeds
    (2026-12-24; BENCHMARKS.md, "twelfth session"): removed.

    Attributes:
        enabled: replace the rules (``StepTiming``'s clips and freeze, the tracker's foothold
            correction and its slacks) by this QP (only with a reference that has a plan).
        duration_scale_s: a step duration deviation worth one unit [s]: 0.02 s, the MPC's shortest
            sampling time (DT_MIN_S), so retiming by one fine sample per knot costs as much as:
        foothold_scale_x_m: a foothold moved by this along the course [m]: 0.014 m, the centre of
            pressure's half range on a nominal stone (0.4 x 0.035 m): a foothold off by that uses
            the stance's whole ankle authority.
        foothold_scale_y_m: sideways [m]: 0.05 m, a quarter of the leg's sideways reach range
            (``max_width_m`` - ``TrackingConfig.min_width_m``); the stones are 0.6 m wide.
        dcm_scale_m: a DCM offset missed at touchdown worth one unit [m]: 0.005 m, a third of the
            centre of pressure's half range, so the touchdown condition is nearly always met and
            the QP chooses how (the next stance's CoP must absorb what is missed). 0.01 m (about
            what the next stance's CoP can absorb over a step, 0.014 (1 - exp(-omega T))): decision
            seeds 9900-9959, 0.5 m/s 55 -> 54, 2.0 m/s 52 -> 49 of 60 (won 2, lost 5), the robot
            as fast (0.63 -> 0.64 m/s at 0.5): not kept.
        max_width_m: farthest a foot lands to its side of the body's centre line [m]: the hip-roll
            joint 0.08 m out (robot.md: 0.047 + 0.015 + 0.018) plus the 0.48 m leg at the hip
            roll's 0.31 rad limit (0.48 sin 0.31 = 0.146): 0.22 m.
        min_width_m: nearest a foot lands to its side of the body's centre line [m] (the feet must
            not cross under the body; as ``TrackingConfig.min_width_m``).
        lateral_offset: "lip" (the nominal LIP gait's sideways DCM offset, above) or "plan" (the
            plan's, as along x).
        touchdown_target: along x, "plan": xi - c must reach the plan's touchdown DCM offset b
            (above); "phase": where the plan's own DCM now, xi_plan = p + v / omega at this
            phase of the planned step, would reach by the pendulum in the plan's time left to
            its touchdown (also the step's nominal remaining time then), so that only the
            robot's deviation from its plan moves the step. The plan's forces are not the
            pendulum's (its centre of pressure moves, its body is not a point), so "plan" also
            corrects a robot that is on its plan:
            on the plans of seed 10416 the pendulum carries the plan's own DCM from each knot of a
            single support to a touchdown DCM 2.3 cm (0.5 m/s; p90 9 cm) and 1.3 cm (2.0 m/s)
            beyond the plan's, and the robot's footholds land a median 18 mm ahead of the plan at
            0.5 m/s (4 mm at 2.0; seeds 10400-10459). "phase" on decision seeds 10400-10459
            (platforms 0.6-1.6 m; "plan" -> "phase"): 0.5 / 1.0 / 1.5 / 2.0 m/s 60 / 60 / 59 /
            51 -> 56 / 59 / 60 / 49 of 60 (2.0 m/s won 5, lost 7); the robot at 0.5 m/s 0.64 ->
            0.61 m/s. Not the default: it crosses fewer. A first version carried the plan's DCM
            by planned - elapsed instead of the plan's own time to its touchdown (they differ
            once a step was resized): 0.5 m/s 60 -> 14 (the robot 0.75 m/s), 2.0 m/s 51 -> 55.
    """

    enabled: bool = True
    duration_scale_s: float = 0.02
    foothold_scale_x_m: float = 0.014
    foothold_scale_y_m: float = 0.05
    dcm_scale_m: float = 0.005
    max_width_m: float = 0.22
    min_width_m: float = MIN_STEP_WIDTH_M
    lateral_offset: str = "lip"
    touchdown_target: str = "plan"

    def __post_init__(self) -> None:
        scales = (self.duration_scale_s, self.foothold_scale_x_m, self.foothold_scale_y_m, self.dcm_scale_m)
        if min(scales) <= 0.0:
            raise ConfigError("the step QP's scales must be > 0")
        if self.lateral_offset not in ("lip", "plan"):
            raise ConfigError(f"lateral_offset must be 'lip' or 'plan', got {self.lateral_offset!r}")
        if self.touchdown_target not in ("plan", "phase"):
            raise ConfigError(f"touchdown_target must be 'plan' or 'phase', got {self.touchdown_target!r}")


@dataclass(frozen=True)
class StepProblem:
    """One sample's step QP data (x, y per array) [m, s].

    Attributes:
        omega: the pendulum's natural frequency sqrt(g / h) [1/s].
        gap: xi - c now (2,) [m].
        reach: p_plan + b - c (2,) [m]: where xi - c must be at touchdown with the planned foothold.
        t_plan_s: the planned remaining duration of the step [s] (may be <= 0 when overdue).
        t_bounds_s: (shortest, longest) remaining duration [s].
        offset_lo, offset_hi: bounds (2,) of the foothold offset d from the planned foothold [m].
    """

    omega: float
    gap: np.ndarray
    reach: np.ndarray
    t_plan_s: float
    t_bounds_s: tuple[float, float]
    offset_lo: np.ndarray
    offset_hi: np.ndarray


@dataclass(frozen=True)
class StepSolution:
    """The step QP's answer: remaining duration [s], foothold offset (2,) [m], the DCM offset
    missed at touchdown r (2,) [m], and whether the solver reported an optimum."""

    t_remaining_s: float
    offset: np.ndarray
    dcm_error: np.ndarray
    ok: bool


def step_problem(
    cfg: StepQp,
    plan: StepPlan,
    omega: float,
    c: np.ndarray,
    xi: np.ndarray,
    b_plan: np.ndarray,
    body_y: np.ndarray,
    n_samples: int,
    duration_s: float,
    elapsed_s: float,
    planned_s: float,
    plan_dcm: tuple[np.ndarray, float] | None = None,
    t_min_s: float = 0.0,
) -> StepProblem:
    """The step QP's data in single support, ``elapsed_s`` into a step of ``n_samples`` lasting
    ``duration_s`` now and ``planned_s`` as planned: the pendulum (omega, the centre of pressure c
    (2,), xi (2,)), the plan's touchdown and its DCM offsets ``b_plan`` (2,) (x used; y with
    ``lateral_offset`` "plan"), the body's (y, v_y), and with ``touchdown_target`` "phase"
    ``plan_dcm``: the plan's DCM now (2,) and its plan time to the touchdown [s]
    (:meth:`afmpc.reference.Reference.plan_dcm`; after the step was resized or held it differs
    from ``planned_s - elapsed_s``); ``t_min_s``: the least remaining duration its swing needs
    (a late lift-off's, :attr:`afmpc.swing_config.SwingConfig.liftoff_extends`) [s]."""
    side = 1.0 if plan.width_m >= 0.0 else -1.0  # the landing foot's side of the stance foot
    b_y = b_plan[1]
    if cfg.lateral_offset == "lip":  # the periodic LIP gait's: xi lands w / (1 + sigma) inside
        b_y = -side * abs(plan.width_m) / (1.0 + np.exp(omega * plan.next_duration_s))
    t_lo = max(1.0 - elapsed_s / duration_s, 0.0) * n_samples * DT_MIN_S  # the rest at the fastest
    t_lo = max(t_lo, min(t_min_s, n_samples * DT_MAX_S - elapsed_s))
    t_hi = max(n_samples * DT_MAX_S - elapsed_s, t_lo)
    t_plan = planned_s - elapsed_s
    reach = plan.foothold[:2] + np.array([b_plan[0], b_y]) - c
    if cfg.touchdown_target == "phase":
        if plan_dcm is None:
            raise ConfigError("touchdown_target 'phase' needs the plan's DCM now (plan_dcm)")
        # the plan followed by its phase: its remaining time is also the step's nominal one
        xi_plan, t_plan = plan_dcm
        reach[0] = (xi_plan[0] - c[0]) * np.exp(omega * t_plan)
    x_lo, x_hi = (np.asarray(plan.foothold_x_range) - plan.foothold[0]).tolist()
    # sideways the foot stays within the leg's reach of the body's centre line at touchdown
    y_body = body_y[0] + body_y[1] * float(np.clip(t_plan, t_lo, t_hi))
    y_near, y_far = y_body + side * cfg.min_width_m, y_body + side * cfg.max_width_m
    return StepProblem(
        omega=omega,
        gap=xi - c,
        reach=reach,
        t_plan_s=float(t_plan),
        t_bounds_s=(float(t_lo), float(t_hi)),
        offset_lo=np.array([x_lo, min(y_near, y_far) - plan.foothold[1]]),
        offset_hi=np.array([x_hi, max(y_near, y_far) - plan.foothold[1]]),
    )


def step_qp_matrices(
    problem: StepProblem, cfg: StepQp
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The QP in z = (sigma, d_x, d_y) as 1/2 z^T H z + g^T z with bounds lo <= z <= hi: the
    weighted least squares ||M z - q||^2 of :class:`StepQp` (H = 2 M^T M, g = -2 M^T q)."""
    om = problem.omega
    t_lo, t_hi = problem.t_bounds_s
    t_hi = max(t_hi, t_lo)
    t_plan = float(np.clip(problem.t_plan_s, t_lo, t_hi))
    sigma_plan = float(np.exp(om * t_plan))
    k_t = 1.0 / (om * sigma_plan * cfg.duration_scale_s)  # d(T)/d(sigma) at the plan, per scale
    k_b = 1.0 / cfg.dcm_scale_m
    M = np.array(
        [
            [k_t, 0.0, 0.0],
            [0.0, 1.0 / cfg.foothold_scale_x_m, 0.0],
            [0.0, 0.0, 1.0 / cfg.foothold_scale_y_m],
            [k_b * problem.gap[0], -k_b, 0.0],
            [k_b * problem.gap[1], 0.0, -k_b],
        ]
    )
    q = np.array([k_t * sigma_plan, 0.0, 0.0, k_b * problem.reach[0], k_b * problem.reach[1]])
    lo = np.array([np.exp(om * t_lo), *np.minimum(problem.offset_lo, problem.offset_hi)])
    hi = np.array([np.exp(om * t_hi), *problem.offset_hi])
    return 2.0 * M.T @ M, -2.0 * M.T @ q, lo, hi


def solve_step_qp(problem: StepProblem, cfg: StepQp, solver) -> StepSolution:
    """Solve :class:`StepQp`'s problem with ``solver`` (an :class:`afmpc.qp.QpSolver`)."""
    H, g, lo, hi = step_qp_matrices(problem, cfg)
    sol = solver.solve("step", H, g, None, None, np.eye(3), lo, hi)
    z = np.clip(sol.x, lo, hi)  # within the solver's tolerance of the box already
    sigma, d = float(z[0]), z[1:].copy()
    r = problem.gap * sigma - d - problem.reach
    return StepSolution(float(np.log(sigma) / problem.omega), d, r, bool(sol.found))
