"""afmpc.mpc: the adaptive-frequency MPC QP (paper eq. 8-9d) against independent solves and physics.

The reference solutions come from OSQP, once on the very QP the MPC builds (same H, g, C, l, u) and
once on an un-condensed formulation written here from the paper: decision variables x_1..x_k and
u_0..u_{k-1}, the dynamics (eq. 9a) as equality constraints built step by step from
``discretize(*augmented_ab(*continuous_ab(...)))``, the contact limits written from the
``ContactLimits`` attributes (not from its ``rows()``), and eq. 9d as explicit ``u = 0`` rows.

Numerics. The QP's Hessian has eigenvalues down to 2 r = 2e-6 (input directions that barely move
the state, e.g. the last step's inputs or the split of a force between two stance feet), condition
numbers up to 5e8. In those directions a first-order solver's answer is only as good as its dual
residual divided by 2e-6: at the MPC's deployed ``eps_abs = 1e-7`` the forces differ from the exact
optimum by up to 0.04 N (objective equal to 1e-9). The solution comparisons therefore use
``eps_abs = 1e-9`` for ProxQP and OSQP with polishing (an exact KKT solve on the detected active
set; the test asserts that it succeeded), with tiny OSQP regularization and no scaling, without
which the polish step fails on these problems.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
import pytest
from qp_reference import osqp_optimum

from afmpc.contact import ContactLimits
from afmpc.dynamics import (
    NU,
    NX,
    NX_AUG,
    SrbParams,
    augmented_ab,
    continuous_ab,
    discrete_step_matrices,
    discretize,
    foot_input_index,
)
from afmpc.errors import AfmpcError, SolverError
from afmpc.model import rot_z
from afmpc.mpc import Horizon, Mpc, MpcConfig

SEED = 20261213
K = 10
N_INSTANCES = 20
KINDS = ("walk", "stand", "mixed")
TIGHT = MpcConfig(eps_abs=1e-9, max_iter=10_000)
OBJ_RTOL = 1e-7  # measured <= 2e-9 (condensed) on these instances
FORCE_ATOL_N = 1e-3  # measured <= 4.1e-4 N (ProxQP at 1e-9 vs the polished OSQP optimum)
LIMIT_ATOL = 1e-6  # N for forces, N m / N (a CoP distance in m) for the line-foot moments


# ---------------------------------------------------------------------------------------- helpers
def _gait_dt(rng: np.random.Generator, offset: int) -> np.ndarray:
    """dt (K,) of a walking schedule: 5 samples per step, consecutive steps >= 5 ms apart."""
    dts: list[float] = []
    d = rng.uniform(0.02, 0.05)
    while len(dts) < K + 5:
        dts += [d] * 5
        nd = d
        while abs(nd - d) < 0.005:
            nd = rng.uniform(0.02, 0.05)
        d = nd
    return np.array(dts[offset : offset + K])


def _random_instance(rng: np.random.Generator, kind: str) -> tuple[np.ndarray, Horizon]:
    """x0 near standing, a walking-like dt vector, a contact pattern, footholds and a reference."""
    x0 = np.zeros(NX)
    x0[0:2] = rng.uniform(-0.05, 0.05, 2)
    x0[2] = rng.uniform(-np.pi, np.pi)
    x0[3:6] = [rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), 0.55 + rng.uniform(-0.03, 0.03)]
    x0[6:9] = rng.uniform(-0.3, 0.3, 3)
    x0[9:12] = rng.uniform(-0.5, 0.5, 3)
    offset = int(rng.integers(0, 5))
    dt = _gait_dt(rng, offset)
    contact = np.zeros((K, 2), bool)
    if kind == "walk":  # alternating single support, a step boundary inside the horizon
        first = int(rng.integers(0, 2))
        for i in range(K):
            contact[i, (first + (i + offset) // 5) % 2] = True
    elif kind == "stand":
        contact[:] = True
    else:  # any mix of left, right and double support
        for i in range(K):
            choice = int(rng.integers(0, 3))
            contact[i] = True if choice == 2 else [choice == 0, choice == 1]
    Rz = rot_z(x0[2])
    nominal = np.array([[0.0, 0.09, -0.55], [0.0, -0.09, -0.55]])
    p_feet = np.empty((K, 2, 3))
    for i in range(K):
        for n in range(2):
            jitter = [rng.uniform(-0.15, 0.15), rng.uniform(-0.04, 0.04), rng.uniform(-0.05, 0.05)]
            p_feet[i, n] = x0[3:6] + Rz @ (nominal[n] + jitter)
    t = np.cumsum(dt)
    v_ref = rng.uniform(-1.5, 1.5, 2)
    x_ref = np.zeros((K, NX))
    x_ref[:, 0:2] = rng.uniform(-0.05, 0.05, 2)
    x_ref[:, 2] = x0[2] + rng.uniform(-0.2, 0.2)
    x_ref[:, 3] = x0[3] + v_ref[0] * t
    x_ref[:, 4] = x0[4] + v_ref[1] * t
    x_ref[:, 5] = 0.55 + rng.uniform(-0.05, 0.05)
    x_ref[:, 9:11] = v_ref
    return x0, Horizon(dt=dt, contact=contact, p_feet=p_feet, x_ref=x_ref)


def _foot_rows(limits: ContactLimits) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stance-foot constraints A u_n in [lo, hi] on u_n = [F_x, F_y, F_z, M_y, M_z], from the paper.

    Friction pyramid |F_x|, |F_y| <= mu F_z (9b); f_min <= F_z <= f_max (9c); centre of pressure
    x_cop = -M_y / F_z within [-c heel, c toe] (the ground's moment on the robot about the foot
    centre is r x F, so M_y = -x_cop F_z); torsional friction |M_z| <= mu a F_z.
    """
    mu, c = limits.mu, limits.cop_margin
    mz = limits.mu * limits.yaw_moment_arm_m
    A = np.array(
        [
            [1, 0, -mu, 0, 0],
            [-1, 0, -mu, 0, 0],
            [0, 1, -mu, 0, 0],
            [0, -1, -mu, 0, 0],
            [0, 0, 1, 0, 0],
            [0, 0, c * limits.toe_m, 1, 0],  # M_y >= -c toe F_z
            [0, 0, -c * limits.heel_m, 1, 0],  # M_y <= c heel F_z
            [0, 0, -mz, 0, 1],
            [0, 0, -mz, 0, -1],
        ],
        float,
    )
    lo = np.array([-np.inf] * 4 + [limits.f_min_n, 0.0, -np.inf, -np.inf, -np.inf])
    hi = np.array([0.0] * 4 + [limits.f_max_n, np.inf, 0.0, 0.0, 0.0])
    return A, lo, hi


