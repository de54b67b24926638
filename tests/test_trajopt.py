"""The adaptive-frequency trajectory optimization: symbolic twins, the optimum's physics, errors, CLI.

The physical checks re-derive every property of a solved plan with independent code: the numpy
discretization of ``afmpc.dynamics``, ``RobotModel.leg_ik`` and Pinocchio's Jacobians.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from afmpc.cli import main
from afmpc.contact import DT_MAX_S, DT_MIN_S
from afmpc.dynamics import (
    NX,
    NX_AUG,
    P_C,
    THETA,
    V_C,
    SrbParams,
    discrete_horizon_matrices,
    discrete_step_matrices,
    foot_input_index,
    force_index,
    moment_index,
)
from afmpc.errors import ConfigError, InfeasiblePlanError, SolverError
from afmpc.terrain import CourseParams, Stone, Terrain, generate_course
from afmpc.trajopt import (
    KNOTS_PER_STEP,
    LegKinematics,
    TrajOptOptions,
    discrete_step_function,
    plan_trajectory,
)

K = KNOTS_PER_STEP
OPTIONS = TrajOptOptions()
LIMITS = OPTIONS.limits


def equal_gap_course(gap: float, n: int = 4) -> Terrain:
    """Flat stones at equal centre distances, platforms laid out as ``generate_course`` does."""
    start = Stone(x=0.6, top=0.0, size_x=1.6, size_y=1.0, shape="flat")
    xs = start.x_max - 0.035 + gap * np.arange(1, n + 1)
    stones = [Stone(x=float(x), top=0.0, size_x=0.07, size_y=0.6, shape="flat") for x in xs]
    goal_rear = float(xs[-1]) + gap - 0.035
    goal = Stone(x=goal_rear + 0.6, top=0.0, size_x=1.2, size_y=1.0, shape="flat")
    return Terrain((start, *stones, goal))


@pytest.fixture(scope="module")
def course() -> Terrain:
    return generate_course(3, 4)


@pytest.fixture(scope="module")
def plan(course):
    return plan_trajectory(course)


def trunk_configuration(x: np.ndarray, q: np.ndarray) -> np.ndarray:
    q_pin = np.empty(17)
    q_pin[0:3] = x[P_C]
    q_pin[3:7] = pin.Quaternion(pin.rpy.rpyToMatrix(*x[THETA])).coeffs()
    q_pin[7:] = q
    return q_pin


# ------------------------------------------------------------------ symbolic twins
def test_casadi_fk_matches_pinocchio(robot):
    rng = np.random.default_rng(0)
    fks = [LegKinematics(robot, n).function for n in range(2)]
    for _ in range(20):
        rpy = rng.uniform(-0.4, 0.4, 3)
        p_c = rng.uniform(-1, 1, 3)
        q = rng.uniform(robot.q_min, robot.q_max)
        q_pin = trunk_configuration(np.r_[rpy, p_c, np.zeros(6)], q)
        robot.update(q_pin)
        feet = robot.foot_positions()
        rot = robot.foot_rotations()
        hips = robot.hip_positions()
        J = robot.foot_jacobians()
        for n in range(2):
            p_sole, axis, p_hip, J_lin, J_ang, _ = (
                np.asarray(v) for v in fks[n](rpy, p_c, q[5 * n : 5 * n + 5])
            )
            cols = slice(6 + 5 * n, 11 + 5 * n)
            np.testing.assert_allclose(p_sole.ravel(), feet[n], atol=1e-12)
            np.testing.assert_allclose(axis.ravel(), rot[n][:, 0], atol=1e-12)
            np.testing.assert_allclose(p_hip.ravel(), hips[n], atol=1e-12)
            np.testing.assert_allclose(J_lin, J[n, :3, cols], atol=1e-12)
            np.testing.assert_allclose(J_ang, J[n, 3:, cols], atol=1e-12)


def test_casadi_discrete_step_matches_numpy():
    rng = np.random.default_rng(1)
    params = SrbParams()
    step = discrete_step_function(params)
    for _ in range(20):
        x = rng.normal(size=NX) * 0.5
        u = rng.normal(size=10) * 50
        p_feet = rng.normal(size=(2, 3))
        dt = rng.uniform(0.02, 0.05)
        A, B = discrete_step_matrices(x[2], x[P_C], p_feet, dt, params)
        x_aug = np.r_[x, params.gravity]
        expected = (A @ x_aug + B @ u)[:NX]
        got = np.asarray(step(x, u, p_feet.ravel(), dt, np.zeros(3))).ravel()
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)
        # with gravity's moment about p_c from an offset CoM, as the MPC's horizon matrices
        r = rng.normal(scale=0.05, size=3)
        A, B = (m[0] for m in discrete_horizon_matrices(
            x[2:3], x[P_C][None], p_feet[None], np.array([dt]), params, com_offset=r
        ))
        expected = (A @ x_aug + B @ u)[:NX]
        got = np.asarray(step(x, u, p_feet.ravel(), dt, r)).ravel()
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)
    assert A.shape == (NX_AUG, NX_AUG)


def test_casadi_com_offset_matches_pinocchio(robot):
    """The knots' CoM offset (the gravity-moment term's lever): Pinocchio's whole-body CoM - p_c."""
    rng = np.random.default_rng(2)
    fks = [LegKinematics(robot, n).function for n in range(2)]
    for _ in range(10):
        rpy, p_c = rng.uniform(-0.3, 0.3, 3), rng.normal(size=3)
        q = rng.uniform(robot.q_min, robot.q_max)
        robot.update(trunk_configuration(np.r_[rpy, p_c, np.zeros(6)], q))
        com = robot.com_position()
        moment = sum(np.asarray(fks[n](rpy, p_c, q[5 * n : 5 * n + 5])[5]).ravel() for n in range(2))
        np.testing.assert_allclose(moment / robot.mass_kg, com - p_c, rtol=0, atol=1e-12)


