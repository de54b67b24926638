"""afmpc.wbc.tasks: every task's Jacobian against finite differences of its error (afmpc.testing).

Each task is checked at seeded random configurations near the nominal stance (any yaw, tilt up to
0.05 rad, joints within 0.1 rad of nominal) with its reference at the configuration itself (zero
error, where the Jacobian is the error's exact derivative) or, for the position rows, anywhere.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from afmpc.testing import FD_ATOL, check_jacobian
from afmpc.types import BodyTarget
from afmpc.wbc import Wbc
from afmpc.wbc.problem import dc_pinv
from afmpc.wbc.tasks import (
    BodyOrientationTask,
    BodyPositionTask,
    ContactTask,
    FootTask,
    SwingFootTask,
    Task,
    TickState,
    foot_poses,
)

SEED = 777
N_CONFIGS = 6
GAINS = (np.full(3, 100.0), np.full(3, 20.0))
#: Away from zero error the orientation Jacobian (the angular velocity's) differs from the
#: derivative of log(R R_ref^T) by the inverse right Jacobian of SO(3), I + [e]x / 2 + O(|e|^2):
#: relative deviation up to |e| / 2.
ORIENTATION_ERROR_RAD = 0.05


def _configs(robot, rng: np.random.Generator):
    for _ in range(N_CONFIGS):
        q = robot.standing_configuration(np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), 0.55]))
        rpy = [rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05), rng.uniform(-np.pi, np.pi)]
        q[3:7] = pin.Quaternion(pin.rpy.rpyToMatrix(*rpy)).coeffs()
        q[7:] += rng.uniform(-0.1, 0.1, 10)
        yield q, rng.normal(size=16) * 0.3


def _state(robot, q: np.ndarray, v: np.ndarray) -> TickState:
    robot.update(q, v)
    return TickState.of(robot, q, v)


def _check(robot, task: Task, q: np.ndarray, v: np.ndarray, rng, **tol):
    s = _state(robot, q, v)
    J = task.jacobian(s)
    e0 = task.error(s)
    out = check_jacobian(robot.pin_model, lambda qq: task.error(_state(robot, qq, v)), J, q, rng, **tol)
    robot.update(q, v)  # leave the model at the configuration checked
    return e0, out


def _target_at(robot, q: np.ndarray, rng, dp: float, drpy: float) -> BodyTarget:
    robot.update(q)
    R, p = robot.trunk_pose()
    rpy = pin.rpy.matrixToRpy(R)
    return BodyTarget(p=p + rng.uniform(-dp, dp, 3), rpy=rpy + rng.uniform(-drpy, drpy, 3))


def _tasks_at(robot, q: np.ndarray, rng) -> list[Task]:
    """One instance of every task class, referenced at q (zero error but for the position)."""
    robot.update(q)
    feet = foot_poses(robot)
    return [
        ContactTask((0, 1), reference=feet, kd_pitch=100.0),
        ContactTask((1,), reference=(feet[1],), kd_pitch=0.0),
        SwingFootTask((0,), reference=(feet[0],), acc=np.zeros(5)),
        BodyPositionTask(_target_at(robot, q, rng, 0.05, 0.0), *GAINS),
        BodyOrientationTask(_target_at(robot, q, rng, 0.0, 0.0), *GAINS),
    ]


def _concrete_subclasses(cls: type) -> set[type]:
    out = set()
    for sub in cls.__subclasses__():
        out |= _concrete_subclasses(sub)
        if not getattr(sub, "__abstractmethods__", None):
            out.add(sub)
    return out


def test_every_task_class_is_checked(robot) -> None:
    """Adding a task class without a Jacobian check fails here. (Compared by name: a slotted
    dataclass replaces its class, and the original lingers among the subclasses until collected.)"""
    tasks = _tasks_at(robot, robot.standing_configuration(), np.random.default_rng(0))
    assert {c.__qualname__ for c in _concrete_subclasses(Task)} == {type(t).__qualname__ for t in tasks}


@pytest.mark.parametrize("k", range(5))
def test_task_jacobians_match_finite_differences(robot, k: int) -> None:
    rng = np.random.default_rng(SEED + k)
    for q, v in _configs(robot, rng):
        task = _tasks_at(robot, q, rng)[k]
        e0, out = _check(robot, task, q, v, rng)
        if not isinstance(task, BodyPositionTask):
            np.testing.assert_allclose(e0, 0.0, atol=1e-12)  # referenced at q
        assert out.max_error <= FD_ATOL  # measured <= 4e-10 (unit directions)


def test_orientation_jacobian_away_from_the_target_is_first_order(robot) -> None:
    """At |e| = 0.05 rad the plain angular-velocity Jacobian is within |e| (relative) of the
    derivative of the error, and not within 1e-3: the check sees the difference."""
    rng = np.random.default_rng(SEED)
    for q, v in _configs(robot, rng):
        task = BodyOrientationTask(_target_at(robot, q, rng, 0.0, ORIENTATION_ERROR_RAD), *GAINS)
        e0, _ = _check(robot, task, q, v, rng, rtol=float(np.linalg.norm(task.error(_state(robot, q, v)))))
        assert 0.0 < np.linalg.norm(e0) <= np.sqrt(3) * ORIENTATION_ERROR_RAD
    with pytest.raises(AssertionError, match="Jacobian row"):
        _check(robot, task, q, v, rng, rtol=1e-3)


def test_the_check_catches_a_wrong_jacobian(robot) -> None:
    rng = np.random.default_rng(SEED)
    q, v = next(_configs(robot, rng))
    task = _tasks_at(robot, q, rng)[0]
    s = _state(robot, q, v)
    J = task.jacobian(s).copy()
    J[2, 8] += 1e-3  # one entry of one foot's vertical row (a hip joint)
    with pytest.raises(AssertionError, match="row 2"):
        check_jacobian(robot.pin_model, lambda qq: task.error(_state(robot, qq, v)), J, q, rng)


def test_foot_task_error_needs_a_reference(robot) -> None:
    q = robot.standing_configuration()
    with pytest.raises(ValueError, match="reference"):
        ContactTask((0,)).error(_state(robot, q, np.zeros(16)))


def test_tasks_realized_by_the_projection_have_zero_objective_gradient(robot) -> None:
    """Single support without swing accelerations: contact (5 rows) then body (6 rows) are both
    realized exactly by qdd_cmd, so each task's least-squares objective is at its minimum there."""
    rng = np.random.default_rng(SEED)
    wbc = Wbc(robot)
    for q, v in _configs(robot, rng):
        s = _state(robot, q, v)
        target = _target_at(robot, q, rng, 0.03, 0.05)
        levels = wbc.tasks((0,), target)
        prob = wbc.build(q, v, np.array([True, False]), np.zeros(10), target)
        for task in [t for level in levels for t in level]:
            assert isinstance(task, FootTask | BodyPositionTask | BodyOrientationTask)
            H, c = task.objective(s)
            grad = H @ prob.qdd_cmd + c
            assert np.abs(grad).max() <= 1e-6 * max(1.0, np.abs(c).max()), type(task).__name__