def _ref_aug(horizon: Horizon, params: SrbParams) -> np.ndarray:
    return np.concatenate([horizon.x_ref, np.tile(params.gravity, (K, 1))], axis=1)


def _cost(X: np.ndarray, U: np.ndarray, horizon: Horizon, cfg: MpcConfig) -> float:
    """Eq. 8 evaluated directly: sum (x_{i+1} - ref)^T Q (x_{i+1} - ref) + r |u_i|^2."""
    e = X[:, :NX] - horizon.x_ref
    return float(np.sum(np.asarray(cfg.q_weights) * e * e) + cfg.r_weight * np.sum(U * U))


def _linearization(x0: np.ndarray, horizon: Horizon) -> np.ndarray:
    """States (K, 12) the MPC linearizes step i about: x0 for the first, then x_ref[i-1]."""
    return np.vstack([x0[None], horizon.x_ref[:-1]])


def _uncondensed(x0: np.ndarray, horizon: Horizon, cfg: MpcConfig) -> tuple[np.ndarray, np.ndarray]:
    """OSQP over w = [x_1..x_k (15 each), u_0..u_{k-1} (10 each)] with explicit dynamics rows."""
    params = cfg.srb
    nxs, nus = K * NX_AUG, K * NU
    n = nxs + nus
    x_lin = _linearization(x0, horizon)
    x0_aug = np.concatenate([x0, params.gravity])
    rows, lo, hi = [], [], []
    for i in range(K):
        A_c, B_c = continuous_ab(x_lin[i, 2], x_lin[i, 3:6], horizon.p_feet[i], params)
        Ad, Bd = discretize(*augmented_ab(A_c, B_c), horizon.dt[i])
        blk = np.zeros((NX_AUG, n))
        blk[:, i * NX_AUG : (i + 1) * NX_AUG] = np.eye(NX_AUG)
        blk[:, nxs + i * NU : nxs + (i + 1) * NU] = -Bd
        if i == 0:
            rhs = Ad @ x0_aug
        else:
            blk[:, (i - 1) * NX_AUG : i * NX_AUG] = -Ad
            rhs = np.zeros(NX_AUG)
        rows.append(blk)
        lo.append(rhs)
        hi.append(rhs)
    A_foot, lo_foot, hi_foot = _foot_rows(cfg.limits)
    for i in range(K):
        for foot in range(2):
            cols = nxs + i * NU + foot_input_index(foot)
            blk = np.zeros((len(lo_foot) if horizon.contact[i, foot] else 5, n))
            if horizon.contact[i, foot]:
                blk[:, cols] = A_foot
                lo.append(lo_foot)
                hi.append(hi_foot)
            else:  # eq. 9d: a swing foot exerts nothing
                blk[np.arange(5), cols] = 1.0
                lo.append(np.zeros(5))
                hi.append(np.zeros(5))
            rows.append(blk)
    q_diag = np.tile(np.r_[cfg.q_weights, np.zeros(NX_AUG - NX)], K)
    P = np.diag(2.0 * np.r_[q_diag, np.full(nus, cfg.r_weight)])
    q = np.r_[-2.0 * q_diag * _ref_aug(horizon, params).ravel(), np.zeros(nus)]
    w = osqp_optimum(P, q, np.vstack(rows), np.concatenate(lo), np.concatenate(hi))
    return w[:nxs].reshape(K, NX_AUG), w[nxs:].reshape(K, NU)


