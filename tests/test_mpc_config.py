"""afmpc.mpc: invalid settings and horizons are rejected with a ConfigError before any solve."""

from __future__ import annotations

import numpy as np
import pytest

from afmpc.contact import ContactLimits
from afmpc.dynamics import NX, NX_AUG
from afmpc.errors import ConfigError
from afmpc.mpc import Horizon, Mpc, MpcConfig

K = 10


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(horizon=0),
        dict(horizon=51),
        dict(q_weights=(1.0,) * 11),
        dict(q_weights=(-1.0,) + (1.0,) * 11),
        dict(r_weight=0.0),
    ],
)
def test_bad_mpc_config_raises(kwargs) -> None:
    with pytest.raises(ConfigError):
        MpcConfig(**kwargs)


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(mu=0.0),
        dict(mu=2.5),
        dict(f_min_n=0.0),
        dict(f_min_n=600.0),
        dict(toe_m=0.0),
        dict(heel_m=-0.01),
        dict(yaw_moment_arm_m=-0.01),
        dict(cop_margin=1.1),
    ],
)
def test_bad_contact_limits_raise(kwargs) -> None:
    with pytest.raises(ConfigError):
        ContactLimits(**kwargs)


@pytest.mark.parametrize("kwargs", [dict(eps_abs=0.0), dict(max_iter=0)])
def test_bad_solver_settings_raise(kwargs) -> None:
    with pytest.raises(ConfigError):
        MpcConfig(**kwargs)


def _good_horizon() -> Horizon:
    return Horizon(
        dt=np.full(K, 0.03),
        contact=np.ones((K, 2), bool),
        p_feet=np.zeros((K, 2, 3)),
        x_ref=np.zeros((K, NX)),
    )


@pytest.mark.parametrize(
    "field, value",
    [
        ("contact", np.ones((K, 3), bool)),
        ("contact", np.ones((K - 1, 2), bool)),
        ("p_feet", np.zeros((K, 2, 2))),
        ("x_ref", np.zeros((K, NX_AUG))),
        ("dt", np.r_[np.full(K - 1, 0.03), 0.0]),
    ],
)
def test_bad_horizon_raises(field: str, value: np.ndarray) -> None:
    kwargs = {f: getattr(_good_horizon(), f) for f in ("dt", "contact", "p_feet", "x_ref")}
    kwargs[field] = value
    with pytest.raises(ConfigError):
        Horizon(**kwargs)


def test_horizon_length_and_empty_contact_raise() -> None:
    x0 = np.zeros(NX)
    x0[5] = 0.55
    with pytest.raises(ConfigError, match="expects 5"):
        Mpc(MpcConfig(horizon=5)).build(x0, _good_horizon())
    hz = _good_horizon()
    no_stance = Horizon(hz.dt, np.zeros((K, 2), bool), hz.p_feet, hz.x_ref)
    with pytest.raises(ConfigError, match="no stance foot"):
        Mpc().solve(x0, no_stance)
