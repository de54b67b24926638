"""The Plan container: .npz round trip, linear interpolation, 1 kHz resampling, step schedule, plot.

Uses a small hand-made plan (two steps, two different periods), so no solver runs here.
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from afmpc.plan import Plan, PlanFileError, SolverReport, plot_plan
from afmpc.terrain import generate_course

K = 5


@pytest.fixture
def plan() -> Plan:
    rng = np.random.default_rng(0)
    step_dt = np.array([0.03, 0.045])
    dt = np.repeat(step_dt, K)
    N = dt.size
    t = np.r_[0.0, np.cumsum(dt)]
    x = rng.normal(size=(N + 1, 12))
    x[:, 3] = 1.5 * t  # CoM x
    p_foot = rng.normal(size=(N + 1, 2, 3))
    contact = np.zeros((N + 1, 2), dtype=np.int8)
    contact[:K, 0] = 1
    contact[K:N, 1] = 1
    contact[N, 0] = 1
    return Plan(
        t=t,
        dt=dt,
        x=x,
        p_foot=p_foot,
        q=rng.normal(size=(N + 1, 10)),
        u=rng.normal(size=(N, 10)),
        contact=contact,
        step_dt=step_dt,
        step_stance=np.array([0, 1]),
        step_stone=np.array([0, 1, 2]),
        mass_kg=11.0,
        inertia=np.diag([0.5413, 0.52, 0.0691]),
        gravity=np.array([0.0, 0.0, -9.81]),
        speed_mps=1.5,
        terrain_json=json.dumps(generate_course(0, 1).to_dict()),
        report=SolverReport("ipopt", "Solve_Succeeded", True, 12, 0.25, 1.2, 3e-9, 4.5, 1.4, 0),
    )


@pytest.fixture
def slow_plan(plan) -> Plan:
    """The fixture's plan with 5 and 12 knots in its two steps (a 0.54 s second step)."""
    knots = np.array([5, 12])
    dt = np.repeat(plan.step_dt, knots)
    N = dt.size
    contact = np.zeros((N + 1, 2), dtype=np.int8)
    contact[:5, 0] = 1
    contact[5:N, 1] = 1
    contact[N, 0] = 1
    rng = np.random.default_rng(1)
    return replace(
        plan, t=np.r_[0.0, np.cumsum(dt)], dt=dt, x=rng.normal(size=(N + 1, 12)),
        p_foot=rng.normal(size=(N + 1, 2, 3)), q=rng.normal(size=(N + 1, 10)),
        u=rng.normal(size=(N, 10)), contact=contact, step_knots=knots, step_swing_knots=knots,
    )


def test_save_load_round_trip(plan, tmp_path):
    path = tmp_path / "plan.npz"
    plan.save(path)
    with np.load(path) as f:
        for key in ("t", "dt", "x", "p_foot", "q", "u", "contact", "step_dt", "mass_kg",
                    "inertia", "speed_mps", "terrain_json"):
            assert key in f.files
    loaded = Plan.load(path)
    for key in ("t", "dt", "x", "p_foot", "q", "u", "contact", "step_dt", "step_stance",
                "step_stone", "inertia", "gravity"):
        np.testing.assert_array_equal(getattr(loaded, key), getattr(plan, key))
    assert loaded.mass_kg == plan.mass_kg and loaded.speed_mps == plan.speed_mps
    assert loaded.terrain_json == plan.terrain_json
    assert loaded.report == plan.report
    assert loaded.terrain() == generate_course(0, 1)


def test_per_step_knots_round_trip_and_old_files_load(slow_plan, plan, tmp_path):
    path = tmp_path / "slow.npz"
    slow_plan.save(path)
    loaded = Plan.load(path)
    np.testing.assert_array_equal(loaded.step_knots, [5, 12])
    np.testing.assert_allclose(loaded.step_periods, [5 * 0.03, 12 * 0.045])
    # a file from before per-step knot counts (no step_knots, no new report keys): 5 per step
    old = tmp_path / "old.npz"
    plan.save(old)
    with np.load(old) as f:
        data = {k: f[k] for k in f.files if k not in ("step_knots", "step_swing_knots",
                                                     "report_first_stone_speed_mps",
                                                     "report_full_speed_stone")}
    np.savez(old, **data)
    legacy = Plan.load(old)
    np.testing.assert_array_equal(legacy.step_knots, [5, 5])
    np.testing.assert_array_equal(legacy.step_swing_knots, [5, 5])  # and single supports only
    assert np.isnan(legacy.report.first_stone_speed_mps) and legacy.report.full_speed_stone == -1
    with pytest.raises(PlanFileError, match="do not add up"):
        replace(slow_plan, step_knots=np.array([5, 5]))
    with pytest.raises(PlanFileError, match="step_swing_knots"):
        replace(slow_plan, step_swing_knots=np.array([5, 13]))


def test_step_schedule_and_gait_follow_the_step_knots(slow_plan):
    from afmpc.tracking import plan_schedule

    steps = slow_plan.step_schedule()
    assert [s.n_knots for s in steps] == [5, 12]
    assert steps[1].t_start == pytest.approx(0.15) and steps[1].duration == pytest.approx(0.54)
    np.testing.assert_array_equal(steps[1].foothold, slow_plan.p_foot[5, 1])
    np.testing.assert_array_equal(steps[1].swing_target, slow_plan.p_foot[17, 0])
    gait = plan_schedule(slow_plan)
    assert [s.n_samples for s in gait.steps] == [5, 12]
    np.testing.assert_allclose(gait.step_t, [0.0, 0.15, 0.69])


