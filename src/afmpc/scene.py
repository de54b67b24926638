"""The MuJoCo world: the robot MJCF plus the stones of a :class:`~afmpc.terrain.Terrain`.

Every stone becomes one static geom ``stone_<i>`` (i = index in ``terrain.stones``) whose top
surface is exactly :meth:`Stone.height_at <afmpc.terrain.Stone.height_at>`:

- flat: a convex mesh, the box-shaped prism whose top face is at ``top``. Not a box geom: MuJoCo's
  capsule-box collider loses a capsule whose axis has entered the box: the robot's foot capsule
  landing level at 2.5 m/s or more (a 1.5 m/s swing met its stone at 3.4 m/s) sank 4 to
  60 cm into a flat stone, through a 4 cm one, where the convex-mesh collider (``multiccd`` on)
  stops it within 16 mm and leaves it at the box's resting depth (``tests/test_scene.py``); at
  1.5 m/s the two agree;
- tilted: a convex mesh, the prism over the footprint whose top is the tilted plane. Not a rotated
  box: a box's sides lean with its tilt and would reach out under the gaps (0.2 m at 0.4 rad over
  the stone's depth), where the terrain model says there is no stone;
- rounded: a convex mesh, the prism over the footprint whose top is the cylinder arc, sampled
  finely enough that its chords stay within ``SceneParams.arc_sag_m`` of the arc.

Stones reach ``SceneParams.stone_depth_m`` below their lowest top point; a floor plane lies at
``SceneParams.floor_z_m`` so that missing a stone means a fall. Collision filter: the robot's geoms
have contype=1 conaffinity=0, the stones and the floor contype=0 conaffinity=1, so the robot touches
the world but neither itself nor does the world touch itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import mujoco
import numpy as np

from afmpc.errors import ConfigError
from afmpc.terrain import Stone, Terrain

ROBOT_XML = Path(str(resources.files("afmpc") / "assets" / "biped.xml"))
"""The robot MJCF shipped with the package."""

TRUNK_BODY = "trunk"
FLOOR_GEOM = "floor"
TRACK_CAMERA = "track"
SIDE_CAMERA = "side"

# The world's collision filter (see the module docstring); the robot's side is set in biped.xml.
WORLD_CONTYPE = 0
WORLD_CONAFFINITY = 1


def stone_geom_name(index: int) -> str:
    """Name of the geom of stone ``index``."""
    return f"stone_{index}"


@dataclass(frozen=True)
class SceneParams:
    """Look and physical constants of the world around the robot."""

    floor_z_m: float = -1.0
    """Height of the floor plane: far below the stones, so a missed stone is a fall."""
    stone_depth_m: float = 0.5
    """How far each stone reaches below its top."""
    friction: tuple[float, float, float] = (1.0, 0.005, 0.0001)
    """Sliding, torsional, rolling friction of stones and floor (MuJoCo's defaults but sliding)."""
    arc_sag_m: float = 1e-5
    """Largest distance, along the arc's normal, between a rounded stone's arc and its mesh chords.

    Measured vertically the gap is ``arc_sag_m / n_z``, with ``n_z`` the normal's z component."""
    stone_rgba: tuple[float, float, float, float] = (0.72, 0.52, 0.32, 1.0)
    """Colour of stepping stones."""
    platform_rgba: tuple[float, float, float, float] = (0.55, 0.57, 0.6, 1.0)
    """Colour of the start and goal platforms."""
    floor_rgb: tuple[tuple[float, float, float], tuple[float, float, float]] = (
        (0.16, 0.2, 0.26),
        (0.1, 0.13, 0.17),
    )
    """The two checker colours of the floor."""
    floor_checker_m: float = 0.5
    """Side of one floor checker square."""
    track_distance_m: float = 1.6
    """Distance of the tracking camera from the trunk, on the robot's right (-y) side."""
    track_height_m: float = 0.1
    """Height of the tracking camera above the trunk."""
    side_margin_m: float = 0.4
    """The fixed side camera frames [start feet - margin, goal rear edge + margin] along x."""
    offscreen_size_px: tuple[int, int] = (1280, 720)
    """Offscreen framebuffer (width, height), large enough for video frames."""


def _quat(rotation: np.ndarray) -> np.ndarray:
    """MuJoCo (w, x, y, z) quaternion of a rotation matrix."""
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rotation, dtype=float).ravel())
    return quat


