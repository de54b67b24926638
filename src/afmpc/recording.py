"""Rerun recordings of a logged run: the robot, the stones, CoM, footholds, forces and the plots.

:func:`write_recording` turns the 1 kHz log of a walk (``log.npz``, see
:func:`afmpc.episode.simulate`) into a Rerun ``.rrd`` file, replaying the logged ``qpos`` through
MuJoCo's kinematics; nothing is simulated again. One timeline, ``sim_time`` [s], carries

- ``world/robot/<body>``: each robot body's pose (``Transform3D``) at ``fps`` frames per second,
  its geoms (boxes, capsules, cylinders, spheres) drawn once in the body's frame under
  ``world/robot/<body>/geom_<g>``;
- ``world/stones/<geom>``: the stones (their convex meshes; a box geom would be drawn as a box), static;
- ``world/com``: the trunk CoM, and ``world/com/reference``: the CoM the controller tracks (the plan
  in the optimized mode) at ``fps``; ``world/com/path`` and ``world/com/reference_path`` as lines;
- ``world/footholds/actual`` (every touchdown) and ``world/footholds/planned`` (the plan's, when a
  plan is given), static;
- ``world/forces/left``, ``world/forces/right``: the applied contact force of each foot as an arrow
  from the foot (``FORCE_SCALE_M_PER_N``), zero in swing, at ``fps``;
- ``plots/...``: the time series of the walk's figures at 1 kHz: forward velocity and its command,
  CoM height and its reference, trunk pitch, the MPC sampling time dt, the MPC solve times (at each
  solve) and the WBC's.

The file also holds a blueprint: the viewer opens on the 3D scene beside one panel per plot.

:func:`recording_contents` reads a file back with Rerun's own reader (``rerun.chunk.RrdReader``) and
counts the samples of every entity.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping
from pathlib import Path

import mujoco
import numpy as np

from afmpc.errors import AfmpcError, ConfigError
from afmpc.scene import FLOOR_GEOM, TRUNK_BODY, build_scene
from afmpc.terrain import Terrain
from afmpc.viz import frame_ticks, pose_robot

#: The recording's timeline: simulated time.
TIMELINE = "sim_time"
#: Length of a contact force arrow per newton [m/N]: the robot's weight (108 N) is 0.27 m.
FORCE_SCALE_M_PER_N = 0.0025
#: Log channels a recording needs.
REQUIRED_CHANNELS = ("t", "qpos", "x", "foot", "contact", "u", "stone", "step_index")

_FOOT_ENTITIES = ("left", "right")
_FOOT_RGB = ((40, 160, 60), (200, 40, 40))


class RecordingError(AfmpcError):
    """A Rerun recording that cannot be written or read."""


def _rgba(model: mujoco.MjModel, g: int) -> np.ndarray:
    mat = model.geom_matid[g]
    rgba = model.mat_rgba[mat] if mat >= 0 else model.geom_rgba[g]
    return np.round(255.0 * np.clip(rgba, 0.0, 1.0)).astype(np.uint8)


def _xyzw(quat_wxyz: np.ndarray) -> list[float]:
    w, x, y, z = (float(v) for v in quat_wxyz)
    return [x, y, z, w]


def geom_archetype(model: mujoco.MjModel, g: int, pos: np.ndarray, quat_wxyz: np.ndarray):
    """Rerun archetype drawing geom ``g`` at ``pos``, ``quat_wxyz`` in its parent's frame, or None
    for a plane. Boxes, capsules, cylinders, spheres and ellipsoids map to Rerun's primitives (all
    along z, like MuJoCo's), meshes to a triangle mesh."""
    import rerun as rr

    kind = mujoco.mjtGeom(model.geom_type[g])
    size = model.geom_size[g]
    color = _rgba(model, g)
    q = rr.Quaternion(xyzw=_xyzw(quat_wxyz))
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        return rr.Boxes3D(half_sizes=[size], centers=[pos], quaternions=[q], colors=[color],
                          fill_mode="solid")
    if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        # Rerun's capsule starts at its translation and runs along +z; MuJoCo's is centred
        axis = np.zeros(3)
        mujoco.mju_rotVecQuat(axis, np.array([0.0, 0.0, size[1]]), np.asarray(quat_wxyz, dtype=float))
        return rr.Capsules3D(lengths=[2.0 * size[1]], radii=[size[0]], translations=[pos - axis],
                             quaternions=[q], colors=[color])
    if kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return rr.Cylinders3D(lengths=[2.0 * size[1]], radii=[size[0]], centers=[pos], quaternions=[q],
                              colors=[color], fill_mode="solid")
    if kind in (mujoco.mjtGeom.mjGEOM_SPHERE, mujoco.mjtGeom.mjGEOM_ELLIPSOID):
        half = size if kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID else np.full(3, size[0])
        return rr.Ellipsoids3D(half_sizes=[half], centers=[pos], quaternions=[q], colors=[color],
                               fill_mode="solid")
    if kind == mujoco.mjtGeom.mjGEOM_MESH:
        mesh = model.geom_dataid[g]
        v0, nv = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
        f0, nf = model.mesh_faceadr[mesh], model.mesh_facenum[mesh]
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, np.asarray(quat_wxyz, dtype=float))
        verts = model.mesh_vert[v0:v0 + nv] @ rot.reshape(3, 3).T + pos
        return rr.Mesh3D(vertex_positions=verts, triangle_indices=model.mesh_face[f0:f0 + nf],
                         albedo_factor=color)
    return None