def test_load_rejects_foreign_and_missing_files(tmp_path):
    with pytest.raises(PlanFileError, match="cannot read"):
        Plan.load(tmp_path / "nope.npz")
    other = tmp_path / "other.npz"
    np.savez(other, t=np.zeros(3))
    with pytest.raises(PlanFileError, match="missing dt"):
        Plan.load(other)


def test_interpolate_is_linear_between_knots(plan):
    for k in (0, 3, 5, 7):
        x, p, c = plan.interpolate(plan.t[k])
        np.testing.assert_allclose(x, plan.x[k], atol=1e-12)
        np.testing.assert_allclose(p, plan.p_foot[k], atol=1e-12)
        np.testing.assert_array_equal(c, plan.contact[k])
    k = 6  # an interval of the second step
    tm = plan.t[k] + 0.25 * plan.dt[k]
    x, p, c = plan.interpolate(tm)
    np.testing.assert_allclose(x, 0.75 * plan.x[k] + 0.25 * plan.x[k + 1], atol=1e-12)
    np.testing.assert_allclose(p, 0.75 * plan.p_foot[k] + 0.25 * plan.p_foot[k + 1], atol=1e-12)
    np.testing.assert_array_equal(c, [0, 1])
    # outside the plan the end knots are held
    np.testing.assert_allclose(plan.interpolate(-1.0)[0], plan.x[0])
    x, p, c = plan.interpolate(plan.duration + 1.0)
    np.testing.assert_allclose(x, plan.x[-1])
    np.testing.assert_array_equal(c, plan.contact[-1])


def test_interpolation_is_the_hand_blend_at_random_times(plan):
    """scipy's degree-1 spline equals locating the interval and blending its two knots."""
    rng = np.random.default_rng(5)
    for t in rng.uniform(-0.1, plan.duration + 0.1, 50):
        k = int(np.clip(np.searchsorted(plan.t, t, side="right") - 1, 0, plan.n_intervals - 1))
        s = float(np.clip((t - plan.t[k]) / plan.dt[k], 0.0, 1.0))
        x, p, c = plan.interpolate(t)
        np.testing.assert_allclose(x, (1 - s) * plan.x[k] + s * plan.x[k + 1], rtol=0, atol=1e-12)
        np.testing.assert_allclose(p, (1 - s) * plan.p_foot[k] + s * plan.p_foot[k + 1], rtol=0, atol=1e-12)
        np.testing.assert_array_equal(c, plan.contact[k + 1] if s >= 1.0 else plan.contact[k])


def test_resample_1khz_matches_interpolate(plan):
    traj = plan.resample(1000)
    assert traj.t.size == int(np.floor(plan.duration * 1000 + 1e-9)) + 1
    np.testing.assert_allclose(np.diff(traj.t), 1e-3, atol=1e-12)
    for i in (0, 17, 80, 149, traj.t.size - 1):
        x, p, c = plan.interpolate(traj.t[i])
        np.testing.assert_allclose(traj.x[i], x, atol=1e-12)
        np.testing.assert_allclose(traj.p_foot[i], p, atol=1e-12)
        np.testing.assert_array_equal(traj.contact[i], c)
    # the CoM x reference is the knots' straight line (1.5 t here)
    np.testing.assert_allclose(traj.x[:, 3], 1.5 * traj.t, atol=1e-12)
    # contact switches at the end of the first step (5 x 30 ms)
    assert traj.contact[149, 0] == 1 and traj.contact[150, 1] == 1
    with pytest.raises(ValueError):
        plan.resample(0)


def test_step_schedule(plan):
    steps = plan.step_schedule()
    assert [s.index for s in steps] == [0, 1]
    assert steps[0].t_start == 0.0 and steps[1].t_start == pytest.approx(0.15)
    assert [s.duration for s in steps] == pytest.approx([0.15, 0.225])
    assert [s.stance for s in steps] == [0, 1]
    np.testing.assert_array_equal(steps[1].foothold, plan.p_foot[5, 1])
    np.testing.assert_array_equal(steps[0].swing_target, plan.p_foot[5, 1])
    np.testing.assert_array_equal(steps[1].swing_target, plan.p_foot[10, 0])
    assert plan.footholds().shape == (3, 3)
    assert plan.n_steps == 2 and plan.n_intervals == 10
    np.testing.assert_array_equal(plan.step_knots, [5, 5])


def test_plot_writes_a_png(plan, tmp_path):
    path = plot_plan(plan, tmp_path / "plan.png")
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_states_are_interpolate_bit_for_bit(plan):
    """The horizon's reference read in one spline evaluation (PlanReference.x_ref) equals one
    interpolate per time, bit for bit: at knots, between them and outside the plan."""
    rng = np.random.default_rng(6)
    t = np.concatenate([rng.uniform(-0.1, plan.duration + 0.1, 200), plan.t])
    x = plan.states(t)
    assert x.shape == (t.size, 12)
    assert x.tobytes() == np.array([plan.interpolate(ti)[0] for ti in t]).tobytes()


def test_interpolate_reads_the_spline_bit_for_bit(plan):
    """Plan.interpolate evaluates the degree-1 spline itself (no BSpline call per tick): the same
    bits as BSpline at knots, between them, at the ends and at times a rounding away from knots."""
    rng = np.random.default_rng(7)
    inside = rng.uniform(0.0, plan.duration, 2000)
    near = np.concatenate([np.nextafter(plan.t, -np.inf), np.nextafter(plan.t, np.inf)])
    t = np.clip(np.concatenate([inside, plan.t, near]), plan.t[0], plan.t[-1])
    for ti in t:
        assert plan._spline_at(float(ti)).tobytes() == plan._spline(float(ti)).tobytes(), ti