def _look_rotation(forward: np.ndarray) -> np.ndarray:
    """Camera frame looking along ``forward`` with the image x axis along world +x.

    A MuJoCo camera looks along its -z axis with y up in the image.
    """
    z_axis = -forward / np.linalg.norm(forward)
    x_axis = np.array([1.0, 0.0, 0.0])
    x_axis = x_axis - z_axis * (x_axis @ z_axis)
    x_axis /= np.linalg.norm(x_axis)
    y_axis = np.cross(z_axis, x_axis)
    return np.column_stack([x_axis, y_axis, z_axis])


def arc_segments(stone: Stone, arc_sag_m: float) -> int:
    """Chords along a rounded stone's arc so that none sags more than ``arc_sag_m`` below it.

    Always odd: the crest (where a foot most likely lands) is then inside a chord, not on the mesh
    edge between two triangles, where MuJoCo's ray test can slip through.
    """
    radius = stone.radius if stone.radius is not None else math.inf
    half_angle = math.asin(min(1.0, 0.5 * stone.size_x / radius))
    # A chord spanning angle a sags radius * (1 - cos(a/2)) below its arc.
    max_chord_angle = 2.0 * math.acos(max(-1.0, 1.0 - arc_sag_m / radius))
    n = max(1, math.ceil(2.0 * half_angle / max_chord_angle))
    return n if n % 2 == 1 else n + 1


def prism_vertices(stone: Stone, depth_m: float, arc_sag_m: float) -> np.ndarray:
    """(n, 3) vertices of a stone's prism relative to its top centre (x, y, top).

    Every top vertex lies on the true surface (:meth:`Stone.height_at`): the four corners of a
    flat or tilted top, or the arc sampled at equal angles for a rounded one. The four bottom
    corners are ``depth_m`` below the lowest top vertex.
    """
    half_x, half_y = 0.5 * stone.size_x, 0.5 * stone.size_y
    if stone.shape == "rounded":
        radius = stone.radius if stone.radius is not None else math.inf
        half_angle = math.asin(min(1.0, half_x / radius))
        angles = np.linspace(-half_angle, half_angle, arc_segments(stone, arc_sag_m) + 1)
        # sin(asin(h)) can differ from h in the last bit: pin the ends to the footprint edges
        xs = np.clip(radius * np.sin(angles), -half_x, half_x)
    else:
        xs = np.array([-half_x, half_x])
    top = np.array([
        (dx, dy, stone.height_at(stone.x + dx, stone.y + dy) - stone.top)
        for dx in xs for dy in (-half_y, half_y)
    ])
    bottom_z = top[:, 2].min() - depth_m
    bottom = np.array([(dx, dy, bottom_z) for dx in (-half_x, half_x) for dy in (-half_y, half_y)])
    return np.vstack([top, bottom])


def _add_assets(spec: mujoco.MjSpec, params: SceneParams) -> None:
    spec.add_texture(
        name="grid",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        rgb1=list(params.floor_rgb[0]),
        rgb2=list(params.floor_rgb[1]),
        mark=mujoco.mjtMark.mjMARK_EDGE,
        markrgb=[0.3, 0.35, 0.42],
        width=512,
        height=512,
    )
    grid = spec.add_material(name="grid", texuniform=True, reflectance=0.1)
    # texrepeat counts checker *pairs* per metre with texuniform
    grid.texrepeat = [0.5 / params.floor_checker_m] * 2
    grid.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "grid"
    spec.add_material(name="stone", rgba=list(params.stone_rgba))
    spec.add_material(name="platform", rgba=list(params.platform_rgba))
    spec.add_texture(
        name="sky",
        type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        rgb1=[0.55, 0.65, 0.8],
        rgb2=[0.1, 0.12, 0.16],
        width=256,
        height=256,
    )


