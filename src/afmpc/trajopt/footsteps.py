"""Footstep selection before the NLP: the speed profile, which stones to step on, the run-up, the
knots of every step; the gait layout (:class:`GaitLayout`) follows from it.

* Speed profile (:class:`SpeedProfile`): from rest the speed rises at the fastest rate a linear
  inverted pendulum of the nominal CoM height h allows, a = (g / h) (d_max - d_min), the CoM's
  acceleration with its projection at one end of the platform's centre-of-pressure range and the
  centre of pressure at the other (``ContactLimits.cop_interval``), until the command. Where the
  start platform is too short for that, the profile keeps accelerating over the stones.
* Selection (:func:`select_footsteps`): a shortest path over the stepping stones, the start
  platform's usable front edge and the goal platform's rear edge. A step between two stones is
  allowed by :func:`afmpc.trajopt.feasibility.step_violation` at the profile's speed there; the
  path steps on as many stones as it can (each skipped stone costs more than any period) and then
  keeps every step's period nearest the middle of its allowed range (sum of log(T / T_mid)^2).
  With ``TrajOptOptions.step_to`` a step between two stepping stones may instead be two steps of
  half its period: one onto the stone halfway through the body's passage, one beside it (both
  feet on the stone), chosen where their two period terms sum lower (steps over about 0.34 s) or
  where the step is too slow for one single support (the period rule holds for each half).
* Run-up: ``ceil(t_D / T_run) - 1`` touchdowns on the start platform (at least ``min_runup_steps``),
  t_D the profile's time to the first selected stone and T_run = 5 ``DT_MAX_S``, the paper's longest
  step (0.25 s: the count of the former 0.25 m run-up steps at 1.5 m/s). Run-up steps at the stones'
  rhythm instead (0.3-0.4 s at 0.5 m/s) started from rest in single support with a lateral fall the
  robot did not follow: on seeds 6000-6009 at 0.5 m/s all 10 fell on the start platform at 0.9 s;
  with 0.25 s steps seed 6000 walked the platform. The touchdowns lie where the profile is at equal
  times. Where the last of them would lie beyond the platform's usable front edge (a first stone far
  from the platform at a slow speed), they are spread at equal times up to the edge instead
  (``ceil(t_E / T_run)``, t_E the profile's time there) and the step off the platform leaves from
  the edge: its period is the profile's time from there (within ``step_period_range_s``), with the
  knots of that period. Before, the NLP had to hold that foothold at the edge while the step kept
  the run-up's 5 knots (at most 0.25 s for 0.2-0.35 m at 0.5 m/s). Decision seeds 10200-10259
  (platforms 0.6-1.6 m): crossed 55 -> 54 of 60 at 0.5 m/s (won 1, lost 2) and 60 -> 60 at 1.0 m/s,
  the median landing foot pitch 0.149 -> 0.110 and 0.106 -> 0.101 rad. It changes every layout at
  0.5 m/s, 62 of 100 at 1.0 m/s and 3 of 100 at 1.5 and 2.0 m/s (seeds 7000-7099), where it crossed
  90 / 99 / 97 / 96 -> 91 / 99 / 97 / 95 of 100 at 0.5 / 1.0 / 1.5 / 2.0 m/s (landing pitch 0.148 ->
  0.112 rad at 0.5 m/s). The plan still reaches the first stone at 0.5-1.0 m/s for a 0.5 m/s command
  (median 0.705 against 0.717 on seeds 10200-10259, 0.77 against 0.79 on 7000-7099): a 0.3 m single
  support over one point foot touches down at least omega L / 2 = 0.8 m/s fast whatever its period.
* Knots: each step takes :func:`afmpc.contact.knots_for_period` of its estimated period, so its dt
  stays in [DT_MIN_S, DT_MAX_S] with one dt per step. That leaves a step little room to grow
  (its dt is near DT_MAX_S), and at 0.5 m/s the plans cross the stones at 0.54-0.58 m/s (seeds
  9800-9807) and the robot at 0.64. Measured and not kept: knots for 1.25 times the estimated
  period (``speed_tolerance`` of room to lengthen): the plans cross at 0.48-0.53 m/s and the
  robot at 0.58 m/s, but only 74 of 100 courses were crossed, against 91 (0.5 m/s, decision
  seeds 9700-9799, single supports up to 0.8 s; 11 of the 26 failures with the trunk too low).
  With single supports at most 0.5 s (the room capped there) it crossed 95 of those 100, the
  same count (won 4, lost 4), the robot at 0.60 m/s instead of 0.63: the collapse was the longer
  single supports'. It changes every layout at every speed (run-up steps of 0.2-0.25 s get a
  sixth knot); on the same seeds at 1.0 / 1.5 / 2.0 m/s it crossed 90 / 98 / 89 against 100 /
  96 / 85 (1.0 m/s: 10 lost, none won, 4 with the trunk too low), so it was not kept.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from afmpc.contact import DT_MAX_S, KNOTS_PER_STEP, knots_for_period
from afmpc.dynamics import GRAVITY
from afmpc.errors import InfeasiblePlanError
from afmpc.terrain import Terrain
from afmpc.trajopt.feasibility import check_platforms, step_violation
from afmpc.trajopt.options import GaitLayout, TrajOptOptions

#: The paper's longest step, KNOTS_PER_STEP knots at DT_MAX_S [s]: the run-up's steps and the goal
#: platform's step length at the profile's speed there.
PAPER_STEP_S = KNOTS_PER_STEP * DT_MAX_S

#: Cost of one skipped stone in the selection, above any sum of period terms (lexicographic).
_SKIP_COST = 1e6


@dataclass(frozen=True)
class SpeedProfile:
    """Forward speed from rest at constant acceleration up to the command, along the course.

    Attributes:
        speed_mps: the command [m/s]. accel_mps2: the acceleration [m/s^2].
        x0_m: where the profile starts at rest (the start feet) [m].
    """

    speed_mps: float
    accel_mps2: float
    x0_m: float

    @property
    def ramp_s(self) -> float:
        """Time to reach the command [s]."""
        return self.speed_mps / self.accel_mps2

    @property
    def ramp_m(self) -> float:
        """Distance to reach the command [m]."""
        return 0.5 * self.speed_mps * self.ramp_s

    def time_at(self, x_m: float) -> float:
        """Time the profile passes x [s]."""
        s = max(x_m - self.x0_m, 0.0)
        if s <= self.ramp_m:
            return math.sqrt(2.0 * s / self.accel_mps2)
        return self.ramp_s + (s - self.ramp_m) / self.speed_mps

    def speed_at_time(self, t_s: np.ndarray | float) -> np.ndarray:
        """Speed at time t [m/s]."""
        return np.minimum(self.speed_mps, self.accel_mps2 * np.maximum(t_s, 0.0))

    def position_at_time(self, t_s: float) -> float:
        """Position at time t [m]."""
        t = max(t_s, 0.0)
        if t <= self.ramp_s:
            return self.x0_m + 0.5 * self.accel_mps2 * t * t
        return self.x0_m + self.ramp_m + self.speed_mps * (t - self.ramp_s)

    def speed_at(self, x_m: float) -> float:
        """Speed at x [m/s]."""
        return float(self.speed_at_time(self.time_at(x_m)))


def speed_profile(terrain: Terrain, options: TrajOptOptions, com_height_m: float) -> SpeedProfile:
    """The fastest rise to the command the pendulum's centre-of-pressure range allows (module doc)."""
    d_min, d_max = options.limits.cop_interval()
    accel = float(-GRAVITY[2]) / com_height_m * (d_max - d_min)
    return SpeedProfile(options.speed_mps, accel, terrain.start_foot_x)


