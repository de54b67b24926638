"""The step QP (StepQp): analytic cases, active bounds, and a second solver on random problems."""

from __future__ import annotations

import numpy as np
import pytest

from afmpc.contact import ContactLimits
from afmpc.errors import ConfigError
from afmpc.qp import QpSettings, QpSolver
from afmpc.step_events import StepProblem, StepQp, solve_step_qp, step_qp_matrices

OMEGA = np.sqrt(9.81 / 0.55)
CFG = StepQp(enabled=True)
DAQP = QpSolver(QpSettings(eps_abs=1e-9, max_iter=100))
PROXQP = QpSolver(QpSettings(eps_abs=1e-10, max_iter=10_000, solver="proxqp"))
WIDE = (np.array([-0.5, -0.5]), np.array([0.5, 0.5]))


def _problem(gap, reach, t_plan=0.15, t_bounds=(0.02, 0.4), bounds=WIDE) -> StepProblem:
    return StepProblem(OMEGA, np.asarray(gap, float), np.asarray(reach, float), t_plan, t_bounds, *bounds)


def _cost(p: StepProblem, cfg: StepQp, z: np.ndarray) -> float:
    H, g, _, _ = step_qp_matrices(p, cfg)
    return float(0.5 * z @ H @ z + g @ z)


def test_on_the_plan_the_step_is_the_planned_one():
    sigma = np.exp(OMEGA * 0.15)
    gap = np.array([0.1, -0.03])
    sol = solve_step_qp(_problem(gap, gap * sigma), CFG, DAQP)
    assert sol.ok
    assert sol.t_remaining_s == pytest.approx(0.15, abs=1e-9)
    np.testing.assert_allclose(sol.offset, 0.0, atol=1e-9)
    np.testing.assert_allclose(sol.dcm_error, 0.0, atol=1e-9)


def test_a_dcm_ahead_shortens_the_step_and_moves_the_foothold_ahead_within_its_bounds():
    sigma = np.exp(OMEGA * 0.15)
    reach = np.array([0.1, 0.0]) * sigma
    ahead = solve_step_qp(_problem([0.12, 0.0], reach), CFG, DAQP)
    assert ahead.t_remaining_s < 0.15 and ahead.offset[0] > 0.0
    # the touchdown condition is nearly met: what is missed is small against the 2 cm of DCM error
    assert abs(ahead.dcm_error[0]) < 0.2 * 0.02 * sigma
    behind = solve_step_qp(_problem([0.08, 0.0], reach), CFG, DAQP)
    assert behind.t_remaining_s > 0.15 and behind.offset[0] < 0.0


def test_active_bounds_take_the_shortest_step_and_the_front_of_the_stone():
    bounds = (np.array([-0.015, -0.1]), np.array([0.015, 0.1]))
    sol = solve_step_qp(_problem([0.3, 0.0], [0.2, 0.0], t_bounds=(0.05, 0.25), bounds=bounds), CFG, DAQP)
    assert sol.t_remaining_s == pytest.approx(0.05, abs=1e-9)
    assert sol.offset[0] == pytest.approx(0.015, abs=1e-9)
    assert sol.dcm_error[0] == pytest.approx(0.3 * np.exp(OMEGA * 0.05) - 0.015 - 0.2, abs=1e-9)
    # a DCM behind its pivot falls back the longer the step: the shortest, the foothold far back
    back = _problem([-0.01, 0.0], [0.2, 0.0], t_bounds=(0.05, 0.25), bounds=bounds)
    stall = solve_step_qp(back, CFG, DAQP)
    assert stall.t_remaining_s == pytest.approx(0.05, abs=1e-9)
    assert stall.offset[0] == pytest.approx(-0.015, abs=1e-9)


def test_sideways_a_longer_step_moves_the_foot_out_with_the_grown_dcm():
    """The axes share sigma: a step lengthened for x carries the sideways DCM error further."""
    sigma = np.exp(OMEGA * 0.15)
    gap = np.array([0.08, 0.02])  # behind along x; sideways on the plan
    sol = solve_step_qp(_problem(gap, np.array([0.1, 0.02]) * sigma), CFG, DAQP)
    grown = 0.02 * (np.exp(OMEGA * sol.t_remaining_s) - sigma)
    assert sol.t_remaining_s > 0.15 and sol.offset[1] > 0.0
    assert sol.offset[1] == pytest.approx(grown, rel=0.05)