def _add_stone(spec: mujoco.MjSpec, index: int, stone: Stone, material: str,
               params: SceneParams) -> None:
    top_centre = np.array([stone.x, stone.y, stone.top])
    geom = spec.worldbody.add_geom(
        name=stone_geom_name(index),
        contype=WORLD_CONTYPE,
        conaffinity=WORLD_CONAFFINITY,
        friction=list(params.friction),
        material=material,
    )
    mesh = spec.add_mesh(name=f"{stone_geom_name(index)}_mesh")
    # No faces given: MuJoCo meshes the vertices' convex hull, which is the (convex) prism itself.
    mesh.uservert = prism_vertices(stone, params.stone_depth_m, params.arc_sag_m).ravel()
    geom.type = mujoco.mjtGeom.mjGEOM_MESH
    geom.meshname = mesh.name
    geom.pos = top_centre


def _add_cameras(spec: mujoco.MjSpec, terrain: Terrain, trunk: mujoco.MjsBody,
                 params: SceneParams) -> None:
    # trackcom keeps the camera's world offset from the robot's CoM and its world orientation:
    # a steady side view in the x-z plane however the trunk rocks.
    track_offset = np.array([0.0, -params.track_distance_m, params.track_height_m])
    trunk.add_camera(
        name=TRACK_CAMERA,
        mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM,
        pos=track_offset,
        quat=_quat(_look_rotation(-track_offset)),
    )
    x_lo = terrain.start_foot_x - params.side_margin_m
    x_hi = terrain.goal.x_min + params.side_margin_m
    fovy_rad = math.radians(spec.visual.global_.fovy)
    aspect = params.offscreen_size_px[0] / params.offscreen_size_px[1]
    # Distance at which the horizontal field of view spans [x_lo, x_hi].
    half_fovx = math.atan(math.tan(0.5 * fovy_rad) * aspect)
    distance = 0.5 * (x_hi - x_lo) / math.tan(half_fovx)
    look_at = np.array([0.5 * (x_lo + x_hi), 0.0, terrain.start.top + params.track_height_m])
    side_pos = look_at + np.array([0.0, -distance, params.track_height_m])
    spec.worldbody.add_camera(
        name=SIDE_CAMERA,
        mode=mujoco.mjtCamLight.mjCAMLIGHT_FIXED,
        pos=side_pos,
        quat=_quat(_look_rotation(look_at - side_pos)),
    )


def build_spec(terrain: Terrain, robot_xml: str | Path = ROBOT_XML,
               params: SceneParams = SceneParams()) -> mujoco.MjSpec:
    """The robot MJCF plus floor, stones, light and cameras, as an editable MjSpec.

    The robot's root is moved by (``terrain.start_foot_x``, 0, ``terrain.start.top``), so the pose
    its MJCF defines over the origin stands over the start foothold instead (a no-op for generated
    courses, whose feet start at x = 0 on a platform at z = 0).
    """
    spec = mujoco.MjSpec.from_file(str(robot_xml))
    trunk = spec.body(TRUNK_BODY)
    if trunk is None:
        raise ConfigError(f"robot_xml: MJCF {str(robot_xml)!r} has no body {TRUNK_BODY!r}")
    trunk.pos = np.asarray(trunk.pos) + np.array([terrain.start_foot_x, 0.0, terrain.start.top])

    spec.visual.global_.offwidth, spec.visual.global_.offheight = params.offscreen_size_px
    _add_assets(spec, params)
    world = spec.worldbody
    world.add_light(
        name="sun",
        type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
        pos=[0.0, 0.0, 4.0],
        dir=[0.3, 0.4, -1.0],
        diffuse=[0.7, 0.7, 0.7],
        castshadow=True,
    )
    world.add_geom(
        name=FLOOR_GEOM,
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[0.0, 0.0, 0.05],  # zero half-sizes: an infinite plane
        pos=[0.0, 0.0, params.floor_z_m],
        material="grid",
        contype=WORLD_CONTYPE,
        conaffinity=WORLD_CONAFFINITY,
        friction=list(params.friction),
    )
    last = len(terrain.stones) - 1
    for i, stone in enumerate(terrain.stones):
        material = "platform" if i in (0, last) else "stone"
        _add_stone(spec, i, stone, material, params)
    _add_cameras(spec, terrain, trunk, params)
    return spec


def build_scene(terrain: Terrain, robot_xml: str | Path = ROBOT_XML,
                params: SceneParams = SceneParams()) -> mujoco.MjModel:
    """Compiled MuJoCo model of the robot on ``terrain`` (see :func:`build_spec`)."""
    return build_spec(terrain, robot_xml, params).compile()