def _check_log(log: Mapping[str, np.ndarray]) -> int:
    missing = [k for k in REQUIRED_CHANNELS if k not in log]
    if missing:
        raise ConfigError(f"the log has no {', '.join(missing)} channel (is it a walk's log.npz?)")
    n = len(log["t"])
    if n == 0:
        raise ConfigError("the log is empty")
    return n


def write_recording(
    log: Mapping[str, np.ndarray],
    terrain: Terrain,
    path: str | Path,
    plan=None,
    fps: float = 100.0,
    application_id: str = "afmpc",
) -> Path:
    """Write the run in ``log`` on ``terrain`` to the Rerun file ``path`` (see the module docstring).

    Args:
        log: a walk's log (``log.npz``): t, qpos, x, foot, contact, u; p_ref, v_ref, step_dt,
            mpc_ms, wbc_ms when present.
        terrain: the course it ran on (:func:`afmpc.episode.flat_terrain` for flat ground).
        path: the ``.rrd`` file to write.
        plan: the :class:`afmpc.plan.Plan` the run tracked (its footholds), or None.
        fps: frame rate of the 3D scene [1/s] (the plots keep every tick).
    """
    import rerun as rr

    n = _check_log(log)
    if not 0.0 < fps <= 1000.0:
        raise ConfigError(f"fps must be in (0, 1000], got {fps}")
    t = np.asarray(log["t"], dtype=float)
    ticks = frame_ticks(t, fps)
    model = build_scene(terrain)
    data = mujoco.MjData(model)
    rec = rr.RecordingStream(application_id)
    path = Path(path)
    try:
        rec.save(path)
    except Exception as exc:  # rerun raises its own errors for a path it cannot open
        raise RecordingError(f"cannot write recording {str(path)!r} ({exc})") from exc
    try:
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        mujoco.mj_kinematics(model, data)
        _log_stones(rec, model, data)
        _log_robot(rec, model, data, np.asarray(log["qpos"]), t, ticks)
        _log_points(rec, log, t, ticks, plan)
        _log_forces(rec, log, t, ticks)
        _log_plots(rec, log, t, n)
        rec.send_blueprint(_blueprint())
        rec.flush()
    finally:
        rec.disconnect()
    return path


