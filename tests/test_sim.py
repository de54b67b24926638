"""The simulation harness: feedback, contacts, the fall detector, holding the trunk, logging."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from afmpc.errors import ConfigError
from afmpc.factory import flat_terrain
from afmpc.sim import Logger, SimConfig, Simulator
from afmpc.terrain import Stone, Terrain


@pytest.fixture(scope="module")
def terrain() -> Terrain:
    return flat_terrain(3.0)


def test_standing_start_has_both_feet_on_the_platform(robot, terrain: Terrain) -> None:
    sim = Simulator(terrain, robot)
    st = sim.state()
    robot.update(st.q_pin)
    feet = robot.foot_positions()
    np.testing.assert_allclose(feet[:, 0], terrain.start_foot_x, atol=1e-12)
    np.testing.assert_allclose(feet[:, 2], terrain.start.top, atol=1e-12)
    for _ in range(5):
        sim.step(np.zeros(10))
    contact, stones = sim.foot_contacts()
    assert contact.all() and stones == (0, 0)
    assert sim.fall_reason() is None


def test_feedback_state_matches_the_mujoco_state(robot, terrain: Terrain) -> None:
    sim = Simulator(terrain, robot)
    rng = np.random.default_rng(3)
    q = sim.standing_pose()
    rpy = np.array([0.05, -0.08, 0.3])
    q[3:7] = pin.Quaternion(pin.rpy.rpyToMatrix(*rpy)).coeffs()
    v = rng.normal(size=16)
    sim.reset(q, v)
    st = sim.state()
    np.testing.assert_allclose(st.x[0:3], rpy, atol=1e-12)
    np.testing.assert_allclose(st.x[3:6], q[0:3], atol=1e-12)
    R = pin.rpy.rpyToMatrix(*rpy)
    np.testing.assert_allclose(st.x[6:9], R @ v[3:6], atol=1e-12)  # omega in the world frame
    np.testing.assert_allclose(st.x[9:12], R @ v[0:3], atol=1e-12)  # CoM velocity, world frame
    np.testing.assert_allclose(st.q_pin, q, atol=1e-12)
    np.testing.assert_allclose(st.v_pin, v, atol=1e-12)
    np.testing.assert_allclose(st.q, q[7:], atol=1e-12)


def test_held_trunk_legs_hang_free(robot, terrain: Terrain) -> None:
    sim = Simulator(terrain, robot, SimConfig(hold_trunk=True))
    q = sim.standing_pose()
    q[2] += 0.3  # well above the platform: the legs touch nothing
    sim.reset(q)
    p0 = sim.state().x[3:6].copy()
    for _ in range(5000):  # 5 s: the lightly damped leg pendulums settle (time constant ~1 s)
        sim.step(np.zeros(10))
    st = sim.state()
    assert np.abs(st.x[3:6] - p0).max() < 0.005  # the weld holds the trunk
    assert np.abs(st.x[0:3]).max() < 0.02
    assert not st.contact.any() and sim.data.ncon == 0
    # Measured: after 5 s the joint rates are below 0.08 rad/s (from ~10 rad/s in the first swing).
    assert np.abs(st.qd).max() < 0.1
    # Hanging under gravity the knees unfold to their straight limit, and the legs mirror each other.
    np.testing.assert_allclose(st.q[[3, 8]], robot.q_max[[3, 8]], atol=0.02)
    mirror = np.array([-1.0, -1.0, 1.0, 1.0, 1.0])
    np.testing.assert_allclose(st.q[5:], mirror * st.q[:5], atol=1e-6)


def _unpowered_fall(sim: Simulator, ticks: int) -> str | None:
    """Step with zero torques until the fall detector speaks (its reason) or ``ticks`` pass (None)."""
    for _ in range(ticks):
        sim.step(np.zeros(10))
        reason = sim.fall_reason()
        if reason:
            return reason
    return None


def test_unpowered_robot_dropped_on_the_platform_falls(robot, terrain: Terrain) -> None:
    sim = Simulator(terrain, robot)
    q = sim.standing_pose()
    q[2] += 0.05
    sim.reset(q)
    reason = _unpowered_fall(sim, 3000)
    assert reason is not None
    assert "too low" in reason or "non-foot contact" in reason or "tilted" in reason


def test_a_foot_on_the_floor_is_a_fall(robot) -> None:
    # A start platform that ends under the right foot's heel: that foot drops to the floor.
    course = Terrain(
        (
            Stone(x=0.5, top=0.0, size_x=1.4, size_y=0.6, shape="flat"),
            Stone(x=2.0, top=0.0, size_x=1.0, size_y=0.6, shape="flat"),
        )
    )
    sim = Simulator(course, robot)
    q = sim.standing_pose()
    q[0] += 0.9  # the feet beyond the platform's front edge (x = 1.2)
    q[2] += 0.02
    sim.reset(q)
    assert _unpowered_fall(sim, 2000) is not None


def test_logger_round_trip(tmp_path) -> None:
    log = Logger()
    for k in range(3):
        log.log(t=0.001 * k, x=np.full(12, k), contact=[True, False])
    arrays = log.arrays()
    assert arrays["x"].shape == (3, 12) and arrays["contact"].shape == (3, 2)
    path = tmp_path / "log.npz"
    log.save(path, note="hello")
    back = np.load(path)
    np.testing.assert_array_equal(back["x"], arrays["x"])
    assert str(back["note"]) == "hello"


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [({"control_dt_s": 0.0}, "control_dt_s"), ({"physics_dt_s": 0.0003}, "physics_dt_s")],
)
def test_bad_sim_config_is_rejected(kwargs, field) -> None:
    with pytest.raises(ConfigError, match=field):
        SimConfig(**kwargs)


def test_the_goal_is_reached_standing_on_it_not_diving_past_its_line(robot) -> None:
    """A trunk past the goal line counts only with a foot on the goal platform."""
    from afmpc.episode import goal_stop
    from afmpc.terrain import generate_course

    course = generate_course(5, 3)
    sim = Simulator(course, robot)
    stop = goal_stop(course, margin_m=0.3)
    goal = course.goal
    q = sim.standing_pose()
    assert stop(sim) is None  # on the start platform
    q_goal = q.copy()
    q_goal[0] += goal.x_min + 0.35 - course.start_foot_x  # feet 0.35 m onto the goal
    q_goal[2] += goal.top - course.start.top
    sim.reset(q_goal)
    sim.step(np.zeros(10))
    assert stop(sim) == "reached the goal"
    q_air = q_goal.copy()
    q_air[2] += 0.1  # the same place with the feet in the air
    sim.reset(q_air)
    assert stop(sim) is None


def test_trunk_angles_follow_the_rotation_they_are_kept_with(robot, terrain: Terrain) -> None:
    """The state read and the fall check share the trunk's roll-pitch-yaw of one rotation: a new
    rotation (a step, or the pose set by hand) gives new angles, as rpy_from_matrix computes them."""
    import mujoco

    from afmpc.model import rpy_from_matrix

    sim = Simulator(terrain, robot)
    for k in range(3):
        if k == 1:
            sim.step(np.zeros(10))
        if k == 2:  # tilted by hand, no step
            q = sim.standing_pose()
            q[3:7] = pin.Quaternion(pin.rpy.rpyToMatrix(0.1, -0.2, 0.3)).coeffs()
            sim.reset(q)
        R = sim.data.xmat[mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_BODY, "trunk")].reshape(3, 3)
        assert sim.state().x[0:3].tobytes() == rpy_from_matrix(R).tobytes()
    assert sim.state().x[0:3] == pytest.approx([0.1, -0.2, 0.3], abs=1e-12)
