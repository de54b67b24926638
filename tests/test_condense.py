"""The MPC's condensing (issue 13): :func:`afmpc.mpc.condense` against the plain recursion, and the
per-parameter constants of :func:`afmpc.dynamics.discrete_horizon_matrices` against the model."""

from __future__ import annotations

import numpy as np
import pytest

from afmpc.dynamics import (
    NU,
    NX_AUG,
    SrbParams,
    augmented_ab,
    continuous_ab,
    discrete_horizon_matrices,
    discretize,
    gravity_moment,
)
from afmpc.mpc import condense, condense_reference


def _horizon(rng: np.random.Generator, k: int, params: SrbParams) -> tuple[np.ndarray, np.ndarray]:
    yaw = rng.uniform(-np.pi, np.pi, k)
    p_c = rng.normal(size=(k, 3))
    p_feet = p_c[:, None, :] + rng.normal(scale=0.3, size=(k, 2, 3))
    dt = rng.uniform(0.02, 0.05, k)
    return discrete_horizon_matrices(yaw, p_c, p_feet, dt, params, rng.normal(scale=0.05, size=3))


@pytest.mark.parametrize("k", [1, 2, 10, 13])
def test_condense_matches_the_plain_recursion(k: int) -> None:
    """Equal to rounding: the same dot products, but BLAS may round a product of another width
    differently (OpenBLAS's Haswell kernels: by 1-2 ulp on the random matrices, 2026-12-22)."""
    rng = np.random.default_rng(k)
    generic = (rng.normal(size=(k, NX_AUG, NX_AUG)), rng.normal(size=(k, NX_AUG, NU)))
    for Ad, Bd in [_horizon(rng, k, SrbParams()), generic]:
        for a, b in zip(condense(Ad, Bd), condense_reference(Ad, Bd), strict=True):
            assert a.shape == b.shape and a.flags.c_contiguous
            scale = float(np.abs(b).max())
            np.testing.assert_allclose(a, b, rtol=0.0, atol=8 * np.finfo(float).eps * scale)


def test_condense_predicts_the_stepped_model() -> None:
    """An independent check: X = S_x x_0 + S_u U equals x_{i+1} = A_i x_i + B_i u_i stepped."""
    rng = np.random.default_rng(7)
    k = 10
    Ad, Bd = _horizon(rng, k, SrbParams())
    Sx, Su = condense(Ad, Bd)
    x0, U = rng.normal(size=NX_AUG), rng.normal(size=(k, NU))
    X, x = [], x0
    for i in range(k):
        x = Ad[i] @ x + Bd[i] @ U[i]
        X.append(x)
    predicted = (Sx @ x0 + Su @ U.ravel()).reshape(k, NX_AUG)
    np.testing.assert_allclose(predicted, np.array(X), rtol=1e-12, atol=1e-12)


def test_horizon_matrices_follow_the_params_they_are_given() -> None:
    """The body constants are computed once per (inertia, mass): a different or changed inertia and
    a different mass still give the model's matrices."""
    rng = np.random.default_rng(3)
    yaw, p_c, p_feet = rng.uniform(-1, 1, 1), rng.normal(size=(1, 3)), rng.normal(size=(1, 2, 3))
    dt = np.array([0.03])
    offset = np.array([0.01, -0.02, -0.05])
    heavy = SrbParams(mass_kg=20.0, inertia_body=np.diag([1.0, 0.8, 0.2]))
    changed = SrbParams()
    for params in (SrbParams(), heavy, changed):
        if params is changed:
            discrete_horizon_matrices(yaw, p_c, p_feet, dt, params, offset)  # cached, then changed in place
            params.inertia_body[:] = np.diag([0.3, 0.4, 0.5])
        Ad, Bd = discrete_horizon_matrices(yaw, p_c, p_feet, dt, params, offset)
        A, B = continuous_ab(yaw[0], p_c[0], p_feet[0], params)
        A_ref, B_ref = discretize(*augmented_ab(A, B, gravity_moment(yaw[0], offset, params)), dt[0])
        np.testing.assert_allclose(Ad[0], A_ref, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(Bd[0], B_ref, rtol=1e-12, atol=1e-14)
