"""The feasibility check a course passes before the planner builds or solves anything."""

from __future__ import annotations

from afmpc.contact import DT_MAX_S, DT_MIN_S, KNOTS_PER_STEP
from afmpc.errors import InfeasiblePlanError
from afmpc.terrain import Terrain
from afmpc.trajopt.options import GaitLayout, TrajOptOptions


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
    toe, heel = o.limits.toe_m, o.limits.heel_m
    v = o.speed_mps
    lo = (1.0 - o.speed_tolerance) * v * KNOTS_PER_STEP * DT_MIN_S
    hi = min((1.0 + o.speed_tolerance) * v * KNOTS_PER_STEP * DT_MAX_S, o.max_step_m)
    stones = terrain.stones
    start, goal = terrain.start, terrain.goal
    start_front = start.x_max - toe - o.foot_margin_m
    goal_rear = goal.x_min + heel + o.foot_margin_m
    if start_front <= terrain.start_foot_x:
        raise InfeasiblePlanError(
            f"stone 0: the start platform ends {start.x_max - terrain.start_foot_x:.3f} m ahead of "
            f"the feet, no room for a run-up step"
        )
    if goal.x_max - toe - o.foot_margin_m < goal_rear:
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
                f"({limit:.3f} m) at {v:g} m/s with dt in [{DT_MIN_S:g}, {DT_MAX_S:g}] s"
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
