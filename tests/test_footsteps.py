"""Footstep selection before the NLP: the speed profile, stones skipped or stepped on twice, the
run-up count, knots per step, and the one-line error naming the stone (no solver runs here)."""

from __future__ import annotations

import numpy as np
import pytest

from afmpc.contact import DT_MAX_S, DT_MIN_S, KNOTS_PER_STEP, MAX_STEP_PERIOD_S, knots_for_period
from afmpc.dynamics import GRAVITY
from afmpc.errors import InfeasiblePlanError
from afmpc.terrain import Stone, Terrain
from afmpc.trajopt import TrajOptOptions, select_footsteps, speed_profile
from afmpc.trajopt.feasibility import step_violation

H = 0.55  # a CoM height [m]; the selection takes it as an argument


def course(xs: list[float], sizes: list[float] | None = None, start_m: float = 1.6) -> Terrain:
    """Stones at centres ``xs`` (lengths ``sizes``, default 0.07 m) between a start platform of
    ``start_m`` (feet 0.2 m from its rear edge, at x = 0) and a 1.2 m goal 0.24 m past the last."""
    start = Stone(x=-0.2 + start_m / 2, top=0.0, size_x=start_m, size_y=1.0, shape="flat")
    sizes = sizes if sizes is not None else [0.07] * len(xs)
    stones = [Stone(x=x, top=0.0, size_x=s, size_y=0.6, shape="flat") for x, s in zip(xs, sizes, strict=True)]
    goal_rear = xs[-1] + sizes[-1] / 2 + 0.2
    goal = Stone(x=goal_rear + 0.6, top=0.0, size_x=1.2, size_y=1.0, shape="flat")
    return Terrain((start, *stones, goal))


def stepping_stones(selection) -> list[int]:
    last = selection.layout.n_terrain_stones - 1
    return [i for i in selection.layout.stones if 0 < i < last]


def equal_gaps(gap: float, n: int = 5, start_m: float = 1.6) -> list[float]:
    first = -0.2 + start_m - 0.035 + gap
    return [first + gap * i for i in range(n)]


def test_speed_profile_rises_at_the_pendulums_limit():
    o = TrajOptOptions(speed_mps=1.5)
    p = speed_profile(course(equal_gaps(0.2)), o, H)
    d_min, d_max = o.limits.cop_interval()
    assert p.accel_mps2 == pytest.approx(-GRAVITY[2] / H * (d_max - d_min))
    assert p.speed_at(p.x0_m) == 0.0 and p.speed_at(p.x0_m + p.ramp_m + 0.1) == pytest.approx(1.5)
    for t in (0.3, 0.7, 2.0):
        assert p.time_at(p.position_at_time(t)) == pytest.approx(t)


def test_every_stone_in_order_when_every_gap_is_feasible():
    terrain = course(equal_gaps(0.22))
    sel = select_footsteps(terrain, TrajOptOptions(speed_mps=1.5), H)
    assert stepping_stones(sel) == [1, 2, 3, 4, 5]
    assert sel.layout.knots == (KNOTS_PER_STEP,) * sel.layout.n_steps  # the paper's gait at 1.5 m/s


def test_a_stone_too_close_to_the_last_is_skipped():
    # at 2 m/s a 0.08 m step would take 0.04 s, shorter than any 5-knot step: one of the pair is skipped
    xs = equal_gaps(0.22)
    xs = xs[:3] + [xs[2] + 0.08] + [x + 0.08 for x in xs[3:]]
    sel = select_footsteps(course(xs), TrajOptOptions(speed_mps=2.0), H)
    on = stepping_stones(sel)
    assert len(on) == 5 and len(set(on) & {3, 4}) == 1  # one of the close pair, every other stone
    assert set(on) >= {1, 2, 5, 6}


def test_a_long_stone_takes_two_steps():
    # a 0.5 m stone: at 0.5 m/s its usable 0.37 m would be a 0.74 s step, so the foot lands on its
    # rear and its front end; the 0.07 m stones around it take one step each
    xs = [1.6, 2.05, 2.5]
    sel = select_footsteps(course(xs, [0.07, 0.5, 0.07]), TrajOptOptions(speed_mps=0.5), H)
    assert stepping_stones(sel) == [1, 2, 2, 3]
    j = sel.layout.stones.index(2)
    long = course(xs, [0.07, 0.5, 0.07]).stones[2]
    assert long.x_min < sel.foothold_x[j] < sel.foothold_x[j + 1] < long.x_max