# ---------------------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def instances() -> list[tuple[np.ndarray, Horizon]]:
    rng = np.random.default_rng(SEED)
    return [_random_instance(rng, KINDS[i % 3]) for i in range(N_INSTANCES)]


@pytest.fixture(scope="module", params=["daqp", "proxqp"])
def tight(instances, request):
    """(problem, solution) of each instance with each QP solver at eps_abs = 1e-9."""
    out = []
    for x0, hz in instances:
        mpc = Mpc(replace(TIGHT, qp_solver=request.param))
        sol = mpc.solve(x0, hz)
        assert sol.ok, sol.status
        out.append((mpc.build(x0, hz), sol))
    return out


@pytest.fixture(scope="module")
def deployed(instances):
    """Solutions with the default MpcConfig, one warm-started Mpc through all instances."""
    mpc = Mpc()
    return [mpc.solve(x0, hz) for x0, hz in instances]


# ---------------------------------------------------------------------------------------- tests
@pytest.mark.parametrize("i", range(N_INSTANCES))
def test_qp_matches_osqp_on_the_same_data(tight, i: int) -> None:
    prob, sol = tight[i]
    z = sol.U.ravel()[prob.active]
    z_ref = osqp_optimum(prob.H, prob.g, prob.C, prob.l, prob.u)

    def obj(v):
        return 0.5 * v @ prob.H @ v + prob.g @ v

    assert abs(obj(z) - obj(z_ref)) <= OBJ_RTOL * abs(obj(z_ref))
    np.testing.assert_allclose(z, z_ref, rtol=0, atol=FORCE_ATOL_N)


@pytest.mark.parametrize("i", range(N_INSTANCES))
def test_condensing_matches_an_uncondensed_formulation(instances, tight, i: int) -> None:
    x0, hz = instances[i]
    prob, sol = tight[i]
    X_ref, U_ref = _uncondensed(x0, hz, TIGHT)
    J, J_ref = _cost(sol.X, sol.U, hz, TIGHT), _cost(X_ref, U_ref, hz, TIGHT)
    assert abs(J - J_ref) <= OBJ_RTOL * J_ref
    np.testing.assert_allclose(sol.U, U_ref, rtol=0, atol=FORCE_ATOL_N)
    # The condensed prediction of the MPC's own inputs equals the explicit dynamics' states.
    np.testing.assert_allclose(prob.predict(U_ref.ravel()), X_ref, rtol=0, atol=1e-8)
    # The condensed objective is eq. 8 less a constant: check the constant too.
    e0 = (prob.Sx @ prob.x0).reshape(K, NX_AUG)[:, :NX] - hz.x_ref
    const = float(np.sum(np.asarray(TIGHT.q_weights) * e0 * e0))
    z = sol.U.ravel()[prob.active]
    assert 0.5 * z @ prob.H @ z + prob.g @ z + const == pytest.approx(J, rel=1e-9)