def _grid_optimum(p: StepProblem, cfg: StepQp) -> tuple[float, np.ndarray, float]:
    """Brute force: for each sigma of a fine grid the offsets' per-axis closed-form optimum (a 1-D
    convex quadratic, clipped to its bounds), then the best sigma."""
    _, _, lo, hi = step_qp_matrices(p, cfg)
    sigmas = np.linspace(lo[0], hi[0], 20001)
    scale = np.array([cfg.foothold_scale_x_m, cfg.foothold_scale_y_m]) ** 2
    d = (sigmas[:, None] * p.gap - p.reach) * scale / (scale + cfg.dcm_scale_m**2)
    d = np.clip(d, lo[1:], hi[1:])
    H, g, _, _ = step_qp_matrices(p, cfg)
    z = np.column_stack([sigmas, d])
    costs = 0.5 * np.einsum("ni,ij,nj->n", z, H, z) + z @ g
    k = int(np.argmin(costs))
    return float(costs[k]), z[k], float(sigmas[1] - sigmas[0])


@pytest.mark.parametrize("seed", range(12))
def test_random_problems_agree_with_proxqp_and_a_grid(seed):
    rng = np.random.default_rng(seed)
    t_lo = rng.uniform(0.0, 0.1)
    t_hi = t_lo + rng.uniform(0.02, 0.3)
    p = _problem(
        gap=rng.uniform([-0.05, -0.1], [0.3, 0.1]),
        reach=rng.uniform([0.05, -0.2], [0.5, 0.2]),
        t_plan=rng.uniform(-0.05, 0.35),
        t_bounds=(t_lo, t_hi),
        bounds=(rng.uniform([-0.03, -0.15], [0.0, 0.0]), rng.uniform([0.0, 0.0], [0.03, 0.15])),
    )
    sol = solve_step_qp(p, CFG, DAQP)
    prox = solve_step_qp(p, CFG, PROXQP)
    assert sol.ok and prox.ok
    assert sol.t_remaining_s == pytest.approx(prox.t_remaining_s, abs=1e-6)
    np.testing.assert_allclose(sol.offset, prox.offset, atol=1e-6)
    z = np.array([np.exp(OMEGA * sol.t_remaining_s), *sol.offset])
    best, z_grid, spacing = _grid_optimum(p, CFG)
    assert _cost(p, CFG, z) <= best + 1e-9  # no point of the grid is better
    # the cost minimised over the offsets is convex in sigma: the grid's best is a neighbour
    assert z[0] == pytest.approx(z_grid[0], abs=1.01 * spacing)


def test_the_sole_over_a_nominal_stone_leaves_the_old_one_and_a_half_centimetres():
    """The bound that replaces the tracker's +-1.5 cm clip: a planned foot centred with its sole's
    middle over a 7 cm stone may move 1.5 cm either way and still reach 1 cm past both edges."""
    lim = ContactLimits()
    rear, front = lim.sole_over_range(-0.035, 0.035, 0.01)
    planned = -0.5 * (lim.toe_m - lim.heel_m)  # the sole's middle over the stone's centre
    assert front - planned == pytest.approx(planned - rear)
    assert front - planned == pytest.approx(0.5 * (lim.toe_m + lim.heel_m) - 0.035 - 0.01)


@pytest.fixture(scope="module")
def plan():
    from afmpc.terrain import generate_course
    from afmpc.trajopt import TrajOptOptions, plan_trajectory

    return plan_trajectory(generate_course(100, 3), TrajOptOptions())