@dataclass(frozen=True)
class FootstepSelection:
    """The selection's result: the NLP's layout and the guesses that go with it.

    Attributes:
        layout: footholds' stones and knots per step.
        foothold_x: (S+1,) estimated foothold x positions [m] (platform footholds: where the
            profile is at the step's end; stones: their foothold).
        periods_s: (S,) estimated step periods [s].
        profile: the speed profile.
    """

    layout: GaitLayout
    foothold_x: np.ndarray
    periods_s: np.ndarray
    profile: SpeedProfile

    def knot_times(self) -> np.ndarray:
        """(N+1,) estimated knot times [s]."""
        return self.layout.knot_times(self.periods_s / np.asarray(self.layout.knots))


@dataclass(frozen=True)
class _Node:
    """A candidate foothold: its stone, foot-centre x [m], and whether it is free (a platform or a
    stone that holds the whole foot: anywhere on it) or fixed (a stepping stone's centre)."""

    stone: int
    x: float
    free: bool


def _nodes(terrain: Terrain, options: TrajOptOptions) -> list[_Node]:
    """The start platform's usable front edge; per stepping stone its centre foothold, or, on a
    stone long enough for the whole foot and margins, its usable rear and front ends (one step or
    two on it); the goal platform's usable rear edge."""
    o = options
    last = len(terrain.stones) - 1

    def usable(stone) -> tuple[float, float]:
        return o.limits.foot_range(stone.x_min, stone.x_max, o.foot_margin_m)

    nodes = [_Node(0, usable(terrain.start)[1], True)]
    for i in range(1, last):
        s = terrain.stones[i]
        rear, front = usable(s)
        if front > rear:
            nodes += [_Node(i, rear, True), _Node(i, front, True)]
        else:
            nodes.append(_Node(i, s.x - o.stone_offset_m, False))
    nodes.append(_Node(last, usable(terrain.goal)[0], True))
    return nodes


