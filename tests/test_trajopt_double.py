"""Planned double supports (``TrajOptOptions.max_swing_knots``): the NLP's second supporting foot,
checked against the single-support rows, re-integration, the written-out contact limits and the
controller's gait schedule."""

from __future__ import annotations

import numpy as np
import pytest
from test_trajopt import equal_gap_course, reintegration_error

from afmpc.dynamics import NU, NX, SrbParams, force_index, moment_index
from afmpc.gait import BOTH
from afmpc.plan import Plan
from afmpc.tracking import plan_schedule
from afmpc.trajopt import (
    GaitLayout,
    LegKinematics,
    TrajOptOptions,
    gait_layout,
    interval_function,
    plan_trajectory,
    support_function,
)
from afmpc.trajopt.functions import G_CONTACT, G_TORQUE

SWING = 5
OPTIONS = TrajOptOptions(speed_mps=0.5, step_to=False, max_swing_knots=SWING)


@pytest.fixture(scope="module")
def slow_plan() -> Plan:
    """0.5 m/s over 0.3 m gaps, one step a stone: steps of 0.5-0.6 s, each 10-12 knots."""
    return plan_trajectory(equal_gap_course(0.3), OPTIONS)


def test_layout_counts_double_knots():
    lay = GaitLayout((0, 0, 1, 2), (5, 10, 8), 3, swing_knots=(5, 5, 8))
    assert [lay.double_knots(l) for l in range(4)] == [0, 5, 0, 0]
    assert GaitLayout((0, 0, 1, 2), (5, 10, 8), 3).double_knots(1) == 0
    for bad in ((5, 5), (0, 5, 5), (5, 11, 5)):
        with pytest.raises(ValueError, match="swing knots"):
            GaitLayout((0, 0, 1, 2), (5, 10, 8), 3, swing_knots=bad)


