"""afmpc.dynamics: the linear SRB model (eq. 2-3, 7) vs the nonlinear one and exact integration."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from afmpc.dynamics import (
    GRAVITY,
    NU,
    NX,
    NX_AUG,
    OMEGA,
    P_C,
    THETA,
    V_C,
    G,
    SrbParams,
    augmented_ab,
    continuous_ab,
    discrete_step_matrices,
    discretize,
    euler_rate_matrix,
    euler_zyx_matrix,
    force_index,
    moment_index,
    skew,
    skew_batch,
    srb_dynamics,
)
from afmpc.model import L_SELECT, rot_z

SEED = 1234
DTS = (0.02, 0.033, 0.05)


def _params() -> SrbParams:
    """Non-default parameters (non-diagonal inertia) so that every entry must come from params."""
    rng = np.random.default_rng(SEED)
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    inertia = Q @ np.diag([0.4, 0.3, 0.1]) @ Q.T
    return SrbParams(mass_kg=9.7, inertia_body=inertia)


def _scenario(rng):
    """Random yaw, CoM, feet around the CoM (about 0.55 m below), and input."""
    yaw = rng.uniform(-np.pi, np.pi)
    p_c = rng.uniform(-1.0, 1.0, 3) + np.array([0.0, 0.0, 0.55])
    p_feet = p_c + rng.uniform(-0.2, 0.2, (2, 3)) + [0.0, 0.0, -0.55]
    u = np.concatenate([rng.normal(size=6) * 30.0 + [0, 0, 50, 0, 0, 50], rng.normal(size=4)])
    return yaw, p_c, p_feet, u


def _linearization_state(rng, yaw, p_c):
    """roll = pitch = 0, omega = 0: the point where eq. 2-3 is the exact Jacobian."""
    x = np.zeros(NX)
    x[THETA] = [0.0, 0.0, yaw]
    x[P_C] = p_c
    x[V_C] = rng.normal(size=3)
    return x


def _jac_fd(f, z, h):
    cols = []
    for i in range(z.size):
        dz = np.zeros_like(z)
        dz[i] = h
        cols.append((f(z + dz) - f(z - dz)) / (2.0 * h))
    return np.stack(cols, axis=1)


# ------------------------------------------------------------------------------ continuous model
def test_continuous_ab_matches_nonlinear_jacobian_at_zero_input():
    """At roll = pitch = 0, omega = 0, u = 0, A is the exact Jacobian of srb_dynamics w.r.t. x
    (xdot is linear in omega up to the gyroscopic term, quadratic, which central FD cancels)."""
    params = _params()
    rng = np.random.default_rng(SEED + 1)
    for _ in range(5):
        yaw, p_c, p_feet, _ = _scenario(rng)
        x = _linearization_state(rng, yaw, p_c)
        A, _ = continuous_ab(yaw, p_c, p_feet, params)
        A_fd = _jac_fd(lambda z, pf=p_feet: srb_dynamics(z, np.zeros(NU), pf, params), x, 1e-3)
        assert np.abs(A - A_fd).max() < 1e-10


def test_continuous_ab_matches_nonlinear_jacobian_with_input():
    """With forces, the linearization drops d(omega_dot)/d(Theta, p_c) by design (the lever arms and
    the world inertia are evaluated at the reference); every other block is exact."""
    params = _params()
    rng = np.random.default_rng(SEED + 2)
    for _ in range(5):
        yaw, p_c, p_feet, u = _scenario(rng)
        x = _linearization_state(rng, yaw, p_c)
        A, _ = continuous_ab(yaw, p_c, p_feet, params)
        A_fd = _jac_fd(lambda z, u=u, pf=p_feet: srb_dynamics(z, u, pf, params), x, 1e-4)
        kept = np.ones((NX, NX), bool)
        kept[OMEGA, THETA] = kept[OMEGA, P_C] = False
        assert np.abs((A - A_fd)[kept]).max() < 1e-8
        # The dropped p_c block is what the nonlinear model says it is: I^-1 sum_n skew(F_n).
        I_inv = np.linalg.inv(params.inertia_world(yaw))
        F_sum = u[force_index(0)] + u[force_index(1)]
        assert np.abs(A_fd[OMEGA, P_C] - I_inv @ skew(F_sum)).max() < 1e-8


def test_continuous_b_matches_nonlinear_jacobian_and_is_input_independent():
    params = _params()
    rng = np.random.default_rng(SEED + 3)
    for _ in range(5):
        yaw, p_c, p_feet, _ = _scenario(rng)
        x = _linearization_state(rng, yaw, p_c)
        _, B = continuous_ab(yaw, p_c, p_feet, params)
        for _ in range(3):
            u = rng.normal(size=NU) * 40.0
            B_fd = _jac_fd(lambda w, x=x, pf=p_feet: srb_dynamics(x, w, pf, params), u, 1e-2)
            assert np.abs(B - B_fd).max() < 1e-9
        # and the whole right-hand side is affine: xdot = A x + B u + [0; 0; 0; g]
        A, _ = continuous_ab(yaw, p_c, p_feet, params)
        g_term = np.zeros(NX)
        g_term[V_C] = params.gravity
        assert np.abs(srb_dynamics(x, u, p_feet, params) - (A @ x + B @ u + g_term)).max() < 1e-10


def test_continuous_ab_entries():
    params = _params()
    rng = np.random.default_rng(SEED + 4)
    yaw, p_c, p_feet, _ = _scenario(rng)
    A, B = continuous_ab(yaw, p_c, p_feet, params)
    assert A.shape == (NX, NX) and B.shape == (NX, NU)
    Rz = rot_z(yaw)
    assert np.abs(A[THETA, OMEGA] - Rz.T).max() < 1e-15
    assert np.abs(A[THETA, OMEGA] - euler_rate_matrix(0.0, 0.0, yaw)).max() < 1e-15
    assert np.array_equal(A[P_C, V_C], np.eye(3))
    others = np.ones((NX, NX), bool)
    others[THETA, OMEGA] = others[P_C, V_C] = False
    assert not A[others].any()
    I_world = Rz @ params.inertia_body @ Rz.T
    assert np.abs(params.inertia_world(yaw) - I_world).max() < 1e-15
    I_inv = np.linalg.inv(I_world)
    for n in range(2):
        assert np.abs(B[V_C, force_index(n)] - np.eye(3) / 9.7).max() < 1e-15
        assert not B[V_C, moment_index(n)].any()
        r = p_feet[n] - p_c
        assert np.abs(B[OMEGA, force_index(n)] - I_inv @ skew(r)).max() < 1e-12
        assert np.abs(B[OMEGA, moment_index(n)] - I_inv @ Rz @ L_SELECT).max() < 1e-12
    assert not B[THETA].any() and not B[P_C].any()


def test_default_params_are_the_authors():
    p = SrbParams()
    assert p.mass_kg == 11.0
    assert np.array_equal(p.inertia_body, np.diag([0.5413, 0.5200, 0.0691]))
    assert np.array_equal(p.gravity, [0.0, 0.0, -9.81])
    p.gravity[2] = 0.0  # the default is a copy, not the module constant
    assert GRAVITY[2] == -9.81 and SrbParams().gravity[2] == -9.81


# ------------------------------------------------------------------------------ discretization
def _augmented(rng, params):
    yaw, p_c, p_feet, u = _scenario(rng)
    A_hat, B_hat = augmented_ab(*continuous_ab(yaw, p_c, p_feet, params))
    return yaw, p_c, p_feet, u, A_hat, B_hat


def test_augmented_ab_structure():
    params = _params()
    _, _, _, _, A_hat, B_hat = _augmented(np.random.default_rng(SEED + 5), params)
    assert A_hat.shape == (NX_AUG, NX_AUG) and B_hat.shape == (NX_AUG, NU)
    assert np.array_equal(A_hat[V_C, G], np.eye(3))
    assert not A_hat[G].any() and not B_hat[G].any()


@pytest.mark.parametrize("dt", DTS)
def test_discretize_matches_expm(dt):
    params = _params()
    rng = np.random.default_rng(SEED + 6)
    for _ in range(3):
        _, _, _, _, A_hat, B_hat = _augmented(rng, params)
        n, m = B_hat.shape
        Z = np.zeros((n + m, n + m))
        Z[:n, :n] = A_hat * dt
        Z[:n, n:] = B_hat * dt
        E = expm(Z)
        Ad, Bd = discretize(A_hat, B_hat, dt)
        assert np.abs(Ad - E[:n, :n]).max() < 1e-12
        assert np.abs(Bd - E[:n, n:]).max() < 1e-12 * max(1.0, np.abs(E[:n, n:]).max())


@pytest.mark.parametrize("dt", DTS)
def test_discrete_step_matrices_equal_discretized_augmented_model(dt):
    params = _params()
    rng = np.random.default_rng(SEED + 7)
    for _ in range(3):
        yaw, p_c, p_feet, _, A_hat, B_hat = _augmented(rng, params)
        Ad_ref, Bd_ref = discretize(A_hat, B_hat, dt)
        Ad, Bd = discrete_step_matrices(yaw, p_c, p_feet, dt, params)
        assert Ad.shape == (NX_AUG, NX_AUG) and Bd.shape == (NX_AUG, NU)
        assert np.abs(Ad - Ad_ref).max() < 1e-12
        assert np.abs(Bd - Bd_ref).max() < 1e-12 * max(1.0, np.abs(Bd_ref).max())


@pytest.mark.parametrize("dt", DTS)
def test_discretize_matches_numerical_integration(dt):
    """Zero-order hold: x(dt) of xhat' = A_hat xhat + B_hat u with constant u."""
    params = _params()
    rng = np.random.default_rng(SEED + 8)
    for _ in range(3):
        _, _, _, u, A_hat, B_hat = _augmented(rng, params)
        x0 = np.concatenate([rng.normal(size=NX), GRAVITY])
        sol = solve_ivp(
            lambda _t, x, u=u, A=A_hat, B=B_hat: A @ x + B @ u,
            (0.0, dt),
            x0,
            method="DOP853",
            rtol=1e-10,
            atol=1e-12,
        )
        assert sol.success
        Ad, Bd = discretize(A_hat, B_hat, dt)
        x1 = Ad @ x0 + Bd @ u
        assert np.abs(sol.y[:, -1] - x1).max() < 1e-9 * max(1.0, np.abs(x1).max())


