"""afmpc.wbc: the QP that Wbc.build makes (eq. 12-13) and its solutions, against the equations with
independently computed terms and against a second solver (OSQP)."""

from __future__ import annotations

import numpy as np
import pytest
from qp_reference import osqp_optimum
from wbc_reference import (
    SEED,
    assert_eq13_eq14,
    random_cases,
    replay,
    stance_joints,
    with_swing_and_cop,
)

from afmpc.qp import QpSolver
from afmpc.wbc import Wbc, WbcConfig

OSQP_TAU_ATOL = 1e-6  # [N m], [N]: ProxQP at eps_abs 1e-9 vs the certified OSQP optimum (measured 3.3e-8)


def test_swing_task_and_cop_ranges_follow_eq13_eq14(robot) -> None:
    cfg = WbcConfig()
    wbc = Wbc(robot, cfg)
    for call, terms in with_swing_and_cop(robot, np.random.default_rng(SEED)):
        res = replay(robot, wbc, call)
        assert res.ok, res.status
        assert_eq13_eq14(robot, cfg, res, call, terms)


def test_built_qp_is_eq12_eq13_and_maps_back_to_eq14(robot) -> None:
    """The QP that ``build`` returns, against the equations with independently computed terms:
    H the relaxation weights, A z = b the floating-base rows of eq. 14, C's rows the contact limits
    then the stance legs' torques; its solution (by the shared solver, residuals recomputed from
    the data) gives the result ``solve`` returns."""
    cfg = WbcConfig()
    wbc = Wbc(robot, cfg)
    solver = QpSolver(cfg.qp)
    for call, terms in with_swing_and_cop(robot, np.random.default_rng(SEED)):
        q, v, contact, u = call[:4]
        robot.update(q, v)
        prob = wbc.build(*call)
        stance = tuple(bool(c) for c in contact)
        J, idx = terms.stance_jacobian(stance)
        n = 16 + idx.size
        w = np.r_[np.full(6, cfg.w_qdd_base), np.full(10, cfg.w_qdd_joint), np.full(idx.size, cfg.w_du)]
        np.testing.assert_array_equal(prob.H, np.diag(2.0 * w))
        np.testing.assert_array_equal(prob.g, np.zeros(n))
        rhs = terms.M @ prob.qdd_cmd + terms.h - J.T @ u[idx]
        np.testing.assert_allclose(prob.A, np.hstack([terms.M[:6], -J[:, :6].T]), atol=1e-9)
        np.testing.assert_allclose(prob.b, -rhs[:6], atol=1e-9)
        n_feet, joints = idx.size // 5, 6 + stance_joints(stance)
        assert prob.C.shape == (9 * n_feet + joints.size, n)
        lim_rows = prob.C[: 9 * n_feet]
        np.testing.assert_array_equal(lim_rows[:, :16], 0.0)
        for k, foot in enumerate(f for f in range(2) if stance[f]):
            rows = cfg.limits.rows(None if call[6] is None else tuple(call[6][foot]))
            np.testing.assert_array_equal(lim_rows[9 * k : 9 * k + 9, 16 + 5 * k : 21 + 5 * k], rows)
        tau_rows = prob.C[9 * n_feet :]
        np.testing.assert_allclose(tau_rows, np.hstack([terms.M[joints], -J[:, joints].T]), atol=1e-9)
        tau_max = robot.tau_max[joints - 6]
        np.testing.assert_allclose(prob.u[9 * n_feet :], tau_max - rhs[joints], atol=1e-9)
        np.testing.assert_allclose(prob.l[9 * n_feet :], -tau_max - rhs[joints], atol=1e-9)
        sol = solver.solve(prob.key, prob.H, prob.g, prob.A, prob.b, prob.C, prob.l, prob.u)
        assert sol.found and sol.primal_residual <= cfg.eps_abs and sol.dual_residual <= cfg.eps_abs
        res = wbc.solve(*call)
        np.testing.assert_allclose(prob.torques(sol.x), res.tau, rtol=0, atol=1e-9)
        np.testing.assert_allclose(prob.inputs(sol.x), res.u, rtol=0, atol=1e-9)


@pytest.mark.parametrize("solver", ["daqp", "proxqp"])
@pytest.mark.parametrize("heavy", [False, True])
def test_wbc_qp_matches_osqp(robot, heavy: bool, solver: str) -> None:
    """The WBC's QP solved by each solver (eps_abs 1e-9) and by OSQP with a certified KKT step: the
    same relaxation; heavy: the torque limits bind (w_du = 1e4, as in the eq. 14 test)."""
    cfg = WbcConfig(eps_abs=1e-9, max_iter=10_000, w_du=1e4 if heavy else 0.01, qp_solver=solver)
    wbc = Wbc(robot, cfg)
    for q, v, stance, u, target, _ in random_cases(robot, heavy):
        robot.update(q, v)
        prob = wbc.build(q, v, np.array(stance), u, target)
        res = wbc.solve(q, v, np.array(stance), u, target)
        assert res.ok, res.status
        z_ref = osqp_optimum(
            prob.H, prob.g, np.vstack([prob.A, prob.C]), np.r_[prob.b, prob.l], np.r_[prob.b, prob.u]
        )
        np.testing.assert_allclose(res.tau, prob.torques(z_ref), rtol=0, atol=OSQP_TAU_ATOL)
        np.testing.assert_allclose(res.u, prob.inputs(z_ref), rtol=0, atol=OSQP_TAU_ATOL)


def test_a_built_problem_survives_the_next_update(robot) -> None:
    """The problem keeps its own data: updating the model for another state does not change what
    it maps a solution to."""
    (call_a, _), (call_b, _) = list(with_swing_and_cop(robot, np.random.default_rng(SEED)))[:2]
    wbc = Wbc(robot)
    robot.update(call_a[0], call_a[1])
    prob = wbc.build(*call_a)
    z = np.linspace(-1.0, 1.0, prob.H.shape[0])
    before = prob.torques(z)
    robot.update(call_b[0], call_b[1])
    np.testing.assert_array_equal(prob.torques(z), before)
