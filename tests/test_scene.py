"""The MuJoCo scene: stone geoms match the terrain model, the robot collides with them."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from afmpc.scene import (
    FLOOR_GEOM,
    ROBOT_XML,
    SIDE_CAMERA,
    TRACK_CAMERA,
    SceneParams,
    arc_segments,
    build_scene,
    build_spec,
    stone_geom_name,
)
from afmpc.terrain import Stone, Terrain, generate_course

PARAMS = SceneParams()
FLOAT32_TOL_M = 1e-6  # mesh vertices are stored in float32: ~1e-8 m at these sizes


def _height_tol(stone: Stone, x: float, y: float) -> float:
    """How far a ray's hit may lie from Stone.height_at: exact for boxes and planar meshes; an arc's
    chords stay within arc_sag_m of it along the normal, i.e. arc_sag_m / n_z vertically."""
    if stone.shape != "rounded":
        return FLOAT32_TOL_M
    tol = PARAMS.arc_sag_m / stone.normal_at(x, y)[2] + FLOAT32_TOL_M
    assert tol < 1e-3  # the brief's bound for meshes, met with room on every point tested
    return tol


def _course() -> Terrain:
    """One stone of each shape, the tilted one pitched and rolled, all well off z = 0."""
    return Terrain((
        Stone(x=0.6, top=0.0, size_x=1.6, size_y=1.0, shape="flat"),
        Stone(x=1.55, top=0.04, size_x=0.1, size_y=0.6, shape="flat", y=0.02),
        Stone(x=1.8, top=-0.03, size_x=0.08, size_y=0.6, shape="tilted", pitch=0.15, roll=-0.12),
        Stone(x=2.05, top=0.045, size_x=0.1, size_y=0.6, shape="rounded", radius=0.06),
        Stone(x=2.3, top=-0.02, size_x=0.06, size_y=0.6, shape="tilted", pitch=-0.4, roll=0.3),
        Stone(x=2.55, top=0.01, size_x=0.04, size_y=0.6, shape="rounded", radius=0.2),
        Stone(x=3.3, top=0.0, size_x=1.2, size_y=1.0, shape="flat"),
    ))


@pytest.fixture(scope="module")
def course() -> Terrain:
    return _course()


@pytest.fixture(scope="module")
def model(course: Terrain) -> mujoco.MjModel:
    return build_scene(course, ROBOT_XML)


def _data_without_robot(model: mujoco.MjModel) -> mujoco.MjData:
    """Data with the robot parked far to the side, so rays see only the world."""
    data = mujoco.MjData(model)
    data.qpos[:3] = [0.0, 5.0, 0.0]
    mujoco.mj_forward(model, data)
    return data


def _ray_down(model: mujoco.MjModel, data: mujoco.MjData, x: float, y: float,
              ) -> tuple[float, int, np.ndarray]:
    """(hit height, geom id, surface normal) of a ray cast straight down from z = 1 at (x, y)."""
    geom_id = np.zeros(1, np.int32)
    normal = np.zeros(3)
    start_z = 1.0
    distance = mujoco.mj_ray(model, data, np.array([x, y, start_z]), np.array([0.0, 0.0, -1.0]),
                             None, 1, -1, geom_id, normal)
    assert distance >= 0.0, f"ray at ({x}, {y}) hit nothing"
    return start_z - distance, int(geom_id[0]), normal


def _points_over(stone: Stone) -> list[tuple[float, float]]:
    fractions = (-0.45, -0.21, 0.0, 0.13, 0.44)
    return [(stone.x + fx * stone.size_x, stone.y + fy * stone.size_y)
            for fx in fractions for fy in (-0.4, 0.07, 0.3)]


def test_stone_geoms_are_named_static_and_typed(model: mujoco.MjModel, course: Terrain) -> None:
    expected = {"flat": mujoco.mjtGeom.mjGEOM_MESH, "tilted": mujoco.mjtGeom.mjGEOM_MESH,
                "rounded": mujoco.mjtGeom.mjGEOM_MESH}
    for i, stone in enumerate(course.stones):
        gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, stone_geom_name(i))
        assert gid >= 0, f"no geom stone_{i}"
        assert model.geom_bodyid[gid] == 0  # in the worldbody: static
        assert model.geom_type[gid] == expected[stone.shape]
        assert (model.geom_contype[gid], model.geom_conaffinity[gid]) == (0, 1)
        assert model.geom_friction[gid][0] == 1.0
    past_last = stone_geom_name(len(course.stones))
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, past_last) < 0
    floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, FLOOR_GEOM)
    assert model.geom_type[floor] == mujoco.mjtGeom.mjGEOM_PLANE
    assert (model.geom_contype[floor], model.geom_conaffinity[floor]) == (0, 1)
    # the robot's own geoms: contype 1, conaffinity 0 (touch the world, never each other)
    robot = [g for g in range(model.ngeom) if model.geom_bodyid[g] != 0 and model.geom_contype[g]]
    assert robot and all(model.geom_conaffinity[g] == 0 for g in robot)


@pytest.mark.parametrize("shape", ["flat", "tilted", "rounded"])
def test_ray_down_hits_the_stone_top_at_height_at(model: mujoco.MjModel, course: Terrain,
                                                  shape: str) -> None:
    data = _data_without_robot(model)
    normal_tol = 0.02 if shape == "rounded" else 1e-6  # a mesh facet's normal vs the arc's
    checked = 0
    for i, stone in enumerate(course.stones):
        if stone.shape != shape:
            continue
        for x, y in _points_over(stone):
            assert stone.contains(x, y)
            z, gid, normal = _ray_down(model, data, x, y)
            assert gid == mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, stone_geom_name(i))
            assert z == pytest.approx(stone.height_at(x, y), abs=_height_tol(stone, x, y))
            np.testing.assert_allclose(normal, stone.normal_at(x, y), atol=normal_tol)
            checked += 1
    assert checked >= 15


def test_ray_matches_terrain_height_on_a_generated_course() -> None:
    terrain = generate_course(seed=3, n_stones=7)
    model = build_scene(terrain)
    data = _data_without_robot(model)
    for stone in terrain.stones:
        for x, y in _points_over(stone)[::2]:
            z, _, _ = _ray_down(model, data, x, y)
            expected = terrain.height_at(x, y)
            assert expected is not None
            assert z == pytest.approx(expected, abs=_height_tol(stone, x, y))


def test_gaps_fall_to_the_floor(model: mujoco.MjModel, course: Terrain) -> None:
    data = _data_without_robot(model)
    floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, FLOOR_GEOM)
    for prev, cur in zip(course.stones, course.stones[1:], strict=False):
        # Just past each edge: stone sides are vertical, so nothing is there but the floor.
        for x in (prev.x_max + 1e-4, 0.5 * (prev.x_max + cur.x_min), cur.x_min - 1e-4):
            assert course.stone_under(x, 0.0) is None
            z, gid, _ = _ray_down(model, data, x, 0.0)
            assert gid == floor, (x, gid)
            assert z == pytest.approx(-1.0, abs=1e-12)


def test_rounded_mesh_is_fine_enough() -> None:
    stone = Stone(x=0.0, top=0.0, size_x=0.1, size_y=0.6, shape="rounded", radius=0.05)
    n = arc_segments(stone, PARAMS.arc_sag_m)
    chord_angle = math.pi / n  # radius = size_x/2 spans a half circle
    assert stone.radius * (1 - math.cos(chord_angle / 2)) <= PARAMS.arc_sag_m
    assert n % 2 == 1


@pytest.mark.parametrize("index", [1, 2, 3, 4, 5], ids=["flat", "tilted", "rounded",
                                                        "steep-tilted", "small-rounded"])
def test_dropped_robot_lands_on_the_stone(model: mujoco.MjModel, course: Terrain,
                                          index: int) -> None:
    stone = course.stones[index]
    data = mujoco.MjData(model)
    # The feet's capsules span x in [-0.0435, 0.0565] about the trunk; centre them on the stone.
    sole_drop_m = 0.677  # trunk CoM to sole with straight legs (robot.md offsets)
    data.qpos[:3] = [stone.x - 0.0065, 0.0, stone.top + sole_drop_m + 0.03]
    stone_gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, stone_geom_name(index))
    touched = False
    for _ in range(300):  # 0.15 s: the feet fall 3 cm in about 0.08 s
        mujoco.mj_step(model, data)
        for c in data.contact[: data.ncon]:
            bodies = (model.geom_bodyid[c.geom1], model.geom_bodyid[c.geom2])
            assert 0 in bodies, "robot parts must not collide with each other"
            assert bodies != (0, 0), "world geoms must not collide with each other"
            if stone_gid in (c.geom1, c.geom2):
                touched = True
    assert touched


def test_cameras_light_and_robot_start(course: Terrain) -> None:
    spec = build_spec(course)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    track = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, TRACK_CAMERA)
    side = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, SIDE_CAMERA)
    trunk = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "trunk")
    assert track >= 0 and side >= 0
    assert model.cam_bodyid[track] == trunk
    assert model.cam_mode[track] == mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM
    for cam in (track, side):
        view = -data.cam_xmat[cam].reshape(3, 3)[:, 2]  # cameras look along their -z
        assert view[1] > 0.95  # from the robot's right side, across the walking direction
        assert data.cam_xpos[cam][1] < -1.0
    assert model.nlight >= 1
    # the robot's MJCF pose stands over the start foothold
    assert data.xpos[trunk][0] == pytest.approx(course.start_foot_x)


def _dropped_foot(stone: Stone, as_box: bool, vz_mps: float) -> tuple[float, float]:
    """(deepest, final) penetration [m] of a foot capsule of the robot's (its geom's size, contact
    parameters and the model's options) dropped level at ``vz_mps`` onto a stone built by the
    scene (``as_box``: as the box geom the scene used before), pushed down with 100 N for 0.1 s."""
    course = Terrain((Stone(x=0.6, top=0.0, size_x=1.6, size_y=1.0, shape="flat"), stone,
                      Stone(x=3.3, top=0.0, size_x=1.2, size_y=1.0, shape="flat")))
    spec = build_spec(course, ROBOT_XML)
    robot = mujoco.MjModel.from_xml_path(str(ROBOT_XML))
    foot = robot.geom("L_foot")
    if as_box:
        g = spec.geom(stone_geom_name(1))
        g.type = mujoco.mjtGeom.mjGEOM_BOX
        g.meshname = ""
        g.size = [0.5 * stone.size_x, 0.5 * stone.size_y, 0.5 * PARAMS.stone_depth_m]
        g.pos = [stone.x, stone.y, stone.top - 0.5 * PARAMS.stone_depth_m]
    r = float(foot.size[0])
    body = spec.worldbody.add_body(name="dropped", pos=[stone.x - 0.02, stone.y, stone.top + r + 1e-4])
    body.add_freejoint()
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[r, 0, 0], fromto=[-0.04, 0, 0, 0.08, 0, 0],
                  mass=0.5, condim=int(foot.condim[0]), friction=list(foot.friction),
                  solref=list(foot.solref), solimp=list(foot.solimp), contype=1, conaffinity=0)
    m = spec.compile()
    d = mujoco.MjData(m)
    b = m.body("dropped").id
    dof = m.jnt_dofadr[m.body_jntadr[b]]
    d.qvel[dof] = 1.0  # moving forward, as a landing foot
    d.qvel[dof + 2] = vz_mps
    deepest = 0.0
    for _ in range(round(0.1 / m.opt.timestep)):
        d.xfrc_applied[b, 2] = -100.0
        mujoco.mj_step(m, d)
        deepest = max(deepest, stone.top + r - d.xpos[b][2])
    return deepest, stone.top + r - d.xpos[b][2]


@pytest.mark.parametrize("size_x", [0.04, 0.1])
def test_a_foot_landing_fast_stays_on_a_flat_stone(size_x: float) -> None:
    """A line foot meeting a flat stone at 3.5 m/s stops within 2.5 cm and rests at its 1 mm depth;
    the box geom the scene used before let it sink through (checked, so the test can fail)."""
    stone = Stone(x=1.5, top=0.03, size_x=size_x, size_y=0.6, shape="flat")
    deepest, final = _dropped_foot(stone, as_box=False, vz_mps=-3.5)
    assert deepest < 0.025 and final < 0.002, (deepest, final)
    slow_mesh, slow_box = _dropped_foot(stone, False, -1.5), _dropped_foot(stone, True, -1.5)
    assert abs(slow_mesh[0] - slow_box[0]) < 5e-4 and slow_box[1] < 0.002  # slow: the two agree
    assert _dropped_foot(stone, as_box=True, vz_mps=-3.5)[1] > 0.02  # the box loses the foot