@pytest.mark.parametrize("dt", DTS)
def test_gravity_column_free_fall(dt):
    params = _params()
    rng = np.random.default_rng(SEED + 9)
    yaw, p_c, p_feet, _ = _scenario(rng)
    Ad, Bd = discrete_step_matrices(yaw, p_c, p_feet, dt, params)
    assert np.abs(Ad[V_C, G] - dt * np.eye(3)).max() < 1e-15
    assert np.abs(Ad[P_C, G] - 0.5 * dt**2 * np.eye(3)).max() < 1e-15
    x0 = np.zeros(NX_AUG)
    x0[P_C] = p_c
    x0[G] = GRAVITY
    x1 = Ad @ x0 + Bd @ np.zeros(NU)
    assert x1[V_C] == pytest.approx([0.0, 0.0, -9.81 * dt], abs=1e-14)
    assert x1[P_C] - p_c == pytest.approx([0.0, 0.0, -0.5 * 9.81 * dt**2], abs=1e-14)
    assert np.array_equal(x1[G], GRAVITY)
    assert not x1[THETA].any() and not x1[OMEGA].any()


@pytest.mark.parametrize("dt", DTS)
def test_static_equilibrium(dt):
    """Feet point-symmetric under the CoM, vertical forces summing to m g, no moments: x stays."""
    params = _params()
    rng = np.random.default_rng(SEED + 10)
    for _ in range(3):
        yaw = rng.uniform(-np.pi, np.pi)
        p_c = rng.uniform(-1.0, 1.0, 3) + np.array([0.0, 0.0, 0.55])
        half = rot_z(yaw) @ [rng.uniform(-0.05, 0.05), 0.1, 0.0]
        p_feet = np.array([p_c + half, p_c - half]) + np.array([0.0, 0.0, -0.55])
        u = np.zeros(NU)
        for n in range(2):
            u[force_index(n)] = [0.0, 0.0, 0.5 * params.mass_kg * 9.81]
        x = np.zeros(NX_AUG)
        x[THETA] = [0.0, 0.0, yaw]
        x[P_C] = p_c
        x[G] = GRAVITY
        Ad, Bd = discrete_step_matrices(yaw, p_c, p_feet, dt, params)
        x_k = x.copy()
        for _ in range(50):
            x_k = Ad @ x_k + Bd @ u
        assert np.abs(x_k - x).max() < 1e-12
        # The nonlinear model agrees, also with the body tilted (zero net torque and force).
        for rp in ([0.0, 0.0], rng.uniform(-0.3, 0.3, 2)):
            x_nl = x[:NX].copy()
            x_nl[THETA][:2] = rp
            assert np.abs(srb_dynamics(x_nl, u, p_feet, params)).max() < 1e-12