# ------------------------------------------------------------------ the optimum
def test_equal_gaps_give_equal_periods():
    gap = 0.24
    p = plan_trajectory(equal_gap_course(gap))
    on_stones = [l for l in range(p.n_steps) if 0 < p.step_stone[l] < 5]
    assert len(on_stones) == 4
    T = p.step_periods[on_stones]
    np.testing.assert_allclose(T, gap / OPTIONS.speed_mps, rtol=0.05)
    assert np.ptp(T) < 0.05 * T.mean()


def test_plan_converged_and_starts_standing(plan, course, robot):
    r = plan.report
    assert r.success and r.status == "Solve_Succeeded"
    assert r.max_violation < 1e-6
    x0 = plan.x[0]
    np.testing.assert_allclose(x0[V_C], 0.0, atol=1e-9)
    np.testing.assert_allclose(x0[THETA], 0.0, atol=1e-9)
    np.testing.assert_allclose(plan.p_foot[0, :, 0], course.start_foot_x, atol=1e-9)
    height = x0[5] - plan.p_foot[0, :, 2].mean()
    assert height == pytest.approx(robot.nominal_com_height_m(), abs=1e-6)
    # end condition: on the goal platform at the commanded speed, level
    assert plan.x[-1, 9] == pytest.approx(OPTIONS.speed_mps, abs=1e-6)
    np.testing.assert_allclose(plan.x[-1, THETA], 0.0, atol=1e-6)
    assert course.goal.contains(*plan.p_foot[-1, 0, :2]) and course.goal.contains(
        *plan.p_foot[-1, 1, :2]
    )


def reintegration_error(plan) -> float:
    """Largest difference between the knots and the numpy twin of the planner's discretization
    (same frozen yaw and lever arms) run from each knot with the plan's input and dt."""
    params = SrbParams(mass_kg=plan.mass_kg, inertia_body=plan.inertia, gravity=plan.gravity)
    worst = 0.0
    for k in range(plan.n_intervals):
        x = plan.x[k]
        A, B = discrete_step_matrices(x[2], x[P_C], plan.p_foot[k], plan.dt[k], params)
        x_next = (A @ np.r_[x, params.gravity] + B @ plan.u[k])[:NX]
        worst = max(worst, float(np.max(np.abs(x_next - plan.x[k + 1]))))
    return worst


def assert_one_dt_per_step_in_bounds(plan) -> None:
    assert np.all(plan.dt >= DT_MIN_S - 1e-8) and np.all(plan.dt <= DT_MAX_S + 1e-8)
    np.testing.assert_array_equal(plan.dt, np.repeat(plan.step_dt, plan.step_knots))
    np.testing.assert_allclose(np.diff(plan.t), plan.dt, atol=1e-12)


def test_reintegrated_dynamics_reproduce_the_plan(plan):
    """The continuous model is checked in ``test_trajopt_continuous.py``."""
    assert reintegration_error(plan) < 1e-6


