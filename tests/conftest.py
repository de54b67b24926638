"""Shared fixtures for the afmpc test suite."""

from __future__ import annotations

import pytest

from afmpc.model import RobotModel


@pytest.fixture(scope="session")
def robot() -> RobotModel:
    """The biped, built once per session (MuJoCo and Pinocchio views of the packaged MJCF).

    ``RobotModel`` keeps an internal ``pin.Data``; tests must not rely on its cached kinematics
    between tests: each calls ``robot.update(q, v)`` before its queries.
    """
    return RobotModel()