def _select_stones(
    terrain: Terrain, options: TrajOptOptions, profile: SpeedProfile
) -> list[tuple[int, float, bool]]:
    """(stone, foothold x, twice) of the footholds between the platforms, in order (the shortest
    path of the module doc; twice: both feet land on the stone, with ``TrajOptOptions.step_to``)."""
    o = options
    nodes = _nodes(terrain, o)
    times = [profile.time_at(n.x) for n in nodes]
    t_lo, t_hi = o.step_period_range_s
    t_mid = math.sqrt(t_lo * t_hi)
    best = np.full(len(nodes), np.inf)
    prev = np.full(len(nodes), -1)
    twice = np.zeros(len(nodes), dtype=bool)  # the path reaches the node in two steps
    best[0] = 0.0

    def violation(i: int, j: int, halves: bool = False) -> str | None:
        a, b = nodes[i], nodes[j]
        free = a.free or b.free
        return step_violation(o, terrain, a.stone, b.stone, b.x - a.x, times[j] - times[i], free, halves)

    for j in range(1, len(nodes)):
        for i in range(j):
            if not np.isfinite(best[i]) or nodes[j].x <= nodes[i].x:
                continue
            period = times[j] - times[i]
            fixed = not (nodes[i].free or nodes[j].free)  # else the NLP chooses the period
            skipped = nodes[j].stone - nodes[i].stone - 1
            if violation(i, j) is None:
                cost = best[i] + _SKIP_COST * skipped + (math.log(period / t_mid) ** 2 if fixed else 0.0)
                if cost < best[j]:
                    best[j], prev[j], twice[j] = cost, i, False
            # step-to: a step onto the stone and one beside it, half the period each, so the
            # period rule holds for each half (a gap too slow for one single support may be
            # walked in two); halving must not cross the shortest period.
            half = 0.5 * period
            if fixed and o.step_to and t_lo <= half and violation(i, j, halves=True) is None:
                cost = best[i] + _SKIP_COST * skipped + 2.0 * math.log(half / t_mid) ** 2
                if cost < best[j]:
                    best[j], prev[j], twice[j] = cost, i, True
    if not np.isfinite(best[-1]):
        # name the first stone past the farthest reachable foothold, and why it is out of reach
        r = max(k for k in range(len(nodes)) if np.isfinite(best[k]))
        j = next(k for k in range(r, len(nodes)) if nodes[k].stone > nodes[r].stone)
        # a step too slow for one single support fails as a step-to: say why in two steps
        slow = times[j] - times[r] > (1.0 + o.speed_tolerance) * t_hi
        raise InfeasiblePlanError(f"stone {nodes[j].stone}: {violation(r, j, halves=o.step_to and slow)}")
    path, j = [], prev[-1]
    while j > 0:
        path.append((nodes[j].stone, nodes[j].x, bool(twice[j])))
        j = prev[j]
    return path[::-1]