def _time(t: np.ndarray):
    import rerun as rr

    return [rr.TimeColumn(TIMELINE, duration=t)]


def _log_stones(rec, model: mujoco.MjModel, data: mujoco.MjData) -> None:
    for g in range(model.ngeom):
        if model.geom_bodyid[g] != 0 or model.geom(g).name == FLOOR_GEOM:
            continue
        shape = geom_archetype(model, g, data.geom_xpos[g].copy(), _mat_quat(data.geom_xmat[g]))
        if shape is not None:
            rec.log(f"world/stones/{model.geom(g).name or f'geom_{g}'}", shape, static=True)


def _mat_quat(xmat: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.asarray(xmat, dtype=float))
    return q


def robot_bodies(model: mujoco.MjModel) -> list[int]:
    """The robot's bodies: the trunk and every body below it."""
    trunk = model.body(TRUNK_BODY).id
    return [b for b in range(1, model.nbody) if model.body_rootid[b] == model.body_rootid[trunk]]


def _log_robot(rec, model, data, qpos: np.ndarray, t: np.ndarray, ticks: np.ndarray) -> None:
    import rerun as rr

    bodies = robot_bodies(model)
    pos = np.zeros((len(ticks), len(bodies), 3))
    quat = np.zeros((len(ticks), len(bodies), 4))
    for k, i in enumerate(ticks):
        pose_robot(model, data, qpos[i], full=False)
        pos[k] = data.xpos[bodies]
        quat[k] = data.xquat[bodies][:, [1, 2, 3, 0]]  # wxyz -> xyzw
    for j, b in enumerate(bodies):
        entity = f"world/robot/{model.body(b).name}"
        rec.send_columns(entity, indexes=_time(t[ticks]),
                         columns=rr.Transform3D.columns(translation=pos[:, j], quaternion=quat[:, j]))
        for g in np.flatnonzero(model.geom_bodyid == b):
            shape = geom_archetype(model, int(g), model.geom_pos[g], model.geom_quat[g])
            if shape is not None:
                rec.log(f"{entity}/geom_{g}", shape, static=True)


def _log_points(rec, log, t: np.ndarray, ticks: np.ndarray, plan) -> None:
    import rerun as rr

    from afmpc.metrics import touchdowns

    com = np.asarray(log["x"])[:, 3:6]
    rec.send_columns("world/com", indexes=_time(t[ticks]), columns=rr.Points3D.columns(positions=com[ticks]))
    rec.log("world/com", rr.Points3D.from_fields(radii=0.02, colors=(30, 90, 200)), static=True)
    rec.log("world/com/path", rr.LineStrips3D([com], colors=(30, 90, 200), radii=0.003), static=True)
    if "p_ref" in log:
        ref = np.asarray(log["p_ref"])
        rec.send_columns("world/com/reference", indexes=_time(t[ticks]),
                         columns=rr.Points3D.columns(positions=ref[ticks]))
        rec.log("world/com/reference", rr.Points3D.from_fields(radii=0.015, colors=(240, 150, 20)),
                static=True)
        rec.log("world/com/reference_path", rr.LineStrips3D([ref], colors=(240, 150, 20), radii=0.002),
                static=True)
    tds = touchdowns(dict(log))
    if tds:
        feet = ["LR".index(td.foot) for td in tds]
        rec.log("world/footholds/actual", rr.Points3D(
            [(td.x, td.y, td.z) for td in tds], radii=0.012, colors=[_FOOT_RGB[f] for f in feet],
            labels=[f"{_FOOT_ENTITIES[f]} {td.t:.2f} s" for f, td in zip(feet, tds, strict=True)]),
            static=True)
    if plan is not None:
        rec.log("world/footholds/planned", rr.Points3D(np.asarray(plan.footholds()), radii=0.016,
                                                       colors=(20, 20, 20)), static=True)