def test_slow_steps_get_more_knots_with_dt_in_bounds():
    sel = select_footsteps(course(equal_gaps(0.3)), TrajOptOptions(speed_mps=0.5, step_to=False), H)
    knots = np.asarray(sel.layout.knots)
    assert knots.max() > KNOTS_PER_STEP
    dt = sel.periods_s / knots
    assert np.all(dt >= DT_MIN_S - 1e-12) and np.all(dt <= DT_MAX_S + 1e-12)
    assert all(k == knots_for_period(T) for k, T in zip(knots, sel.periods_s, strict=True))
    assert knots_for_period(0.6) == 12 and knots_for_period(0.25) == KNOTS_PER_STEP


@pytest.mark.parametrize("speed", [0.5, 1.5])
def test_runup_count_follows_the_platform_length_and_the_speed(speed):
    """Run-up touchdowns on the platform's usable part at most T_run = 5 DT_MAX_S apart in the
    profile's time, as few as that allows (at least min_runup_steps); the step off the platform
    takes the profile's time from its foothold to the first stone."""
    o = TrajOptOptions(speed_mps=speed)
    t_run = KNOTS_PER_STEP * DT_MAX_S
    counts = []
    for start_m in (0.8, 1.2, 1.6, 2.4):
        terrain = course(equal_gaps(0.22, start_m=start_m), start_m=start_m)
        sel = select_footsteps(terrain, o, H)
        n = sel.layout.n_runup
        counts.append(n)
        edge = o.limits.foot_range(terrain.start.x_min, terrain.start.x_max, o.foot_margin_m)[1]
        assert np.all(sel.foothold_x[: n + 1] <= edge + 1e-9)
        t = [sel.profile.time_at(x) for x in sel.foothold_x[: n + 2]]
        assert np.all(np.diff(t[: n + 1]) <= t_run + 1e-9)
        # one touchdown fewer would need a run-up step longer than T_run
        if sel.foothold_x[n] < edge - 1e-9:  # equal times up to the first stone
            minimal = t[n + 1] / n > t_run - 1e-9
        else:  # equal times up to the edge, then the step off it
            minimal = n == 1 or t[n] / (n - 1) > t_run - 1e-9
        assert n == o.min_runup_steps or minimal
        assert sel.periods_s[n] == pytest.approx(min(t[n + 1] - t[n], o.max_step_period_s))
        assert sel.layout.knots[n] == knots_for_period(sel.periods_s[n])
    assert counts == sorted(counts) and counts[-1] > counts[0]
    if speed == 0.5:  # slower: longer to cross the same platform, so more run-up steps
        fast = select_footsteps(course(equal_gaps(0.22)), TrajOptOptions(speed_mps=1.5), H)
        assert counts[2] > fast.layout.n_runup


def test_a_slow_step_off_the_platform_leaves_from_its_edge():
    """At 0.5 m/s a first stone 0.3 m past the platform's usable front edge takes about 0.6 s: the
    last run-up touchdown is at the edge and the step off it gets the knots of the longest single
    support (10), not the run-up's 5 (which made the plan reach the stone at twice the command)."""
    o = TrajOptOptions(speed_mps=0.5)
    start_m = 1.0
    terrain = course(equal_gaps(0.22, start_m=start_m), start_m=start_m)
    edge = o.limits.foot_range(terrain.start.x_min, terrain.start.x_max, o.foot_margin_m)[1]
    xs = [edge + 0.3 + o.stone_offset_m + 0.22 * i for i in range(4)]
    terrain = course(xs, start_m=start_m)
    sel = select_footsteps(terrain, o, H)
    n = sel.layout.n_runup
    assert sel.foothold_x[n] == pytest.approx(edge)
    assert sel.layout.knots[n] == knots_for_period(MAX_STEP_PERIOD_S) == 10
    assert all(k == KNOTS_PER_STEP for k in sel.layout.knots[:n])


