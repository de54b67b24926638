"""The MPC's compiled condensing (:mod:`afmpc.mpc_compiled`) against the NumPy reference
(:func:`afmpc.dynamics.discrete_horizon_matrices` + :func:`afmpc.mpc.condense`), and the QP and
the solution it leads to."""

from __future__ import annotations

import numpy as np
import pytest

from afmpc.dynamics import NX, SrbParams, body_constants, discrete_horizon_matrices, skew
from afmpc.model import L_SELECT
from afmpc.mpc import Horizon, Mpc, MpcConfig, condense
from afmpc.mpc_compiled import condensed_horizon


def _inputs(rng: np.random.Generator, k: int) -> tuple:
    yaw = rng.uniform(-np.pi, np.pi, k)
    p_c = rng.normal(size=(k, 3))
    p_feet = p_c[:, None, :] + rng.normal(scale=0.3, size=(k, 2, 3))
    dt = rng.uniform(0.02, 0.05, k)
    return yaw, p_c, p_feet, dt


@pytest.mark.parametrize("k", [1, 2, 10, 13])
@pytest.mark.parametrize("with_offset", [False, True])
def test_compiled_condensing_agrees_with_the_reference(k: int, with_offset: bool) -> None:
    rng = np.random.default_rng(10 * k + with_offset)
    params = SrbParams(mass_kg=float(rng.uniform(5, 20)), inertia_body=np.diag(rng.uniform(0.05, 1.0, 3)))
    offset = rng.normal(scale=0.05, size=3) if with_offset else None
    yaw, p_c, p_feet, dt = _inputs(rng, k)
    Sx_ref, Su_ref = condense(*discrete_horizon_matrices(yaw, p_c, p_feet, dt, params, offset))
    m_skew = np.zeros((3, 3)) if offset is None else params.mass_kg * skew(offset)
    I_inv_body = body_constants(params)[0]
    Sx, Su = condensed_horizon(yaw, p_c, p_feet, dt, I_inv_body, params.mass_kg, m_skew, L_SELECT)
    assert Sx.shape == Sx_ref.shape and Su.shape == Su_ref.shape
    np.testing.assert_allclose(Sx, Sx_ref, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(Su, Su_ref, rtol=1e-12, atol=1e-13)
    assert not np.any(Su[np.abs(Su_ref) == 0.0])  # the structural zeros stay zero


def _walking_horizon(rng: np.random.Generator, k: int = 10) -> tuple[np.ndarray, Horizon]:
    dt = rng.uniform(0.02, 0.05, k)
    contact = np.array([[i % 10 < 5, i % 10 >= 5] for i in range(k)])
    x0 = np.zeros(NX)
    x0[2], x0[5], x0[9] = 0.1, 0.55, 1.2
    x_ref = np.tile(x0, (k, 1))
    x_ref[:, 3] = 1.2 * np.cumsum(dt)
    p_feet = np.zeros((k, 2, 3))
    p_feet[:, :, 0] = x_ref[:, 3:4] + rng.normal(scale=0.05, size=(k, 2))
    p_feet[:, 0, 1], p_feet[:, 1, 1] = 0.1, -0.1
    h = Horizon(dt=dt, contact=contact, p_feet=p_feet, x_ref=x_ref, com_offset=np.array([0.0, 0.0, -0.08]))
    return x0, h


def test_compiled_mpc_builds_and_solves_what_the_reference_does() -> None:
    rng = np.random.default_rng(5)
    assert MpcConfig().compiled  # the default
    ref, comp = Mpc(MpcConfig(compiled=False)), Mpc(MpcConfig())
    for _ in range(5):
        x0, h = _walking_horizon(rng)
        a, b = comp.build(x0, h), ref.build(x0, h)
        np.testing.assert_allclose(a.H, b.H, rtol=1e-10, atol=1e-12 * np.abs(b.H).max())
        np.testing.assert_allclose(a.g, b.g, rtol=1e-10, atol=1e-12 * np.abs(b.g).max())
        sa, sb = comp.solve(x0, h), ref.solve(x0, h)
        assert sa.ok and sb.ok
        np.testing.assert_allclose(sa.U, sb.U, atol=1e-4 * np.abs(sb.U).max())  # QP tolerance