def test_dc_pinv_is_the_dynamically_consistent_inverse() -> None:
    """M^-1 J^T (J M^-1 J^T + damping I)^-1: a right inverse of J for a full-rank J, also for a
    rank-deficient J (then through the damping), and the LU fallback when the Cholesky fails."""
    rng = np.random.default_rng(SEED)
    A = rng.normal(size=(16, 16))
    M_inv = A @ A.T / 16 + np.eye(16)
    J = rng.normal(size=(6, 16))
    J_bar = dc_pinv(J, M_inv, 1e-8)
    np.testing.assert_allclose(J @ J_bar, np.eye(6), atol=1e-7)
    lam = J @ M_inv @ J.T
    np.testing.assert_allclose(J_bar, M_inv @ J.T @ np.linalg.inv(lam + 1e-8 * np.eye(6)), atol=1e-10)
    J2 = np.vstack([J, J[:1]])  # two equal rows: singular without the damping
    assert np.all(np.isfinite(dc_pinv(J2, M_inv, 1e-8)))
    shift = -np.linalg.eigvalsh(lam)[0] - 0.5  # makes J M^-1 J^T + shift I indefinite, invertible
    expected = np.linalg.solve(lam + shift * np.eye(6), J @ M_inv).T
    np.testing.assert_allclose(dc_pinv(J, M_inv, shift), expected, atol=1e-10)


def test_a_stance_foot_pitched_beyond_the_free_range_is_brought_back(robot) -> None:
    """ContactTask's pitch rows: -kd omega - kp (theta - clip(theta, +-free)), the foot pitch theta
    set by the ankle joint from the standing pose (toe down positive, as afmpc.metrics)."""
    from afmpc.model import foot_pitch

    v = np.zeros(16)
    v[6 + 4] = 0.5  # the left ankle turning
    brought = 0
    for ankle in (-0.4, -0.1, 0.0, 0.1, 0.4):
        q = robot.standing_configuration()
        q[7 + 4] += ankle
        s = _state(robot, q, v)
        theta = foot_pitch(robot.foot_rotations())
        task = ContactTask((0, 1), kd_pitch=100.0, kp_pitch=2500.0, pitch_free_rad=0.15)
        a = task.acceleration(s)
        omega = task.jacobian(s)[3::5] @ v
        expected = -100.0 * omega - 2500.0 * (theta - np.clip(theta, -0.15, 0.15))
        np.testing.assert_allclose(a[3::5], expected, rtol=1e-12, atol=1e-12)
        assert np.all(a[[0, 1, 2, 4, 5, 6, 7, 9]] == 0.0)
        if abs(theta[0]) > 0.15:  # brought back towards level, against its pitch
            assert np.sign(a[3] + 100.0 * omega[0]) == -np.sign(theta[0])
            brought += 1
        assert abs(theta[1]) < 0.15  # the right foot, untouched, is level: damping only
    assert brought == 2  # the two +-0.4 rad ankles