def test_instances_exercise_the_constraints(tight) -> None:
    """Guard against a vacuous comparison: the optima sit on many limits and on every pattern."""
    n_active = [
        int(np.sum((p.C @ s.U.ravel()[p.active] > p.u - 1e-6) | (p.C @ s.U.ravel()[p.active] < p.l + 1e-6)))
        for p, s in tight
    ]
    assert min(n_active) >= 10, n_active
    n_z = {p.H.shape[0] for p, _ in tight}
    assert {50, 100} <= n_z and len(n_z) >= 3, n_z  # single support, double support, mixes


def test_every_force_respects_the_contact_limits(instances, deployed) -> None:
    lim = ContactLimits()
    tol = LIMIT_ATOL
    for (_, hz), sol in zip(instances, deployed, strict=True):
        assert sol.ok, sol.status
        for i in range(K):
            for foot in range(2):
                fx, fy, fz, my, mz = sol.U[i, foot_input_index(foot)]
                if not hz.contact[i, foot]:
                    assert (fx, fy, fz, my, mz) == (0.0, 0.0, 0.0, 0.0, 0.0)  # eliminated: exact
                    continue
                assert lim.f_min_n - tol <= fz <= lim.f_max_n + tol
                assert abs(fx) <= lim.mu * fz + tol and abs(fy) <= lim.mu * fz + tol
                x_cop = -my / fz
                assert -lim.cop_margin * lim.heel_m - tol <= x_cop <= lim.cop_margin * lim.toe_m + tol
                assert abs(mz) / fz <= lim.mu * lim.yaw_moment_arm_m + tol


def test_stationary_equilibrium_forces_carry_the_weight() -> None:
    """Feet symmetric under the CoM, x_ref = x0 at rest: each step's forces sum to m g, no moments.

    With the default R = 1e-6 the optimum is biased away from m g at the end of the horizon (the
    last inputs barely move the weighted state, so R pulls them down by up to 10 N) and, with
    varying dt, everywhere (R is per step, not per second: inputs shift from short to long steps,
    3 N on u0). R = 1e-12 makes the exact optimum the equilibrium; measured error <= 3.7e-4 N
    with ProxQP. DAQP, an active-set method on a factorization of H, misses it by 0.17 N on a
    Hessian this singular (at the deployed R = 1e-6 it is the more accurate of the two,
    ``benchmarks/bench_qp_solvers.py``), so this check of the formulation runs on ProxQP.
    """
    cfg = MpcConfig(r_weight=1e-12, eps_abs=1e-9, max_iter=10_000, qp_solver="proxqp")
    m, g = cfg.srb.mass_kg, -cfg.srb.gravity[2]
    x0 = np.zeros(NX)
    x0[2] = 0.3
    x0[3:6] = [0.1, 0.2, 0.55]
    side = rot_z(x0[2]) @ np.array([0.0, 0.1, 0.0])
    feet = np.array([x0[3:6] + side, x0[3:6] - side])
    feet[:, 2] = 0.0
    for dt in (np.full(K, 0.03), np.array([0.02, 0.03, 0.05, 0.04, 0.02, 0.03, 0.05, 0.04, 0.02, 0.03])):
        hz = Horizon(
            dt=dt,
            contact=np.ones((K, 2), bool),
            p_feet=np.broadcast_to(feet, (K, 2, 3)).copy(),
            x_ref=np.tile(x0, (K, 1)),
        )
        U = Mpc(cfg).solve(x0, hz).U
        total = U[:, 0:3] + U[:, 3:6]
        np.testing.assert_allclose(total, np.tile([0.0, 0.0, m * g], (K, 1)), rtol=0, atol=1e-3)
        np.testing.assert_allclose(U[:, 6:], 0.0, atol=1e-6)
        np.testing.assert_allclose(U[:, 0:3], U[:, 3:6], rtol=0, atol=1e-3)  # symmetric split


def test_default_r_bias_at_equilibrium_is_small_for_constant_dt() -> None:
    """The deployed weights at equilibrium, constant dt: u0 within 0.02 N of m g (measured 9e-3 N)."""
    x0 = np.zeros(NX)
    x0[3:6] = [0.0, 0.0, 0.55]
    feet = np.array([[0.0, 0.1, 0.0], [0.0, -0.1, 0.0]])
    hz = Horizon(
        np.full(K, 0.03), np.ones((K, 2), bool), np.broadcast_to(feet, (K, 2, 3)).copy(), np.tile(x0, (K, 1))
    )
    sol = Mpc().solve(x0, hz)
    m, g = MpcConfig().srb.mass_kg, 9.81
    assert abs(sol.u0[2] + sol.u0[5] - m * g) <= 0.02
    assert np.all(np.abs(sol.U[:, 6:]) <= 1e-6)