def _runup_times(
    terrain: Terrain, options: TrajOptOptions, profile: SpeedProfile, first_x: float
) -> list[float]:
    """Profile times of the initial stance and the run-up touchdowns (module doc): equal times up
    to the first selected foothold past the platform (at ``first_x``); where the last of them would
    lie beyond the platform's usable front edge, equal times up to the edge instead, and the step
    off the platform leaves from the edge (its period the profile's time from there)."""
    o = options
    t_run = PAPER_STEP_S
    t_first = profile.time_at(first_x)
    if o.runup_steps is not None:
        n_runup = o.runup_steps
    else:
        n_runup = max(o.min_runup_steps, math.ceil(t_first / t_run - 1e-9) - 1)
    edge = o.limits.foot_range(terrain.start.x_min, terrain.start.x_max, o.foot_margin_m)[1]
    t_edge = profile.time_at(edge)
    if t_first * n_runup / (n_runup + 1) <= t_edge + 1e-9:
        return [t_first * j / (n_runup + 1) for j in range(n_runup + 1)]
    if o.runup_steps is None:
        n_runup = max(o.min_runup_steps, math.ceil(t_edge / t_run - 1e-9))
    return [t_edge * j / n_runup for j in range(n_runup + 1)]


def select_footsteps(terrain: Terrain, options: TrajOptOptions, com_height_m: float) -> FootstepSelection:
    """Stones, run-up, goal steps and knots for a (nominal) course; see the module doc.

    Raises:
        InfeasiblePlanError: no sequence of feasible steps crosses the course (names the stone).
    """
    o = options
    check_platforms(terrain, o)
    profile = speed_profile(terrain, o, com_height_m)
    chosen = _select_stones(terrain, o, profile)
    goal_index = len(terrain.stones) - 1
    goal_rear, goal_front = o.limits.foot_range(terrain.goal.x_min, terrain.goal.x_max, o.foot_margin_m)
    stone_x = [x for _, x, _ in chosen]
    first_x = stone_x[0] if stone_x else goal_rear
    times = _runup_times(terrain, o, profile, first_x)
    x = [profile.position_at_time(t) for t in times]
    times = [profile.time_at(xi) for xi in x]
    stones = [0] * len(x)
    for stone, xs, both in chosen:
        t = profile.time_at(xs)
        if both:  # the first foot lands halfway through the body's passage, the second beside it
            x.append(xs)
            times.append(0.5 * (times[-1] + t))
            stones.append(stone)
        x.append(xs)
        times.append(t)
        stones.append(stone)
    last = x[-1]
    v_goal = profile.speed_at(goal_rear)
    goal_len = min(v_goal * PAPER_STEP_S, (goal_front - goal_rear) / max(o.goal_steps - 1, 1))
    goal_x = [max(goal_rear, last + 1e-3) + goal_len * j for j in range(o.goal_steps)]
    x += goal_x
    times += [profile.time_at(xi) for xi in goal_x]
    stones += [goal_index] * o.goal_steps
    x_arr = np.array(x)
    periods = np.clip(np.diff(times), *o.step_period_range_s)
    stones = tuple(stones)
    knots = tuple(knots_for_period(T) for T in periods)
    swing = None if o.max_swing_knots is None else tuple(min(k, o.max_swing_knots) for k in knots)
    layout = GaitLayout(stones, knots, len(terrain.stones), o.first_stance_leg, swing)
    return FootstepSelection(layout, x_arr, periods, profile)