@pytest.mark.parametrize("on_stone", [False, True])
def test_support_rows_are_the_stance_rows(robot, on_stone):
    """The second foot's rows and cost are the stance foot's (same leg, same inputs)."""
    rng = np.random.default_rng(3)
    leg = LegKinematics(robot, 1)
    tau_max = robot.tau_max[5:]
    fn, lo, hi = interval_function(leg, tau_max, SrbParams(mass_kg=robot.mass_kg), OPTIONS, on_stone)
    sup, s_lo, s_hi = support_function(leg, tau_max, OPTIONS, on_stone)
    x, x_next = rng.normal(size=NX) * 0.1, rng.normal(size=NX)
    pf, q, u, dt = rng.normal(size=6), rng.normal(size=10) * 0.3, rng.normal(size=NU) * 20, 0.04
    g, cost = fn(x, x_next, pf, q, u, dt, np.zeros(3))
    rows, s_cost = sup(x, q, u)
    g, rows = np.asarray(g).ravel(), np.asarray(rows).ravel()
    np.testing.assert_allclose(rows, np.r_[g[G_CONTACT], g[G_TORQUE]], rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(s_lo, lo[G_CONTACT.start :])
    np.testing.assert_array_equal(s_hi, hi[G_CONTACT.start :])
    assert float(s_cost) == pytest.approx(float(cost), rel=1e-12)


def test_slow_steps_stand_on_both_feet_before_they_swing(slow_plan):
    p = slow_plan
    assert p.report.success and p.report.max_violation < 1e-6
    assert reintegration_error(p) < 1e-6
    long_steps = [l for l in range(p.n_steps) if p.step_knots[l] > SWING]
    assert long_steps, "the slow course must have steps of more than 5 knots"
    np.testing.assert_array_equal(p.step_swing_knots, np.minimum(p.step_knots, SWING))
    k = p.step_start_knots
    carried = 0
    for l in range(p.n_steps):
        s, D = int(p.step_stance[l]), int(p.step_knots[l] - p.step_swing_knots[l])
        sw = 1 - s
        # both feet in contact for D intervals, then the swing foot alone in the air
        assert np.all(p.contact[k[l] : k[l] + D, sw] == 1)
        assert np.all(p.contact[k[l] + D : k[l + 1], sw] == 0)
        assert np.all(p.contact[k[l] : k[l + 1], s] == 1)
        # the lifting foot stays where it stood through the double support
        seg = p.p_foot[k[l] : k[l] + D + 1, sw]
        np.testing.assert_allclose(seg, np.broadcast_to(seg[0], seg.shape), atol=1e-9)
        if D:
            assert p.p_foot[k[l] + D + 1, sw, 2] > seg[0, 2] + 1e-3  # then it lifts
            carried += int(np.any(p.u[k[l] : k[l] + D, force_index(sw)][:, 2] > 20.0))
        # a swinging foot pushes nothing
        np.testing.assert_array_equal(p.u[k[l] + D : k[l + 1], force_index(sw)], 0.0)
        np.testing.assert_array_equal(p.u[k[l] + D : k[l + 1], moment_index(sw)], 0.0)
    assert carried >= len(long_steps) - 1  # the second foot carries load, not just touches


def test_double_support_forces_within_the_limits(slow_plan):
    """Friction, normal force and centre of pressure written out, for both feet of a double support."""
    p, lim = slow_plan, OPTIONS.limits
    tol = 1e-6
    for k in range(p.n_intervals):
        for n in range(2):
            if not p.contact[k, n]:
                continue
            f, m = p.u[k, force_index(n)], p.u[k, moment_index(n)]
            assert lim.f_min_n - tol <= f[2] <= lim.f_max_n + tol
            assert abs(f[0]) <= lim.mu * f[2] + tol and abs(f[1]) <= lim.mu * f[2] + tol
            assert abs(m[1]) <= lim.mu * lim.yaw_moment_arm_m * f[2] + tol
            assert -lim.toe_m * f[2] - tol <= m[0] <= lim.heel_m * f[2] + tol


def test_the_plans_double_supports_reach_the_gait(slow_plan, tmp_path):
    """Saved and loaded, the plan gives the controller's schedule a held step (both feet) before
    each slow swing, of the plan's dt, the two lasting the planned step."""
    path = tmp_path / "plan.npz"
    slow_plan.save(path)
    p = Plan.load(path)
    np.testing.assert_array_equal(p.step_swing_knots, slow_plan.step_swing_knots)
    gait = plan_schedule(p)
    steps = iter(gait.steps)
    for l in range(p.n_steps):
        D = int(p.step_knots[l] - p.step_swing_knots[l])
        if D:
            hold = next(steps)
            assert hold.contact == BOTH and hold.hold and hold.n_samples == D
            assert hold.dt_s == pytest.approx(p.step_dt[l])
        step = next(steps)
        assert step.swing_foot == 1 - p.step_stance[l] and step.n_samples == p.step_swing_knots[l]
    assert gait.duration_s == pytest.approx(p.t[-1])


def test_the_option_changes_only_the_swing_counts():
    """Without the option (the paper's gait) the same course's layout has single supports only;
    with it the same footholds and knots, long steps split."""
    course = equal_gap_course(0.3)
    paper = gait_layout(course, TrajOptOptions(speed_mps=0.5, step_to=False))
    split = gait_layout(course, OPTIONS)
    assert paper.swing_knots is None and all(paper.double_knots(l) == 0 for l in range(paper.n_steps))
    assert (split.stones, split.knots) == (paper.stones, paper.knots)
    assert split.swing_knots == tuple(min(k, SWING) for k in paper.knots)


def test_cli_prints_the_double_supports(tmp_path, capsys):
    """'afmpc plan' lists the double-support knots of each step when a plan has any, and only then."""
    from afmpc.cli import main

    path = tmp_path / "course.json"
    equal_gap_course(0.3).save(path)
    args = ["plan", str(path), "--speed", "0.5", "--no-step-to", "-o", str(tmp_path / "p.npz")]
    assert main([*args, "--set", f"plan.max_swing_knots={SWING}"]) == 0
    line = next(s for s in capsys.readouterr().out.splitlines() if s.startswith("double-support knots"))
    plan = Plan.load(tmp_path / "p.npz")
    assert line.split(":")[1].split() == [str(int(n)) for n in plan.step_knots - plan.step_swing_knots]
    assert any(int(n) > 0 for n in line.split(":")[1].split())
    assert main(args) == 0
    assert "double-support" not in capsys.readouterr().out