def test_prediction_uses_each_steps_own_dt(instances) -> None:
    rng = np.random.default_rng(SEED + 1)
    cfg = MpcConfig()
    for x0, hz in instances[:6]:
        prob = Mpc(cfg).build(x0, hz)
        U = rng.normal(size=(K, NU)) * 30.0 + np.r_[0, 0, 54, 0, 0, 54, 0, 0, 0, 0]
        x_lin = _linearization(x0, hz)
        x = np.concatenate([x0, cfg.srb.gravity])
        X = []
        for i in range(K):
            Ad, Bd = discrete_step_matrices(x_lin[i, 2], x_lin[i, 3:6], hz.p_feet[i], hz.dt[i], cfg.srb)
            x = Ad @ x + Bd @ U[i]
            X.append(x)
        np.testing.assert_allclose(prob.predict(U.ravel()), np.array(X), rtol=0, atol=1e-10)
        # A constant dt (the mean) predicts something else: the dt vector is really used.
        const = Horizon(np.full(K, hz.dt.mean()), hz.contact, hz.p_feet, hz.x_ref)
        X_const = Mpc(cfg).build(x0, const).predict(U.ravel())
        assert np.abs(X_const[:, 3:6] - np.array(X)[:, 3:6]).max() > 1e-3  # m
        # The total time matters too: the last position moves by at least v * delta_t.
        assert not np.allclose(X_const, np.array(X), atol=1e-6)


def test_warm_started_solve_equals_a_cold_one(instances) -> None:
    mpc = Mpc(TIGHT)
    walks = [inst for i, inst in enumerate(instances) if KINDS[i % 3] == "walk"]
    for x0, hz in walks:  # same size QPs: each solve after the first is warm-started
        warm = mpc.solve(x0, hz)
        cold = Mpc(TIGHT).solve(x0, hz)
        assert warm.ok and cold.ok
        np.testing.assert_allclose(warm.U, cold.U, rtol=0, atol=FORCE_ATOL_N)


# ---------------------------------------------------------------------------------------- failures
@pytest.mark.parametrize(
    ("solver", "status"), [("daqp", "DAQP_ITERLIMIT"), ("proxqp", "PROXQP_MAX_ITER_REACHED")]
)
def test_first_solve_failure_raises_a_one_line_solver_error(instances, solver: str, status: str) -> None:
    x0, hz = instances[0]
    with pytest.raises(SolverError) as err:
        Mpc(MpcConfig(max_iter=1, qp_solver=solver)).solve(x0, hz)
    msg = str(err.value)
    assert "\n" not in msg
    assert f"{solver} (MPC)" in msg and status in msg and "first solve" in msg
    assert err.value.status == status


def _shifted(U: np.ndarray) -> np.ndarray:
    return np.vstack([U[1:], U[-1:]])


def _equilibrium() -> tuple[np.ndarray, Horizon]:
    """Standing at rest over symmetric feet, x_ref = x0: ProxQP needs 2 iterations."""
    x0 = np.zeros(NX)
    x0[3:6] = [0.0, 0.0, 0.55]
    feet = np.array([[0.0, 0.1, 0.0], [0.0, -0.1, 0.0]])
    hz = Horizon(
        dt=np.full(K, 0.03),
        contact=np.ones((K, 2), bool),
        p_feet=np.broadcast_to(feet, (K, 2, 3)).copy(),
        x_ref=np.tile(x0, (K, 1)),
    )
    return x0, hz


