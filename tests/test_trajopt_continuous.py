"""A plan against the continuous model: each interval re-integrated with ``scipy.integrate.solve_ivp``.

The planner's dynamics (:func:`afmpc.trajopt.discrete_step`) are the linear eq. 2-3 with the yaw and
the lever arms p_foot - p_c frozen at the interval's start knot, discretized exactly. Re-integrated
in continuous time under the held input:

* with the frozen lever arm, the plan's knots are reproduced to the solver's constraint tolerance;
* with the lever arm recomputed along the way (p_c moves by about pdot_c dt, 3-7 cm), the
  translation is unchanged (the forces are in the world frame) but omega ends up to 0.35 rad/s and
  Theta up to 6 mrad away from the next knot (measured on this course, 80 intervals, median 0.19
  rad/s), exactly the lever arm's drift term I^-1 sum_n (p_c(t) - p_c(0)) x F_n integrated;
* the nonlinear model (:func:`afmpc.dynamics.srb_dynamics`, full Euler-rate kinematics, the inertia
  rotated by roll and pitch too, the gyroscopic term) differs from the plan by about as much (0.34
  rad/s at most) and from the moving-lever-arm linear model by up to 0.11 rad/s.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from afmpc.dynamics import (
    NX,
    OMEGA,
    P_C,
    THETA,
    V_C,
    SrbParams,
    continuous_ab,
    force_index,
    srb_dynamics,
)
from afmpc.terrain import generate_course
from afmpc.trajopt import TrajOptOptions, plan_trajectory

#: solve_ivp tolerances: far below the residuals measured (1e-9 on the frozen model).
RTOL, ATOL = 1e-11, 1e-12


@pytest.fixture(scope="module")
def plan():
    return plan_trajectory(generate_course(3, 4))


def _integrate(rhs, x0: np.ndarray, dt: float) -> np.ndarray:
    sol = solve_ivp(rhs, (0.0, dt), x0, method="DOP853", rtol=RTOL, atol=ATOL)
    assert sol.success
    return sol.y[:, -1]


@pytest.fixture(scope="module")
def residuals(plan):
    """Per interval, the end-state error of the three re-integrations and the predicted drift."""
    params = SrbParams(mass_kg=plan.mass_kg, inertia_body=plan.inertia, gravity=plan.gravity)
    g = np.r_[np.zeros(9), params.gravity]
    out = {"frozen": [], "moving": [], "nonlinear": [], "predicted": []}
    for k in range(plan.n_intervals):
        x0, u, feet, dt = plan.x[k], plan.u[k], plan.p_foot[k], float(plan.dt[k])
        yaw, p0 = x0[2], x0[P_C].copy()
        A0, B0 = continuous_ab(yaw, p0, feet, params)

        def frozen(t, x, A0=A0, B0=B0, u=u):
            return A0 @ x + B0 @ u + g

        def moving(t, x, yaw=yaw, feet=feet, u=u):
            A, B = continuous_ab(yaw, x[P_C], feet, params)  # lever arms p_foot - p_c(t)
            return A @ x + B @ u + g

        def nonlinear(t, x, feet=feet, u=u):
            return srb_dynamics(x, u, feet, params)

        out["frozen"].append(_integrate(frozen, x0, dt) - plan.x[k + 1])
        moving_end = _integrate(moving, x0, dt)
        out["moving"].append(moving_end - plan.x[k + 1])
        out["nonlinear"].append(_integrate(nonlinear, x0, dt) - plan.x[k + 1])
        # the drift of p_c under constant force: delta(t) = v t + a t^2 / 2, so the lever arm loses
        # delta(t) and omega gains I^-1 int_0^dt -delta(t) x F dt = -I^-1 (v dt^2/2 + a dt^3/6) x F
        force = sum(u[force_index(n)] for n in range(2))
        a = force / params.mass_kg + params.gravity
        drift = x0[V_C] * dt**2 / 2 + a * dt**3 / 6
        I_inv = np.linalg.inv(params.inertia_world(yaw))
        d_omega = -I_inv @ sum(np.cross(drift, u[force_index(n)]) for n in range(2))
        out["predicted"].append((moving_end - _integrate(frozen, x0, dt))[OMEGA] - d_omega)
    return {key: np.array(v) for key, v in out.items()}


def test_frozen_lever_arm_reproduces_the_plan(residuals):
    """The discretization is exact for the model it claims: the knots within IPOPT's constraint
    tolerance (``constr_viol_tol`` 1e-6; measured 4e-9 on omega)."""
    tol = TrajOptOptions().constr_viol_tol
    assert np.abs(residuals["frozen"]).max() < tol


def test_moving_lever_arm_residual_is_the_measured_drift(residuals):
    err = residuals["moving"]
    # translation: world-frame forces do not see the lever arm
    assert np.abs(err[:, P_C]).max() < 1e-6 and np.abs(err[:, V_C]).max() < 1e-6
    # rotation: measured 0.353 rad/s and 5.9 mrad at most on this course, median 0.19 rad/s
    omega = np.abs(err[:, OMEGA]).max(axis=1)
    assert omega.max() < 0.4
    assert np.abs(err[:, THETA]).max() < 0.01
    # and it is all the lever arm's drift (the predicted term matches to the integration tolerance)
    assert np.abs(residuals["predicted"]).max() < 1e-8


def test_nonlinear_model_is_as_far_from_the_plan(residuals):
    """Full eq. 1 (Euler rates, gyroscopic term) with the moving lever arm: measured 0.342 rad/s and
    5.7 mrad at most, and up to 0.110 rad/s from the moving-lever-arm linear model."""
    err = residuals["nonlinear"]
    assert np.abs(err[:, OMEGA]).max() < 0.4
    assert np.abs(err[:, THETA]).max() < 0.01
    assert np.abs(err[:, P_C]).max() < 1e-6 and np.abs(err[:, V_C]).max() < 1e-6
    gap = np.abs(err - residuals["moving"])[:, :NX].max()
    assert gap < 0.15
