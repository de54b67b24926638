"""The feasibility rules a course and each of its steps pass before the planner builds anything.

:func:`check_platforms` refuses platforms with no room for a step; :func:`step_violation` says why
one step between two footholds is out of reach, or None. The footstep selection
(:mod:`afmpc.trajopt.footsteps`) searches over the steps these rules allow.
"""

from __future__ import annotations

from afmpc.contact import DT_MAX_S, DT_MIN_S
from afmpc.errors import InfeasiblePlanError
from afmpc.terrain import Terrain
from afmpc.trajopt.options import TrajOptOptions


def check_platforms(terrain: Terrain, options: TrajOptOptions) -> None:
    """Refuse a start platform with no room ahead of the feet and a goal shorter than a foot."""
    o = options
    start, goal = terrain.start, terrain.goal
    if o.limits.foot_range(start.x_min, start.x_max, o.foot_margin_m)[1] <= terrain.start_foot_x:
        raise InfeasiblePlanError(
            f"stone 0: the start platform ends {start.x_max - terrain.start_foot_x:.3f} m ahead of "
            f"the feet, no room for a run-up step"
        )
    rear, front = o.limits.foot_range(goal.x_min, goal.x_max, o.foot_margin_m)
    if front < rear:
        raise InfeasiblePlanError(
            f"stone {len(terrain.stones) - 1}: the goal platform ({goal.size_x:.3f} m) is shorter "
            f"than a foot"
        )


def step_violation(
    options: TrajOptOptions,
    terrain: Terrain,
    i: int,
    j: int,
    length_m: float,
    period_s: float,
    free: bool,
    halves: bool = False,
) -> str | None:
    """Why a step from the foothold on stone ``i`` to the one on stone ``j`` (indices into
    ``terrain.stones``) is infeasible, or None; ``length_m`` is its length along x, ``period_s`` its
    period at the speed profile's pace, ``free``: one of its footholds may lie anywhere on its stone
    (a platform, a stone longer than the foot).

    Rules, conservative (they refuse only what is clearly out of reach): consecutive footholds
    differ in height by at most ``max_step_height_m``; no step is longer than ``max_step_m`` (leg
    reach). Between two stepping stones both footholds are fixed and both obey the foot-placement
    rule (6g), so the step is about pdot_x T long: its period must lie in [(1 - tol) 5 dt_min,
    (1 + tol) max_step_period_s], tol = ``speed_tolerance`` (the speed may deviate from the
    profile). A platform foothold is free (anywhere on the platform), so a step off the start
    platform's usable front edge or onto the goal's usable rear edge (any free foothold) only needs
    the reach. ``halves``: the step is walked as a step-to (``TrajOptOptions.step_to``), two single
    supports of half its period, so the period rule holds for each half.
    """
    o = options
    a, b = terrain.stones[i], terrain.stones[j]
    dz = abs(b.top - a.top)
    if dz > o.max_step_height_m:
        return f"{dz:.3f} m height change from stone {i}, more than {o.max_step_height_m:g} m"
    last = len(terrain.stones) - 1
    if free:
        if length_m <= o.max_step_m:
            return None
        where = "the start platform's usable front edge" if i == 0 else f"stone {i}"
        if j == last:
            return (
                f"the goal platform's usable rear edge is {length_m:.3f} m from {where}, more than "
                f"the longest step {o.max_step_m:.3f} m (max_step_m)"
            )
        return f"{length_m:.3f} m from {where}, more than the longest step {o.max_step_m:.3f} m (max_step_m)"
    v = length_m / period_s
    t_lo, t_hi = o.step_period_range_s
    if halves:  # each half takes half the period: the same bounds on the whole step's are twice as long
        t_lo, t_hi = 2.0 * t_lo, 2.0 * t_hi
    lo = (1.0 - o.speed_tolerance) * v * t_lo
    hi = min((1.0 + o.speed_tolerance) * v * t_hi, o.max_step_m)
    if lo <= length_m <= hi:
        return None
    why, limit = ("shorter", lo) if length_m < lo else ("longer", hi)
    return (
        f"{length_m:.3f} m from stone {i}, {why} than any step ({limit:.3f} m) at {v:.3g} m/s "
        f"with dt in [{DT_MIN_S:g}, {DT_MAX_S:g}] s and periods up to {o.max_step_period_s:g} s"
        + (" (in two steps)" if halves else "")
    )