def test_failure_after_a_good_solve_keeps_the_last_plan_shifted() -> None:
    """A NaN state (a broken estimate) after a good solve: ok=False and the last plan, shifted.

    The state is now rejected before the solver (status "non-finite state"); max_iter = 5 keeps the
    test cheap should it ever reach ProxQP again, where every iteration on NaN data costs ~13 ms.
    """
    x0, hz = _equilibrium()
    mpc = Mpc(MpcConfig(max_iter=5))
    good = mpc.solve(x0, hz)
    assert good.ok and good.iterations <= 5
    bad_x = x0.copy()
    bad_x[3] = np.nan
    first = mpc.solve(bad_x, hz)
    assert not first.ok and first.status == "non-finite state"
    np.testing.assert_array_equal(first.U, _shifted(good.U))
    np.testing.assert_array_equal(first.X, _shifted(good.X))
    assert np.all(np.isfinite(first.U))
    second = mpc.solve(bad_x, hz)  # a second failure shifts once more
    assert not second.ok
    np.testing.assert_array_equal(second.U, _shifted(_shifted(good.U)))
    again = mpc.solve(x0, hz)  # and a good state recovers (fresh QP, not the failed one)
    assert again.ok
    np.testing.assert_allclose(again.U, good.U, rtol=0, atol=1e-6)


def test_iteration_limit_after_a_good_solve_keeps_the_plan(instances) -> None:
    """max_iter = 10 (ProxQP's limit on its *outer* iterations: the single-support instance needs 7,
    the double-support one 19, though ``iterations`` reports the inner ones, 53 and 133): the first
    solve succeeds, the second (a QP of another size, built afresh) hits the limit. (ProxQP's
    iteration semantics; DAQP's limit is covered by the first-solve test above.)"""
    walk_x0, walk_hz = instances[0]
    stand_x0, stand_hz = instances[1]
    assert Mpc().solve(stand_x0, stand_hz).ok  # solvable: only the limit makes it fail below
    mpc = Mpc(MpcConfig(max_iter=10, qp_solver="proxqp"))
    good = mpc.solve(walk_x0, walk_hz)
    assert good.ok
    bad = mpc.solve(stand_x0, stand_hz)
    assert not bad.ok and bad.status == "PROXQP_MAX_ITER_REACHED"
    np.testing.assert_array_equal(bad.U, _shifted(good.U))
    np.testing.assert_array_equal(bad.X, _shifted(good.X))


def test_non_finite_input_is_rejected_before_the_solver() -> None:
    x0, hz = _equilibrium()
    mpc = Mpc(MpcConfig(max_iter=10))  # a valid QP of this size takes < 1 ms for 10 iterations
    assert mpc.solve(x0, hz).ok
    bad_x = x0.copy()
    bad_x[3] = np.nan
    t0 = time.perf_counter()
    try:
        rejected = not mpc.solve(bad_x, hz).ok
    except AfmpcError:
        rejected = True
    elapsed_s = time.perf_counter() - t0
    assert rejected
    assert elapsed_s < 0.02, f"{elapsed_s:.3f} s"  # 0.14 s before b6a2372 (10 ProxQP iterations on NaN)


def test_centre_of_pressure_ranges_enter_the_constraint_rows() -> None:
    """Per-foot CoP ranges: the QP's rows equal ContactLimits.rows(range) stacked foot by foot."""
    from scipy.linalg import block_diag

    x0, hz = _equilibrium()
    rng = np.random.default_rng(11)
    contact = np.ones((K, 2), bool)
    contact[:5, 1] = False
    contact[5:, 0] = False
    d_min = rng.uniform(-0.03, 0.0, (K, 2))
    cop = np.stack([d_min, d_min + rng.uniform(0.01, 0.05, (K, 2))], axis=-1)
    hz = Horizon(dt=hz.dt, contact=contact, p_feet=hz.p_feet, x_ref=hz.x_ref, cop=cop)
    mpc = Mpc()
    prob = mpc.build(x0, hz)
    limits = mpc.config.limits
    blocks = [limits.rows(tuple(cop[i, n])) for i in range(K) for n in range(2) if contact[i, n]]
    expected = block_diag(*blocks)
    np.testing.assert_array_equal(prob.C, expected)
    sol = mpc.solve(x0, hz)
    assert sol.ok
    for i in range(K):
        n = 0 if contact[i, 0] else 1
        fz, my = sol.U[i, 3 * n + 2], sol.U[i, 6 + 2 * n]
        # M_y = -d F_z with d the centre of pressure: d must lie in its range
        assert -cop[i, n, 1] * fz - 1e-6 <= my <= -cop[i, n, 0] * fz + 1e-6


