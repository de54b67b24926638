"""afmpc.qp: the QP-solver wrapper the MPC and the WBC share (settings, warm starts per key,
failure handling, residuals recomputed from the problem data)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from afmpc.errors import ConfigError
from afmpc.qp import EPS_INFEASIBLE, QpSettings, QpSolver

SETTINGS = QpSettings(eps_abs=1e-9, max_iter=1000, solver="proxqp")
DAQP = QpSettings(eps_abs=1e-9, max_iter=1000, solver="daqp")
BOTH = pytest.mark.parametrize("settings", [SETTINGS, DAQP], ids=["proxqp", "daqp"])


def _problem(shift: float = 0.0):
    """min 1/2 |x|^2 - (1 + shift, 1, 0) x  s.t.  x_0 + x_1 = 1,  0 <= x <= 0.8, x_2 >= 0.25:
    the optimum is (0.5 + shift/2, 0.5 - shift/2, 0.25), with the x_2 bound active."""
    H = np.eye(3)
    g = -np.array([1.0 + shift, 1.0, 0.0])
    A, b = np.array([[1.0, 1.0, 0.0]]), np.array([1.0])
    C = np.vstack([np.eye(3), [[0.0, 0.0, 1.0]]])
    lo, hi = np.array([0.0, 0.0, 0.0, 0.25]), np.array([0.8, 0.8, 0.8, 1e20])
    return H, g, A, b, C, lo, hi


def test_solution_and_its_residuals() -> None:
    sol = QpSolver(SETTINGS).solve("k", *_problem())
    assert sol.found and sol.status == "PROXQP_SOLVED" and sol.iterations >= 1
    assert sol.primal_residual <= 1e-9 and sol.dual_residual <= 1e-9
    # ProxQP stops on those two: here x_2 = 0.25 + 1.2e-5 with the bound's multiplier -0.25, a
    # complementarity gap of 3e-6 that only the third measure shows
    np.testing.assert_allclose(sol.x, [0.5, 0.5, 0.25], atol=2e-5)
    assert sol.complementarity == pytest.approx(0.25 * (sol.x[2] - 0.25), rel=1e-3)
    assert sol.complementarity <= 1e-5
    assert sol.solve_ms > 0.0
    # the residuals are recomputed from the data: a wrong point shows in them
    off = dataclasses.replace(sol, x=sol.x + np.array([0.1, 0.0, -0.1]))
    assert off.primal_residual == pytest.approx(0.1, abs=1e-8)  # x_0 + x_1 = 1.1, x_2 = 0.15 < 0.25
    assert off.dual_residual >= 0.09


def test_daqp_ends_on_the_exact_optimum() -> None:
    """An active-set method solves the KKT system of its final active set: no complementarity gap
    (compare ProxQP's above), multipliers of the bounds with ProxQP's sign convention."""
    sol = QpSolver(DAQP).solve("k", *_problem())
    assert sol.found and sol.status == "DAQP_OPTIMAL" and sol.iterations >= 1
    np.testing.assert_allclose(sol.x, [0.5, 0.5, 0.25], atol=1e-14)
    assert max(sol.primal_residual, sol.dual_residual, sol.complementarity) <= 1e-14
    np.testing.assert_allclose(sol.z, [0.0, 0.0, 0.0, -0.25], atol=1e-14)  # x_2 >= 0.25 holds it
    assert sol.solve_ms > 0.0


def test_daqp_keeps_nothing_between_solves() -> None:
    """Its result depends on the problem alone: the same QP after another gives the same bits."""
    solver = QpSolver(DAQP)
    first = solver.solve("a", *_problem())
    solver.solve("a", *_problem(0.4))
    again = solver.solve("a", *_problem())
    assert again.x.tobytes() == first.x.tobytes() and solver.keys == ()


def test_daqp_iteration_limit_is_a_failure() -> None:
    sol = QpSolver(QpSettings(eps_abs=1e-9, max_iter=1, solver="daqp")).solve("a", *_problem(0.3))
    assert not sol.found and sol.status == "DAQP_ITERLIMIT"


@BOTH
def test_without_equality_rows(settings: QpSettings) -> None:
    H, g, _, _, C, lo, hi = _problem()
    sol = QpSolver(settings).solve(3, H, g, None, None, C, lo, hi)
    assert sol.found
    np.testing.assert_allclose(sol.x, [0.8, 0.8, 0.25], atol=1e-8)  # unconstrained (1, 1) clipped


def test_one_warm_started_instance_per_key() -> None:
    solver = QpSolver(SETTINGS)
    cold = solver.solve("a", *_problem())
    solver.solve("b", *_problem(0.4))
    assert solver.keys == ("a", "b")
    warm = solver.solve("a", *_problem())  # from key a's own last result, not b's
    assert warm.found and warm.iterations <= cold.iterations
    np.testing.assert_allclose(warm.x, cold.x, atol=1e-8)


@BOTH
def test_a_new_size_under_an_old_key_starts_afresh(settings: QpSettings) -> None:
    solver = QpSolver(settings)
    solver.solve("a", *_problem())
    H, g, A, b, C, lo, hi = _problem()
    sol = solver.solve("a", H[:2, :2], g[:2], A[:, :2], b, C[:2, :2], lo[:2], hi[:2])
    assert sol.found
    np.testing.assert_allclose(sol.x, [0.5, 0.5], atol=1e-8)


def test_max_instances_drops_the_oldest() -> None:
    solver = QpSolver(SETTINGS, max_instances=1)
    solver.solve("a", *_problem())
    solver.solve("b", *_problem())
    assert solver.keys == ("b",)
    solver.reset()
    assert solver.keys == ()


def test_failure_drops_the_instance() -> None:
    solver = QpSolver(QpSettings(eps_abs=1e-12, max_iter=1, solver="proxqp"))
    sol = solver.solve("a", *_problem(0.3))
    assert not sol.found and sol.status == "PROXQP_MAX_ITER_REACHED"
    assert solver.keys == ()  # the next solve of "a" starts cold


@BOTH
def test_infeasible_problem_is_not_found(settings: QpSettings) -> None:
    H, g, A, _, C, lo, hi = _problem()
    sol = QpSolver(settings).solve("a", H, g, A, np.array([5.0]), C, lo, hi)  # x_0 + x_1 = 5 > 1.6
    assert not sol.found
    assert sol.primal_residual > 1.0


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(eps_abs=0.0, max_iter=10),
        dict(eps_abs=1e-6, max_iter=0),
        dict(eps_abs=1e-6, max_iter=10, eps_infeasible=0.0),
        dict(eps_abs=1e-6, max_iter=10, solver="qpoases"),
    ],
)
def test_bad_settings_raise(kwargs) -> None:
    with pytest.raises(ConfigError):
        QpSettings(**kwargs)


def test_bad_max_instances_raises() -> None:
    with pytest.raises(ConfigError):
        QpSolver(SETTINGS, max_instances=0)


def test_infeasibility_threshold_default() -> None:
    assert SETTINGS.eps_infeasible == EPS_INFEASIBLE == 1e-9


def test_daqp_takes_the_rows_stacked() -> None:
    """The WBC hands its rows already stacked ([A; C], [b; hi], [b; lo]): the same bits as the
    solver's own stacking."""
    H, g, A, b, C, lo, hi = _problem()
    stacked = (np.concatenate([A, C]), np.concatenate([b, hi]), np.concatenate([b, lo]))
    solver = QpSolver(DAQP)
    own = solver.solve("k", H, g, A, b, C, lo, hi)
    given = solver.solve("k", H, g, A, b, C, lo, hi, stacked=stacked)
    assert given.found and own.found
    for name in ("x", "y", "z"):
        assert getattr(given, name).tobytes() == getattr(own, name).tobytes(), name