# ------------------------------------------------------------------------------ rotation helpers
def test_skew():
    rng = np.random.default_rng(SEED + 11)
    for _ in range(10):
        a, b = rng.normal(size=(2, 3))
        S = skew(a)
        assert np.array_equal(S, -S.T)
        assert np.abs(S @ b - np.cross(a, b)).max() < 1e-15
    # the vectorized batch the MPC uses is pinocchio.skew row by row
    v = rng.normal(size=(7, 3))
    np.testing.assert_array_equal(skew_batch(v), np.array([pin.skew(r) for r in v]))


def test_euler_zyx_matrix_is_the_product_of_elementary_rotations():
    """Pinocchio's rpyToMatrix (which euler_zyx_matrix calls) is R = Rz(yaw) Ry(pitch) Rx(roll)."""
    rng = np.random.default_rng(SEED + 12)

    def elementary(axis: int, angle: float) -> np.ndarray:
        c, s = np.cos(angle), np.sin(angle)
        i, j = [(1, 2), (2, 0), (0, 1)][axis]
        R = np.eye(3)
        R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
        return R

    for _ in range(20):
        rpy = rng.uniform([-np.pi, -np.pi / 2, -np.pi], [np.pi, np.pi / 2, np.pi])
        R = euler_zyx_matrix(*rpy)
        expected = elementary(2, rpy[2]) @ elementary(1, rpy[1]) @ elementary(0, rpy[0])
        assert np.abs(R - expected).max() < 1e-15
        # orthonormal to round-off: pinocchio multiplies three rotations, a few eps (measured 5 eps)
        assert np.abs(R.T @ R - np.eye(3)).max() < 8 * np.finfo(float).eps


def test_euler_rate_matrix_matches_rotation_derivative():
    """Theta_dot = E^-1 omega_world, omega_world = vee(dR/dt Rᵀ), R = euler_zyx_matrix(Theta)."""
    rng = np.random.default_rng(SEED + 13)
    h = 1e-5
    for _ in range(20):
        theta = rng.uniform([-np.pi, -1.3, -np.pi], [np.pi, 1.3, np.pi])
        theta_dot = rng.normal(size=3)
        R = euler_zyx_matrix(*theta)
        dR = euler_zyx_matrix(*(theta + h * theta_dot)) - euler_zyx_matrix(*(theta - h * theta_dot))
        W = dR / (2.0 * h) @ R.T
        assert np.abs(W + W.T).max() < 1e-9
        omega = np.array([W[2, 1], W[0, 2], W[1, 0]])
        assert np.abs(euler_rate_matrix(*theta) @ omega - theta_dot).max() < 1e-8