def test_dt_within_bounds_and_equal_within_a_step(plan):
    assert_one_dt_per_step_in_bounds(plan)
    np.testing.assert_array_equal(plan.step_knots, K)  # the paper's 5 knots a step at 1.5 m/s
    # the periods adapt: stones at different distances need different steps
    assert np.ptp(plan.step_dt) > 0.005


def test_touchdowns_lie_on_their_stones(plan, course):
    nominal = course.nominal()
    P = plan.footholds()
    for j, p in enumerate(P):
        i = int(plan.step_stone[j])
        for terrain in (nominal, course):
            stone = terrain.stones[i]
            assert stone.contains(p[0], p[1]), (j, i, p)
        if 0 < i < len(course.stones) - 1:
            # a stepping stone: the line foot's middle on its (nominal) centre, the sole on its top
            mid = p[0] + 0.5 * (LIMITS.toe_m - LIMITS.heel_m)
            assert mid == pytest.approx(nominal.stones[i].x, abs=1e-9)
            assert p[2] == pytest.approx(nominal.stones[i].top, abs=1e-9)
        else:
            # a platform: the whole line foot on it
            stone = course.stones[i]
            assert stone.x_min <= p[0] - LIMITS.heel_m and p[0] + LIMITS.toe_m <= stone.x_max
    # every stepping stone is stepped on, in order
    assert sorted(set(plan.step_stone) - {0, len(course.stones) - 1}) == list(
        range(1, len(course.stones) - 1)
    )
    # the stance foot does not move during its step
    for info in plan.step_schedule():
        k0 = plan.step_start_knots[info.index]
        seg = plan.p_foot[k0 : k0 + info.n_knots + 1, info.stance]
        np.testing.assert_allclose(seg, np.broadcast_to(info.foothold, seg.shape), atol=1e-9)


def test_foot_placement_rule_on_stones(plan, robot):
    """Eq. 6g: touchdown on a stone at p_hip + (5 dt / 2) pdot_c, p_hip from Pinocchio."""
    n_all = int(plan.step_stone.max()) + 1
    for info in plan.step_schedule()[1:]:
        if not 0 < info.stone < n_all - 1:
            continue
        k = plan.step_start_knots[info.index]
        q_pin = trunk_configuration(plan.x[k], plan.q[k])
        robot.update(q_pin)
        hip = robot.hip_positions()[info.stance]
        expected = hip[:2] + 0.5 * info.duration * plan.x[k, 9:11]
        np.testing.assert_allclose(info.foothold[:2], expected, atol=1e-6)


def test_ik_of_plan_within_joint_limits(plan, robot):
    for k in range(plan.n_intervals + 1):
        x = plan.x[k]
        R = pin.rpy.rpyToMatrix(*x[THETA])
        d = R.T @ np.array([1.0, 0.0, 0.0])  # the plan keeps each foot level, heading +x
        for n in range(2):
            p_local = R.T @ (plan.p_foot[k, n] - x[P_C])
            q = robot.leg_ik(n, p_local, np.arctan2(d[1], d[0]), np.arcsin(-d[2]))
            np.testing.assert_allclose(q, plan.q[k, 5 * n : 5 * n + 5], atol=1e-6)
    assert np.all(plan.q >= robot.q_min - 1e-8) and np.all(plan.q <= robot.q_max + 1e-8)