def _log_forces(rec, log, t: np.ndarray, ticks: np.ndarray) -> None:
    import rerun as rr

    u = np.asarray(log["u"])
    feet = np.asarray(log["foot"])
    for n, name in enumerate(_FOOT_ENTITIES):
        force = u[ticks, 3 * n:3 * n + 3] * FORCE_SCALE_M_PER_N
        rec.send_columns(f"world/forces/{name}", indexes=_time(t[ticks]),
                         columns=rr.Arrows3D.columns(origins=feet[ticks, n], vectors=force))
        rec.log(f"world/forces/{name}", rr.Arrows3D.from_fields(colors=_FOOT_RGB[n]), static=True)


#: The plots' time series: entity, log channel, column (None: the channel is one value per tick),
#: scale, and whether only ticks with a value > 0 count (the MPC solves once per dt, not per tick).
PLOT_SERIES = (
    ("plots/velocity/forward", "x", 9, 1.0, False),
    ("plots/velocity/command", "v_ref", 0, 1.0, False),
    ("plots/height/com", "x", 5, 1.0, False),
    ("plots/height/reference", "p_ref", 2, 1.0, False),
    ("plots/pitch_deg", "x", 1, float(np.degrees(1.0)), False),
    ("plots/mpc_dt_s", "step_dt", None, 1.0, False),
    ("plots/solve_ms/mpc", "mpc_ms", None, 1.0, True),
    ("plots/solve_ms/wbc", "wbc_ms", None, 1.0, False),
)


def _log_plots(rec, log, t: np.ndarray, n: int) -> None:
    import rerun as rr

    for entity, channel, column, scale, solves_only in PLOT_SERIES:
        if channel not in log:
            continue
        values = np.asarray(log[channel], dtype=float)
        values = scale * (values if column is None else values[:, column])
        keep = values > 0.0 if solves_only else np.ones(n, dtype=bool)
        rec.send_columns(entity, indexes=_time(t[keep]), columns=rr.Scalars.columns(scalars=values[keep]))
        rec.log(entity, rr.SeriesLines(names=entity.removeprefix("plots/")), static=True)


#: The plot panels of the recording's default layout: (title, entity path under plots/).
PLOT_PANELS = (
    ("forward velocity [m/s]", "velocity"),
    ("CoM height [m]", "height"),
    ("trunk pitch [deg]", "pitch_deg"),
    ("MPC sampling time dt [s]", "mpc_dt_s"),
    ("solve times [ms]", "solve_ms"),
)


def _blueprint():
    """The viewer's default layout: the 3D scene on the left, one time-series panel per plot."""
    import rerun.blueprint as rrb

    plots = [rrb.TimeSeriesView(origin=f"plots/{path}", name=title) for title, path in PLOT_PANELS]
    return rrb.Blueprint(
        rrb.Horizontal(rrb.Spatial3DView(origin="world", name="robot and stones"), rrb.Vertical(*plots),
                       column_shares=[3, 2]),
        collapse_panels=True,
    )


def recording_contents(path: str | Path) -> dict[str, dict[str, int]]:
    """Per entity of the recording in ``path`` (read back with Rerun's reader): how many samples
    it has on the timeline (``"temporal"``) and how many static rows (``"static"``)."""
    from rerun.chunk import RrdReader

    try:
        chunks = list(RrdReader(Path(path)).stream().to_chunks())
    except (OSError, ValueError) as exc:
        raise RecordingError(f"cannot read recording {str(path)!r} ({exc})") from exc
    temporal: Counter[str] = Counter()
    static: Counter[str] = Counter()
    for chunk in chunks:
        if chunk.entity_path.startswith("/__"):
            continue  # the recording's own properties
        (static if chunk.is_static else temporal)[chunk.entity_path.lstrip("/")] += chunk.num_rows
    return {e: {"temporal": temporal[e], "static": static[e]} for e in sorted(set(temporal) | set(static))}