# ------------------------------------------------------------------ stance legs' torque limits
def _standing_horizon(robot, push_mps: float) -> tuple[np.ndarray, np.ndarray, Horizon]:
    """The standing robot, a reference moving off at ``push_mps``; foot 0 stands for steps 0-5,
    foot 1 for 0-2 and lands again at step 6."""
    robot.update(robot.standing_configuration(), np.zeros(16))
    x0 = np.zeros(NX)
    x0[3:6] = robot.com_position()
    contact = np.ones((K, 2), bool)
    contact[6:, 0] = False
    contact[3:6, 1] = False
    dt = np.full(K, 0.03)
    x_ref = np.tile(x0, (K, 1))
    x_ref[:, 3] += push_mps * np.cumsum(dt)
    x_ref[:, 9] = push_mps
    feet = np.broadcast_to(robot.foot_positions(), (K, 2, 3)).copy()
    return x0, contact, Horizon(dt=dt, contact=contact, p_feet=feet, x_ref=x_ref)


def _leg_torques(rows, U: np.ndarray) -> list[np.ndarray]:
    """|tau| / tau_max of each (step, foot) pair the rows cover, for inputs U (k, 10)."""
    return [
        np.abs(rows.bias[n] + rows.A[n] @ U[i, foot_input_index(n)]) / rows.tau_max[n]
        for n in range(2)
        for i in range(rows.steps[n])
    ]


def test_leg_torque_rows_keep_the_stance_legs_within_their_limits(robot) -> None:
    """A hard push asks the standing legs for more torque than they have; with the rows, the
    continuing stances stay within it (the later landing has no rows: its posture is unknown)."""
    from afmpc.mpc import LegTorqueRows

    x0, contact, hz = _standing_horizon(robot, push_mps=3.0)
    rows = LegTorqueRows.of(robot, 0.0, contact)
    assert rows.steps == (6, 3)
    free = Mpc().solve(x0, hz)
    assert max(r.max() for r in _leg_torques(rows, free.U)) > 1.2  # the test can fail
    mpc = Mpc()
    limited_hz = replace(hz, leg_torque=rows)
    prob = mpc.build(x0, limited_hz)
    assert prob.C.shape[0] == Mpc().build(x0, hz).C.shape[0] + 5 * (6 + 3)
    sol = mpc.solve(x0, limited_hz)
    assert sol.ok
    assert max(r.max() for r in _leg_torques(rows, sol.U)) <= 1.0 + 1e-6


def test_leg_torque_map_is_the_feet_jacobian_transpose(robot) -> None:
    """tau = h - J^T u: every column of J against finite differences of the foot's position and
    rotation over the leg's joints (the moments about the yaw frame's y and z axes, at a yaw of
    0.4 rad), and the bias against Pinocchio's RNEA at a nonzero velocity with no acceleration."""
    import pinocchio as pin

    from afmpc.model import rot_z
    from afmpc.mpc import LegTorqueRows

    _, contact, _ = _standing_horizon(robot, push_mps=0.0)
    rng = np.random.default_rng(5)
    q = robot.standing_configuration()
    q[7:] += rng.uniform(-0.2, 0.2, 10)
    v = rng.normal(0.0, 0.5, 16)
    yaw = 0.4
    robot.update(q, v)
    rows = LegTorqueRows.of(robot, yaw, contact)
    rnea = pin.rnea(robot.pin_model, robot.pin_model.createData(), q, v, np.zeros(16))
    axes = rot_z(yaw)[:, 1:].T  # the yaw frame's y and z axes (world)
    eps = 1e-6

    def foot(n: int, j: int, step: float) -> tuple[np.ndarray, np.ndarray]:
        qq = q.copy()
        qq[7 + 5 * n + j] += step
        robot.update(qq, np.zeros(16))
        return robot.foot_positions()[n].copy(), robot.foot_rotations()[n].copy()

    for n in range(2):
        J = np.empty((5, 5))
        for j in range(5):
            (p1, R1), (p0, R0) = foot(n, j, eps), foot(n, j, -eps)
            omega = pin.log3(R1 @ R0.T) / (2 * eps)  # world-frame rotation per radian of the joint
            J[:, j] = np.r_[(p1 - p0) / (2 * eps), axes @ omega]
        np.testing.assert_allclose(rows.A[n], -J.T, atol=1e-6)
        np.testing.assert_allclose(rows.bias[n], rnea[6 + 5 * n : 11 + 5 * n], atol=1e-9)
        assert np.abs(rows.bias[n]).max() > 0.1  # gravity and the velocity terms are in it