def test_torques_and_contact_forces_within_limits(plan, robot):
    """The limits written out (not through ``ContactLimits.rows``): friction, f_min <= F_z <= f_max,
    the centre of pressure d = -M_y / F_z in 70 % of the foot on a platform and within 0.4 of the
    nominal stone's half length about its centre on a stone, |M_z| <= mu * 0.06 F_z."""
    lim = LIMITS
    n_all = int(plan.step_stone.max()) + 1
    on_stone_seen = on_platform_seen = False
    for k in range(plan.n_intervals):
        x = plan.x[k]
        q_pin = trunk_configuration(x, plan.q[k])
        robot.update(q_pin)
        J_c = robot.contact_jacobians(x[2])
        for n in range(2):
            u_n = plan.u[k, foot_input_index(n)]
            if not plan.contact[k, n]:
                np.testing.assert_array_equal(u_n, 0.0)  # the swing foot pushes nothing
                continue
            tau = J_c[n][:, 6 + 5 * n : 11 + 5 * n].T @ u_n
            assert np.all(np.abs(tau) <= robot.tau_max[5 * n : 5 * n + 5] + 1e-6)
            f, m = plan.u[k, force_index(n)], plan.u[k, moment_index(n)]
            tol = 1e-6
            assert lim.f_min_n - tol <= f[2] <= lim.f_max_n + tol
            assert abs(f[0]) <= lim.mu * f[2] + tol and abs(f[1]) <= lim.mu * f[2] + tol
            if 0 < plan.step_stone[np.searchsorted(plan.step_start_knots, k, "right") - 1] < n_all - 1:
                centre = 0.5 * (lim.toe_m - lim.heel_m)  # the foot's middle on the stone's centre
                half = lim.stone_cop_margin * 0.5 * OPTIONS.nominal_stone_size_x_m
                d_min, d_max = centre - half, centre + half
                on_stone_seen = True
            else:
                d_min, d_max = -lim.cop_margin * lim.heel_m, lim.cop_margin * lim.toe_m
                on_platform_seen = True
            assert -d_max * f[2] - tol <= m[0] <= -d_min * f[2] + tol
            assert abs(m[1]) <= lim.mu * lim.yaw_moment_arm_m * f[2] + tol
    assert on_stone_seen and on_platform_seen
    assert np.all(plan.contact.sum(axis=1) == 1)  # single support throughout


def test_speed_is_reached_before_the_stones(plan):
    first_stone = next(l for l in range(plan.n_steps) if plan.step_stone[l] > 0)
    v = plan.x[plan.step_start_knots[first_stone] :, 9]
    assert np.all(np.abs(v - OPTIONS.speed_mps) < 0.25)
    assert plan.report.first_stone_speed_mps == pytest.approx(v[0])
    assert plan.report.full_speed_stone == 0  # the command is reached on the start platform


def test_slow_walk_over_wide_gaps_takes_longer_steps():
    """0.5 m/s over 0.3 m gaps, one step a stone: 0.6 s at the command, and a single support
    lasts at most MAX_STEP_PERIOD_S (0.5 s), still beyond 5 x DT_MAX_S, with more knots and one
    dt each."""
    p = plan_trajectory(equal_gap_course(0.3), TrajOptOptions(speed_mps=0.5, step_to=False))
    assert p.report.success and p.report.max_violation < 1e-6
    assert_one_dt_per_step_in_bounds(p)
    on_stones = [l for l in range(1, p.n_steps) if 0 < p.step_stone[l] < 5]
    assert len(on_stones) == 4 and np.all(p.step_knots[on_stones] > K)
    assert np.all(p.step_periods[on_stones] > K * DT_MAX_S)
    assert reintegration_error(p) < 1e-6


def test_slow_walk_steps_twice_on_each_stone():
    """The same course with the step-to gait (the default): from the second stone on, both feet
    land on every stone, the second beside the first (same x, the other side of the body), and
    the steps are shorter; the plan re-integrates through its own dynamics."""
    course = equal_gap_course(0.3)
    p = plan_trajectory(course, TrajOptOptions(speed_mps=0.5))
    assert p.report.success and p.report.max_violation < 1e-6
    assert_one_dt_per_step_in_bounds(p)
    stones = [int(s) for s in p.step_stone]
    beside = [l for l in range(1, p.n_steps) if 0 < stones[l] < 5 and stones[l] == stones[l - 1]]
    assert [stones[l] for l in beside] == [2, 3, 4]
    plain = plan_trajectory(course, TrajOptOptions(speed_mps=0.5, step_to=False))
    P = p.footholds()
    for l in beside:
        assert P[l, 0] == pytest.approx(P[l - 1, 0], abs=1e-6)
        assert abs(P[l, 1] - P[l - 1, 1]) > 0.05  # side by side
    assert p.step_periods[1:-1].max() < plain.step_periods[1:-1].max()
    assert reintegration_error(p) < 1e-6