def test_the_phase_target_leaves_a_robot_on_its_plan_alone():
    """touchdown_target "phase": xi - c must reach where the plan's DCM now would by the pendulum in
    the plan's time to its touchdown, so a robot at the plan's DCM keeps the plan's remaining time
    and foothold along x even where the plan's touchdown DCM lies 2 cm short of that (the plan
    decelerates more than a pendulum does); "plan" corrects it. The plan's remaining time is its
    own (here 0.16 s for a step resized from 0.26 to 0.3 s: 0.26 (1 - 0.1 / 0.3) = 0.173 of the
    plan's time is left, not 0.26 - 0.1)."""
    from afmpc.reference import StepPlan
    from afmpc.step_events import step_problem

    plan = StepPlan(np.array([0.3, -0.1, 0.0]), (0.2, 0.4), -0.2, 0.3)
    c, xi = np.array([0.0, 0.0]), np.array([0.06, -0.02])
    n, planned, elapsed, carry = 6, 0.26, 0.1, 0.26 * (1 - 0.1 / 0.3)
    sigma = np.exp(OMEGA * carry)
    b_td = np.array([xi[0] * sigma - plan.foothold[0] - 0.02, 0.0])
    args = (OMEGA, c, xi, b_td, np.array([0.0, 0.0]), n, 0.3, elapsed, planned)
    phase = StepQp(enabled=True, touchdown_target="phase")
    problem = step_problem(phase, plan, *args, plan_dcm=(xi, carry))
    assert problem.t_bounds_s[0] < carry < problem.t_bounds_s[1]  # no bound decides it
    on_plan = solve_step_qp(problem, phase, DAQP)
    assert on_plan.t_remaining_s == pytest.approx(carry, abs=2e-3)
    assert on_plan.offset[0] == pytest.approx(0.0, abs=5e-4)
    assert abs(on_plan.dcm_error[0]) < 5e-4
    corrected = solve_step_qp(step_problem(CFG, plan, *args), CFG, DAQP)
    assert corrected.t_remaining_s < carry - 0.01 and corrected.offset[0] > 0.005
    with pytest.raises(ConfigError, match="plan_dcm"):
        step_problem(phase, plan, *args)
    with pytest.raises(ConfigError, match="touchdown_target"):
        StepQp(touchdown_target="now")


def test_a_step_lengthened_for_its_swing_is_not_cut_short_again():
    """``t_min_s`` (a late lift-off's swing, ``SwingConfig.liftoff_extends``) raises the shortest
    remaining time, within the longest; a robot ahead, which would step in 80 ms, then steps when
    the swing can."""
    from afmpc.reference import StepPlan
    from afmpc.step_events import step_problem

    plan = StepPlan(np.array([0.3, -0.1, 0.0]), (0.2, 0.4), -0.2, 0.3)
    c, xi = np.array([0.0, 0.0]), np.array([0.25, -0.02])  # the DCM ahead: step sooner
    args = (OMEGA, c, xi, np.array([0.05, 0.0]), np.array([0.0, 0.0]), 5, 0.15, 0.07, 0.15)
    free = step_problem(CFG, plan, *args)
    assert free.t_bounds_s[0] == pytest.approx((1 - 0.07 / 0.15) * 5 * 0.02)
    assert solve_step_qp(free, CFG, DAQP).t_remaining_s < 0.085
    held = step_problem(CFG, plan, *args, t_min_s=0.09)
    assert held.t_bounds_s == pytest.approx((0.09, 5 * 0.05 - 0.07))
    assert solve_step_qp(held, CFG, DAQP).t_remaining_s == pytest.approx(0.09, abs=1e-6)
    capped = step_problem(CFG, plan, *args, t_min_s=0.5)  # never beyond the step's longest
    assert capped.t_bounds_s[0] == pytest.approx(capped.t_bounds_s[1])


def test_the_step_plan_is_the_plans_touchdown_and_its_lateral_dcm_is_the_lip_gaits(plan):
    """The QP's data from the plan: the uncorrected foothold, the stone's bound about it, and the
    nominal LIP gait's sideways DCM offset w / (1 + exp(omega T_next)) against the plan's own."""
    from afmpc.tracking import PlanReference, plan_schedule

    ref, gait = PlanReference(plan), plan_schedule(plan)
    steps = plan.step_schedule()
    errors = []
    for j, st in enumerate(steps[:-1]):
        sp = ref.step_plan(j, gait)
        np.testing.assert_allclose(sp.foothold, st.swing_target)
        assert sp.width_m == pytest.approx(st.swing_target[1] - st.foothold[1])
        assert sp.next_duration_s == pytest.approx(steps[j + 1].duration)
        lo, hi = sp.foothold_x_range
        assert lo - 1e-6 <= sp.foothold[0] <= hi + 1e-6  # the planner keeps its feet on the tops
        lip = -np.sign(sp.width_m) * abs(sp.width_m) / (1.0 + np.exp(OMEGA * sp.next_duration_s))
        planned = ref.touchdown_dcm(j, OMEGA, gait, axis=1)
        assert np.sign(planned) == np.sign(lip)  # the DCM lands inside the new foothold
        errors.append(planned - lip)
    assert ref.step_plan(len(steps), gait) is None
    # the plan sways nearly as the LIP gait does (course 100/3: median 0.6 cm of 5-7 cm; the
    # largest, 2.2 cm, is the first step from rest)
    assert np.median(np.abs(errors)) < 0.01