def test_no_feasible_sequence_names_the_stone():
    xs = equal_gaps(0.24)
    xs = xs[:3] + [x + 0.4 for x in xs[3:]]  # stone 4 is 0.64 m past stone 3, beyond the leg
    with pytest.raises(InfeasiblePlanError, match=r"^stone 4: 0\.640 m from stone 3, longer than any step"):
        select_footsteps(course(xs), TrajOptOptions(speed_mps=1.5), H)


def test_step_to_walks_a_slow_gap_in_two_half_steps():
    """With step_to, a 0.3 m gap at 0.5 m/s (a 0.6 s step) is walked in two steps of 0.3 s: the
    second foot lands beside the first on each stone after the first (the step off the platform
    is free: the NLP picks its period), at the same x; at 1.5 m/s (0.2 s steps) nothing changes;
    off, every stone takes one step."""
    terrain = course(equal_gaps(0.3))
    plain = select_footsteps(terrain, TrajOptOptions(speed_mps=0.5, step_to=False), H)
    assert stepping_stones(plain) == [1, 2, 3, 4, 5]
    sel = select_footsteps(terrain, TrajOptOptions(speed_mps=0.5), H)
    assert stepping_stones(sel) == [1, 2, 2, 3, 3, 4, 4, 5, 5]
    lay = sel.layout
    beside = [j for j in range(lay.n_steps + 1) if lay.is_beside(j)]
    assert len(beside) == 4
    for j in beside:
        assert sel.foothold_x[j] == sel.foothold_x[j - 1]
        # the passage from the stone before to this one, shared by the two steps
        assert sel.periods_s[j - 1] == pytest.approx(sel.periods_s[j - 2], rel=1e-9)
    assert np.allclose([sel.periods_s[j - 1] for j in beside], 0.3, atol=0.02)
    fast = TrajOptOptions(speed_mps=1.5)
    assert stepping_stones(select_footsteps(course(equal_gaps(0.22)), fast, H)) == [1, 2, 3, 4, 5]


def test_no_single_support_longer_than_the_longest_period():
    """A 0.3 m gap at 0.4 m/s takes 0.75 s, longer than one single support may last
    (MAX_STEP_PERIOD_S: a line foot's sideways divergence): with step_to it is walked in two steps
    of half that; without, the course is refused, naming the first stone out of reach."""
    terrain = course(equal_gaps(0.3))
    o = TrajOptOptions(speed_mps=0.4)
    sel = select_footsteps(terrain, o, H)
    assert stepping_stones(sel) == [1, 2, 2, 3, 3, 4, 4, 5, 5]
    tol = 1.0 + o.speed_tolerance
    assert np.all(sel.periods_s <= MAX_STEP_PERIOD_S + 1e-12)
    assert np.all(np.asarray(sel.layout.knots) * DT_MAX_S <= tol * MAX_STEP_PERIOD_S + 1e-9)
    with pytest.raises(InfeasiblePlanError, match=r"^stone 2: 0\.300 m from stone 1, longer than any step"):
        select_footsteps(terrain, TrajOptOptions(speed_mps=0.4, step_to=False), H)



def test_the_refusal_names_the_limit_of_the_steps_it_would_take():
    """step_violation's two-step form doubles the period bounds (each half is one single support);
    the selection reports it only for a step too slow for one single support."""
    terrain = course(equal_gaps(0.3))
    o = TrajOptOptions(speed_mps=0.4)
    one = step_violation(o, terrain, 1, 2, 0.3, 0.75, False)
    two = step_violation(o, terrain, 1, 2, 0.3, 0.75, False, halves=True)
    assert one is not None and "longer than any step (0.250 m)" in one
    assert two is None
    # too long even in two steps: the message gives the two-step limit
    msg = step_violation(TrajOptOptions(speed_mps=0.3), terrain, 1, 2, 0.45, 1.5, False, halves=True)
    assert msg is not None and "longer than any step (0.375 m)" in msg and msg.endswith("(in two steps)")
    # too short: the one-step limit is the one that matters
    short = step_violation(TrajOptOptions(speed_mps=2.0), terrain, 1, 2, 0.1, 0.05, False)
    assert short is not None and "shorter" in short and "(in two steps)" not in short