def test_short_runup_accelerates_over_the_stones():
    """A 0.8 m start platform at 2 m/s: the profile (1.5 m/s^2) needs 1.3 m, so the plan reaches the
    command over the stones, says the speed it has at the first stone, and ends at the command."""
    terrain = generate_course(3, 6, CourseParams(start_length_m=0.8))
    options = TrajOptOptions(speed_mps=2.0)
    p = plan_trajectory(terrain, options)
    r = p.report
    assert r.success
    first = next(l for l in range(p.n_steps + 1) if 0 < p.step_stone[l] < len(terrain.stones) - 1)
    assert r.first_stone_speed_mps == pytest.approx(p.x[p.step_start_knots[first], 9])
    assert r.first_stone_speed_mps < 0.85 * options.speed_mps
    assert 0 < r.full_speed_stone < len(terrain.stones) - 1
    assert p.x[-1, 9] == pytest.approx(options.speed_mps, abs=1e-6)
    longer = plan_trajectory(generate_course(3, 6), options)
    assert longer.report.full_speed_stone == 0 and longer.n_steps > p.n_steps  # a longer run-up


# ------------------------------------------------------------------ errors
def test_infeasible_gap_names_the_stone():
    stones = list(equal_gap_course(0.24).stones)
    far = stones[3]
    stones[3:] = [
        Stone(x=s.x + 0.4, top=s.top, size_x=s.size_x, size_y=s.size_y, shape="flat")
        for s in stones[3:]
    ]
    assert far.x + 0.4 == stones[3].x
    with pytest.raises(InfeasiblePlanError, match=r"^stone 3: 0\.640 m from stone 2, longer"):
        plan_trajectory(Terrain(tuple(stones)))


def test_solver_failure_is_a_solver_error():
    # three IPOPT iterations cannot converge from the guess: the status must reach the caller
    options = TrajOptOptions(max_iter=3)
    with pytest.raises(SolverError, match=r"^ipopt failed: Maximum_Iterations_Exceeded \(3 it"):
        plan_trajectory(equal_gap_course(0.24, n=1), options)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [({"limits": 0.5}, "limits"), ({"max_step_m": -0.1}, "max_step_m"), ({"goal_steps": 0}, "goal_steps"),
     ({"speed_mps": float("nan")}, "speed_mps"), ({"runup_steps": 1.5}, "runup_steps"),
     ({"stone_foot_offset_m": 0.09}, "stone_foot_offset_m"), ({"gravity_moment": 1}, "gravity_moment")],
)
def test_bad_option_is_a_one_line_config_error(kwargs, field):
    with pytest.raises(ConfigError, match=f"^TrajOptOptions: '{field}' must be") as exc:
        TrajOptOptions(**kwargs)
    assert "\n" not in str(exc.value)


# ------------------------------------------------------------------ CLI
def test_cli_plans_a_course(tmp_path, course, capsys):
    path = tmp_path / "course.json"
    course.save(path)
    out = tmp_path / "p.npz"
    assert main(["plan", str(path), "-o", str(out), "--plot"]) == 0
    text = capsys.readouterr().out
    for needle in ("Solve_Succeeded", "solve time", "step periods", "worst constraint violation"):
        assert needle in text
    assert out.exists() and out.with_suffix(".png").stat().st_size > 10_000


def test_cli_errors_are_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text("{", encoding="utf-8")
    assert main(["plan", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("afmpc plan: error: terrain file") and "\n" not in err

    stones = list(equal_gap_course(0.24).stones)
    stones[2:] = [
        Stone(x=s.x + 0.5, top=s.top, size_x=s.size_x, size_y=s.size_y, shape="flat")
        for s in stones[2:]
    ]
    far = tmp_path / "far.json"
    Terrain(tuple(stones)).save(far)
    assert main(["plan", str(far), "-o", str(tmp_path / "x.npz")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("afmpc plan: error: stone 2:") and "\n" not in err
    assert not (tmp_path / "x.npz").exists()

    with pytest.raises(SystemExit) as exc:
        main(["plan", str(far), "--speed", "-1"])
    assert exc.value.code == 2
    assert "--speed must be in" in capsys.readouterr().err


@pytest.mark.parametrize("gravity_moment", [False, True])
def test_gravity_moment_option_reaches_the_dynamics(robot, gravity_moment):
    """With ``gravity_moment`` the defect depends on the knot's CoM offset, without it not at all."""
    from afmpc.trajopt import interval_function
    from afmpc.trajopt.functions import G_DYNAMICS

    options = TrajOptOptions(gravity_moment=gravity_moment)
    fn, _, _ = interval_function(
        LegKinematics(robot, 0), robot.tau_max[:5], SrbParams(mass_kg=robot.mass_kg), options
    )
    syms = fn.sx_in()
    assert ca.depends_on(fn(*syms)[0][G_DYNAMICS], syms[6]) is gravity_moment
