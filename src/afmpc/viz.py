"""Figures and images of a run: tracking plots (matplotlib, Agg), offscreen MuJoCo renders, MP4 video.

A *log* is a dict of numpy arrays, one row per 1 ms control tick; every channel is optional and the
plots draw what is there:

========================  ===========  ============================================================
channel                   shape        meaning
========================  ===========  ============================================================
``t``                     (T,)         time [s]
``x``                     (T, 12)      [roll, pitch, yaw, p_c, omega (world), pdot_c]: rad, m, rad/s, m/s
``qpos``                  (T, 17)      MuJoCo qpos of the robot
``q``, ``tau``            (T, 10)      joint angles [rad], joint torques [N·m]
``u``, ``u_mpc``          (T, 10)      applied / MPC contact wrench [F_L, F_R, M_L, M_R]: N, N·m
``contact``, ``stance``   (T, 2)       measured contact / scheduled stance of (left, right), 0 or 1
``foot``, ``foot_target`` (T, 2, 3)    foot positions [m]
``p_ref``, ``v_ref``      (T, 3)       body position [m] and velocity [m/s] reference
``z_ref``                 (T,)         CoM height command [m] (height tracking runs)
``mpc_solved``            (T,)         whether the MPC QP solved at that tick
``mpc_ms``, ``wbc_ms``    (T,)         solve times [ms]
``step_index``            (T,)         index of the current gait step
``step_dt``               (T,)         MPC sampling time of the current step [s]
========================  ===========  ============================================================

Every plot function writes a PNG, closes its figure and returns the path. Rendering is offscreen;
``MUJOCO_GL`` defaults to ``egl`` here, which works headless, but only if it is set before the
first ``import mujoco`` of the process, hence the order of the imports below.
"""

from __future__ import annotations

import os

# MUJOCO_GL is read once, by the first `import mujoco` of the process: set it before any import.
os.environ.setdefault("MUJOCO_GL", "egl")

import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import imageio.v2 as imageio
import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import mujoco
import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Polygon

from afmpc.errors import AfmpcError, ConfigError
from afmpc.gait import KNOTS_PER_STEP
from afmpc.scene import SceneParams, build_scene
from afmpc.terrain import Stone, Terrain

Log = Mapping[str, np.ndarray]

# Columns of the ``x`` channel (the paper's SRB state).
PITCH = 1
COM_X, COM_Z = 3, 5
VEL_X = 9

LOG_DT_S = 0.001
"""Tick of a log (the 1 kHz control rate): the time base of a log without a ``t`` channel."""

ROBOT_NQ = 17
"""MuJoCo qpos entries of the robot (free joint 7 + 10 joints); the stones add none."""

LEG_GEOM_GROUP = 3
"""Geom group of the legs' collision capsules, hidden by MuJoCo's default options."""

FOOT_NAMES = ("left", "right")
FOOT_COLORS = ("tab:green", "tab:red")
FOOT_MARKERS = ("^", "v")


@dataclass(frozen=True)
class FigureStyle:
    """Look of the paper-style figures."""

    dpi: int = 120
    panel_width_in: float = 9.0
    panel_height_in: float = 2.4
    velocity_size_in: tuple[float, float] = (9.0, 4.5)
    legend_font_pt: float = 8.0
    title_font_pt: float = 10.0
    actual_lw: float = 1.4
    command_lw: float = 1.1
    planned_lw: float = 2.4
    """Wider than the command, so a plan equal to it still shows around the dashed line."""
    stone_rgb: tuple[float, ...] = SceneParams().stone_rgba[:3]
    """Stepping stones: the rendered scene's colour, so plots and renders match."""
    platform_rgb: tuple[float, ...] = SceneParams().platform_rgba[:3]
    stone_edge: str = "0.3"
    stone_draw_depth_m: float = 0.12
    """How far below its lowest top point a stone is drawn in the side view."""
    stone_surface_samples: int = 25
    """Points along x at which a stone's top surface is sampled for drawing."""
    foothold_ms: float = 7.0


STYLE = FigureStyle()


@dataclass(frozen=True)
class OverlayStyle:
    """Text drawn into video frames."""

    font_px: int = 18
    margin_px: int = 8
    color: str = "white"
    background_rgba: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.45)


OVERLAY = OverlayStyle()
OVERLAY_DPI = 100
OVERLAY_CANVAS_IN = (16.0, 1.0)
"""Scratch canvas the overlay text is drawn on: wide enough for a line at video font sizes."""

FRAME_TIME_TOL_S = 1e-6
"""Frame times this close to a log tick count as on it (far below the 1 ms tick)."""

VIDEO_CODEC = "libx264"
VIDEO_QUALITY = 7
VIDEO_MACRO_BLOCK_PX = 2
"""libx264 with yuv420p needs even frame sizes; imageio would otherwise resize to multiples of 16."""


class VizFileError(AfmpcError):
    """A figure, image or video that cannot be written."""


# --- log access ------------------------------------------------------------------------------------


def log_time(log: Log) -> np.ndarray:
    """(T,) time of every tick [s]: the ``t`` channel, or ticks of LOG_DT_S from 0."""
    if "t" in log:
        return np.asarray(log["t"], dtype=float)
    n = next((len(v) for v in log.values()), 0)
    return np.arange(n) * LOG_DT_S


def touchdown_ticks(contact: np.ndarray) -> list[np.ndarray]:
    """First tick of every contact interval of each foot.

    Args:
        contact: (T, 2) contact flags (anything > 0.5 is contact).

    Returns:
        One index array per foot; a foot already down at tick 0 starts an interval there.
    """
    down = np.asarray(contact) > 0.5
    rising = down & ~np.vstack([np.zeros((1, down.shape[1]), dtype=bool), down[:-1]])
    return [np.flatnonzero(rising[:, n]) for n in range(down.shape[1])]


def step_starts(step_index: np.ndarray) -> np.ndarray:
    """Ticks at which a new gait step begins (the first tick, and every change of step index)."""
    step_index = np.asarray(step_index)
    if step_index.size == 0:
        return np.zeros(0, dtype=int)
    return np.flatnonzero(np.r_[True, step_index[1:] != step_index[:-1]])


def stone_profile(stone: Stone, samples: int, depth_m: float) -> np.ndarray:
    """(samples + 2, 2) closed x-z outline of a stone in side view, along its centre line y.

    The top follows :meth:`Stone.height_at` across the footprint; the bottom is ``depth_m`` below the
    lowest top point.
    """
    xs = np.linspace(stone.x_min, stone.x_max, samples)
    top = np.array([stone.height_at(x, stone.y) for x in xs])
    bottom = top.min() - depth_m
    return np.vstack([np.column_stack([xs, top]), [[stone.x_max, bottom], [stone.x_min, bottom]]])


# --- figure helpers --------------------------------------------------------------------------------


def _legend(ax: Axes, lines: Sequence) -> None:
    """Legend in one row above the axes' top right, clear of the data and of the left title."""
    if lines:
        ax.legend(lines, [ln.get_label() for ln in lines], loc="lower right", bbox_to_anchor=(1.0, 1.0),
                  ncol=len(lines), fontsize=STYLE.legend_font_pt, frameon=False, borderaxespad=0.2,
                  handlelength=1.6, columnspacing=1.0)


def _finish(ax: Axes, title: str, twin: Axes | None = None) -> None:
    """Grid, left-aligned title and a legend over both y axes."""
    ax.grid(True, alpha=0.35)
    ax.set_title(title, loc="left", fontsize=STYLE.title_font_pt)
    lines = ax.get_legend_handles_labels()[0]
    if twin is not None:
        lines = lines + twin.get_legend_handles_labels()[0]
    _legend(ax, lines)


def save_figure(fig: Figure, path: str | Path) -> Path:
    """Write a figure (closing it) and return its path; VizFileError when it cannot be written."""
    return _save(fig, path)


def _save(fig: Figure, path: str | Path) -> Path:
    path = Path(path)
    try:
        fig.savefig(path, dpi=STYLE.dpi)
    except OSError as exc:
        raise VizFileError(f"cannot write figure {str(path)!r} ({exc.strerror or exc})") from exc
    finally:
        plt.close(fig)
    return path


def _no_data(ax: Axes, what: str) -> None:
    ax.text(0.5, 0.5, f"no {what} in the log", transform=ax.transAxes, ha="center", va="center",
            color="0.4")


def _velocity_panel(ax: Axes, log: Log, planned: Mapping[str, np.ndarray] | None,
                    title: str = "CoM forward velocity") -> None:
    """Forward CoM velocity vs the command and the plan (the paper's Fig. 7)."""
    t = log_time(log)
    drawn = False
    if planned is not None and "t" in planned and "vx" in planned:
        ax.plot(planned["t"], planned["vx"], "-", color="tab:orange", lw=STYLE.planned_lw, alpha=0.8,
                label="planned")
        drawn = True
    if "v_ref" in log:
        ax.plot(t, log["v_ref"][:, 0], "--", color="k", lw=STYLE.command_lw, label="command")
        drawn = True
    if "x" in log:
        ax.plot(t, log["x"][:, VEL_X], "-", color="tab:blue", lw=STYLE.actual_lw, label="simulation")
        drawn = True
    if not drawn:
        _no_data(ax, "velocity")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("forward velocity [m/s]")
    _finish(ax, title)


def _height_pitch_panel(ax: Axes, log: Log, title: str = "CoM height and trunk pitch") -> None:
    """CoM height (left axis) and trunk pitch (right axis)."""
    t = log_time(log)
    ax.set_xlabel("time [s]")
    if "x" not in log:
        _no_data(ax, "state x")
        _finish(ax, title)
        return
    ax.plot(t, log["x"][:, COM_Z], "-", color="tab:blue", lw=STYLE.actual_lw, label="CoM height")
    if "p_ref" in log:
        ax.plot(t, log["p_ref"][:, 2], "--", color="k", lw=STYLE.command_lw, label="height command")
    ax.set_ylabel("CoM height [m]")
    twin = ax.twinx()
    twin.plot(t, np.degrees(log["x"][:, PITCH]), "-", color="tab:purple", lw=0.9, label="trunk pitch")
    twin.set_ylabel("pitch [deg]", color="tab:purple")
    twin.tick_params(axis="y", colors="tab:purple")
    _finish(ax, title, twin)


def draw_terrain(ax: Axes, terrain: Terrain) -> None:
    """Stones in side view (x-z): platforms grey-blue, stepping stones in the stone colour."""
    last = len(terrain.stones) - 1
    for i, stone in enumerate(terrain.stones):
        outline = stone_profile(stone, STYLE.stone_surface_samples, STYLE.stone_draw_depth_m)
        platform = i in (0, last)
        ax.add_patch(Polygon(outline, closed=True, lw=0.8, edgecolor=STYLE.stone_edge,
                             facecolor=STYLE.platform_rgb if platform else STYLE.stone_rgb, zorder=1))
    ax.autoscale_view()


def _footholds_panel(ax: Axes, log: Log, terrain: Terrain | None,
                     planned: Mapping[str, np.ndarray] | None,
                     title: str = "Footholds on the stones (side view)") -> None:
    """Stones, CoM path and the touchdown point of every step, in side view."""
    if terrain is not None:
        draw_terrain(ax, terrain)
    elif not any(key in log for key in ("x", "foot")) and not (planned and "footholds" in planned):
        _no_data(ax, "terrain, CoM or foot positions")
    if "x" in log:
        ax.plot(log["x"][:, COM_X], log["x"][:, COM_Z], "-", color="tab:blue", lw=STYLE.actual_lw,
                label="CoM", zorder=3)
    contact = log.get("contact", log.get("stance"))
    if "foot" in log and contact is not None:
        foot = np.asarray(log["foot"])
        for n, ticks in enumerate(touchdown_ticks(contact)):
            ax.plot(foot[ticks, n, 0], foot[ticks, n, 2], FOOT_MARKERS[n], color=FOOT_COLORS[n],
                    ms=STYLE.foothold_ms, mec="k", mew=0.5, ls="none", zorder=4,
                    label=f"{FOOT_NAMES[n]} touchdown")
    if planned is not None and "footholds" in planned:
        p = np.asarray(planned["footholds"]).reshape(-1, 3)
        ax.plot(p[:, 0], p[:, 2], "o", mfc="none", mec="k", ms=STYLE.foothold_ms + 2, mew=1.0,
                ls="none", zorder=5, label="planned foothold")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")
    _finish(ax, title)


def _gait_panel(ax: Axes, log: Log, title: str = "Gait periods") -> None:
    """Step period 5·dt of every step (left axis) and the MPC rate 1/dt (right axis)."""
    ax.set_xlabel("time [s]")
    if "step_dt" not in log:
        _no_data(ax, "step_dt")
        _finish(ax, title)
        return
    t = log_time(log)
    step_dt = np.asarray(log["step_dt"], dtype=float)
    starts = step_starts(log["step_index"]) if "step_index" in log else np.arange(len(step_dt))
    period_s = KNOTS_PER_STEP * step_dt
    ax.step(t, period_s, where="post", color="tab:blue", lw=STYLE.actual_lw,
            label=f"step period {KNOTS_PER_STEP}·dt")
    if "step_index" in log:
        ax.plot(t[starts], period_s[starts], "o", color="tab:blue", ms=4, label="step start")
    ax.set_ylabel("step period [s]")
    twin = ax.twinx()
    with np.errstate(divide="ignore"):
        rate_hz = np.where(step_dt > 0.0, 1.0 / step_dt, np.nan)
    twin.step(t, rate_hz, where="post", color="tab:orange", lw=0.9, ls="--", label="MPC rate 1/dt")
    twin.set_ylabel("MPC rate [Hz]", color="tab:orange")
    twin.tick_params(axis="y", colors="tab:orange")
    _finish(ax, title, twin)


def _timing_summary(log: Log) -> str:
    """One line on the solvers: share of MPC solves that succeeded, mean solve times."""
    parts = []
    if "mpc_solved" in log and len(log["mpc_solved"]):
        parts.append(f"MPC solved {100.0 * np.mean(np.asarray(log['mpc_solved']) > 0.5):.1f} % of ticks")
    for key, name in (("mpc_ms", "MPC"), ("wbc_ms", "WBC")):
        if key in log and len(log[key]):
            parts.append(f"{name} mean {np.nanmean(log[key]):.2f} ms")
    return ", ".join(parts)


def height_command(log: Log) -> np.ndarray | None:
    """(T,) commanded CoM height [m]: ``z_ref``, else the reference body height, else None."""
    if "z_ref" in log:
        return np.asarray(log["z_ref"], dtype=float)
    if "p_ref" in log:
        return np.asarray(log["p_ref"], dtype=float)[:, 2]
    return None


# --- plots -----------------------------------------------------------------------------------------


def plot_height(results: Mapping[str, Log], path: str | Path,
                title: str = "CoM height command tracking") -> Path:
    """Commanded vs actual CoM height of one or more controllers, and the height error below.

    Args:
        results: controller name -> log; the command is the log's ``z_ref``, else ``p_ref[:, 2]``.
        path: PNG to write.
        title: figure title.
    """
    fig, (ax, ax_err) = plt.subplots(
        2, 1, sharex=True, figsize=(STYLE.panel_width_in, 2 * STYLE.panel_height_in + 1.0),
        gridspec_kw={"height_ratios": (2, 1)}, layout="constrained",
    )
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    command_drawn: list[np.ndarray] = []
    for k, (name, log) in enumerate(results.items()):
        color = colors[k % len(colors)]
        t = log_time(log)
        command = height_command(log)
        if command is not None:
            # one dashed command line when all controllers were given the same command
            same = any(c.shape == command.shape and np.allclose(c, command) for c in command_drawn)
            if not same:
                label = "command" if not command_drawn else f"command ({name})"
                ax.plot(t, command, "--", color="k", lw=STYLE.command_lw, label=label)
                command_drawn.append(command)
        if "x" not in log:
            continue
        z = np.asarray(log["x"])[:, COM_Z]
        ax.plot(t, z, "-", color=color, lw=STYLE.actual_lw, label=name)
        if command is not None:
            ax_err.plot(t, 1e3 * (z - command), "-", color=color, lw=STYLE.actual_lw, label=name)
    ax.set_ylabel("CoM height [m]")
    _finish(ax, title)
    ax_err.axhline(0.0, color="k", lw=0.6)
    ax_err.set_xlabel("time [s]")
    ax_err.set_ylabel("height error [mm]")
    _finish(ax_err, "Height error (actual - command)")
    return _save(fig, path)


def plot_walk(log: Log, terrain: Terrain | None, path: str | Path,
              planned: Mapping[str, np.ndarray] | None = None) -> Path:
    """Four panels of a walk: (a) forward velocity vs command and plan (Fig. 7), (b) CoM height and
    trunk pitch, (c) foot placements over the stones in side view, (d) step periods and MPC rate.

    Args:
        log: the run's log.
        terrain: the true course, drawn under the footholds; None to leave it out.
        path: PNG to write.
        planned: optional plan: ``t`` [s] and ``vx`` [m/s] (same length), ``footholds`` (K, 3) [m].
    """
    fig = plt.figure(figsize=(STYLE.panel_width_in, 4 * STYLE.panel_height_in + 1.0),
                     layout="constrained")
    ax_v, ax_h, ax_f, ax_g = fig.subplots(4, 1)
    ax_h.sharex(ax_v)
    ax_g.sharex(ax_v)
    _velocity_panel(ax_v, log, planned, title="(a) CoM forward velocity")
    _height_pitch_panel(ax_h, log, title="(b) CoM height and trunk pitch")
    _footholds_panel(ax_f, log, terrain, planned, title="(c) Footholds on the stones (side view)")
    _gait_panel(ax_g, log, title="(d) Gait periods")
    summary = _timing_summary(log)
    if summary:
        fig.suptitle(summary, fontsize=STYLE.legend_font_pt + 1)
    return _save(fig, path)


def plot_velocity(log: Log, path: str | Path, planned: Mapping[str, np.ndarray] | None = None) -> Path:
    """Forward CoM velocity vs the command and (if given) the planned ``planned["t"], ["vx"]``."""
    fig, ax = plt.subplots(figsize=STYLE.velocity_size_in, layout="constrained")
    _velocity_panel(ax, log, planned)
    return _save(fig, path)


# --- rendering -------------------------------------------------------------------------------------


def _use_egl_if_headless() -> None:
    """Switch MuJoCo's offscreen context to EGL when mujoco chose GLFW without a display.

    That happens when something imported mujoco before ``MUJOCO_GL`` was set (e.g. a test's
    conftest); GLFW then cannot open a context and rendering dies with a FatalError. The Renderer
    looks the context class up when it is created, so replacing it here is enough.
    """
    from mujoco.rendering.classic import gl_context

    headless = not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    context = getattr(gl_context, "GLContext", None)
    if not (sys.platform.startswith("linux") and headless and context is not None
            and getattr(context, "__module__", "") == "mujoco.glfw"):
        return
    try:
        from mujoco.egl import GLContext as EglContext
    except ImportError:  # no EGL either: leave MuJoCo's choice and its own error message
        return
    gl_context.GLContext = EglContext


def _scene_option() -> mujoco.MjvOption:
    option = mujoco.MjvOption()
    option.geomgroup[LEG_GEOM_GROUP] = 1  # the legs are collision capsules only
    return option


def _renderer(model: mujoco.MjModel, camera: str, width: int, height: int) -> mujoco.Renderer:
    """An offscreen renderer of ``width`` x ``height`` px, after checking the camera and the size."""
    if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0:
        names = [model.camera(i).name for i in range(model.ncam)]
        raise ConfigError(f"camera must be one of {', '.join(names)} (got {camera!r})")
    max_w, max_h = model.vis.global_.offwidth, model.vis.global_.offheight
    if not (0 < width <= max_w and 0 < height <= max_h):
        raise ConfigError(
            f"image size must be within the model's offscreen buffer {max_w}x{max_h} px "
            f"(got {width}x{height})"
        )
    _use_egl_if_headless()
    return mujoco.Renderer(model, height=height, width=width)


def render_frames(model: mujoco.MjModel, qpos: np.ndarray, camera: str = "track", width: int = 640,
                  height: int = 360) -> list[np.ndarray]:
    """Render the robot in each configuration, legs (geom group 3) visible.

    Args:
        model: the scene (:func:`afmpc.scene.build_scene`).
        qpos: (F, 17) robot qpos, one row per frame.
        camera: model camera name (``track`` follows the trunk, ``side`` sees the whole course).
        width, height: image size [px], within the model's offscreen buffer.

    Returns:
        F RGB images, (height, width, 3) uint8.
    """
    qpos = np.atleast_2d(np.asarray(qpos, dtype=float))
    if qpos.shape[1] != ROBOT_NQ:
        raise ConfigError(f"qpos must have {ROBOT_NQ} columns (got shape {qpos.shape})")
    data = mujoco.MjData(model)
    option = _scene_option()
    frames = []
    with _renderer(model, camera, width, height) as renderer:
        for row in qpos:
            data.qpos[:ROBOT_NQ] = row
            mujoco.mj_forward(model, data)  # the track camera follows the subtree CoM
            renderer.update_scene(data, camera=camera, scene_option=option)
            frames.append(renderer.render().copy())
    return frames


def _write_image(image: np.ndarray, path: str | Path) -> Path:
    path = Path(path)
    try:
        imageio.imwrite(path, image)
    except (OSError, ValueError) as exc:
        raise VizFileError(f"cannot write image {str(path)!r} ({exc})") from exc
    return path


def standing_qpos(terrain: Terrain) -> np.ndarray:
    """(17,) MuJoCo qpos of the robot standing on the start platform, as the simulator starts."""
    from afmpc.model import pin_to_mj
    from afmpc.sim import Simulator

    qpos, _ = pin_to_mj(Simulator(terrain).standing_pose(), np.zeros(ROBOT_NQ - 1))
    return qpos


def render_png(terrain: Terrain, path: str | Path, qpos: np.ndarray | None = None,
               camera: str = "side", width: int = 1280, height: int = 720) -> Path:
    """Render the course with the robot in ``qpos`` (default: standing at the start) to a PNG.

    The scene's offscreen buffer is made ``width`` x ``height``, so the fixed ``side`` camera frames
    the course (start feet to goal platform) for exactly this aspect ratio.
    """
    if width <= 0 or height <= 0:
        raise ConfigError(f"image size must be positive (got {width}x{height})")
    model = build_scene(terrain, params=SceneParams(offscreen_size_px=(width, height)))
    pose = standing_qpos(terrain) if qpos is None else np.asarray(qpos, dtype=float)
    (frame,) = render_frames(model, pose[None, :ROBOT_NQ], camera=camera, width=width, height=height)
    return _write_image(frame, path)


def frame_ticks(times: np.ndarray, fps: float) -> np.ndarray:
    """Log rows shown by a video at ``fps``: the last tick at or before each frame time.

    Frame k is at ``times[0] + k / fps``, for every such time up to ``times[-1]``.
    """
    times = np.asarray(times, dtype=float)
    if times.size == 0:
        return np.zeros(0, dtype=int)
    # the tolerance keeps float round-off from dropping a frame that falls exactly on a tick
    n_frames = int(np.floor((times[-1] - times[0] + FRAME_TIME_TOL_S) * fps)) + 1
    frame_t = times[0] + np.arange(n_frames) / fps
    ticks = np.searchsorted(times, frame_t + FRAME_TIME_TOL_S, side="right") - 1
    return np.clip(ticks, 0, times.size - 1)


class _TextOverlay:
    """Draws a line of text with a translucent box into the top-left corner of RGB frames."""

    def __init__(self, style: OverlayStyle = OVERLAY) -> None:
        self._style = style
        # a transparent canvas with room for one line; each patch is cropped to the text's box
        self._figure = Figure(figsize=(OVERLAY_CANVAS_IN[0], OVERLAY_CANVAS_IN[1]), dpi=OVERLAY_DPI)
        self._figure.patch.set_alpha(0.0)
        self._canvas = FigureCanvasAgg(self._figure)
        points_per_px = 72.0 / OVERLAY_DPI
        self._text = self._figure.text(
            0.02, 0.5, "", color=style.color, fontsize=style.font_px * points_per_px,
            family="monospace", va="center",
            bbox={"facecolor": style.background_rgba, "edgecolor": "none", "pad": 3},
        )

    def _patch(self, text: str) -> np.ndarray:
        """(h, w, 4) float RGBA image of the text box."""
        self._text.set_text(text)
        self._canvas.draw()
        rgba = np.asarray(self._canvas.buffer_rgba(), dtype=float) / 255.0
        box = self._text.get_bbox_patch().get_window_extent(self._canvas.get_renderer())
        h = rgba.shape[0]
        x0, x1 = max(int(box.x0), 0), min(int(np.ceil(box.x1)) + 1, rgba.shape[1])
        y0, y1 = max(h - int(np.ceil(box.y1)) - 1, 0), min(h - int(box.y0) + 1, h)
        return rgba[y0:y1, x0:x1]

    def draw(self, frame: np.ndarray, text: str) -> np.ndarray:
        patch = self._patch(text)
        m = self._style.margin_px
        h = min(patch.shape[0], frame.shape[0] - m)
        w = min(patch.shape[1], frame.shape[1] - m)
        if h <= 0 or w <= 0:
            return frame
        out = frame.copy()
        region = out[m:m + h, m:m + w].astype(float) / 255.0
        alpha = patch[:h, :w, 3:4]
        region = alpha * patch[:h, :w, :3] + (1.0 - alpha) * region
        out[m:m + h, m:m + w] = np.round(255.0 * region).astype(np.uint8)
        return out


def write_video(model: mujoco.MjModel, log_qpos: np.ndarray, times: np.ndarray, path: str | Path,
                fps: float = 30, camera: str = "track", width: int = 640, height: int = 360,
                progress: bool = False, overlay: bool = True) -> Path:
    """Render a logged run at ``fps`` (from the 1 kHz log) and write it as an H.264 MP4.

    Args:
        model: the scene the run was simulated in.
        log_qpos: (T, 17) robot qpos per tick.
        times: (T,) time of every tick [s].
        path: MP4 to write.
        fps: frame rate [1/s]; frame k shows the last tick at or before ``times[0] + k / fps``.
        camera, width, height: as :func:`render_frames`; width and height must be even (H.264).
        progress: show a tqdm progress bar.
        overlay: draw time [s] and forward trunk speed [m/s] into the top-left corner.
    """
    log_qpos = np.asarray(log_qpos, dtype=float)
    times = np.asarray(times, dtype=float)
    if log_qpos.ndim != 2 or log_qpos.shape[0] != times.shape[0]:
        raise ConfigError(f"log_qpos (shape {log_qpos.shape}) must have one row per time ({times.shape})")
    if width % VIDEO_MACRO_BLOCK_PX or height % VIDEO_MACRO_BLOCK_PX:
        raise ConfigError(f"video width and height must be even (got {width}x{height})")
    if fps <= 0:
        raise ConfigError(f"fps must be > 0 (got {fps})")
    ticks = frame_ticks(times, fps)
    # speed over one frame interval: smooth enough to read, and no velocity channel needed
    prev = np.r_[ticks[:1], ticks[:-1]]
    dt = times[ticks] - times[prev]
    speed = np.divide(log_qpos[ticks, 0] - log_qpos[prev, 0], dt, out=np.zeros(len(ticks)), where=dt > 0)
    text = _TextOverlay() if overlay else None
    iterator = range(len(ticks))
    if progress:
        from tqdm import tqdm

        iterator = tqdm(iterator, desc=f"video {Path(path).name}", unit="frame")
    data = mujoco.MjData(model)
    option = _scene_option()
    path = Path(path)
    # the renderer first: a bad camera or size must not leave an empty video file behind
    with _renderer(model, camera, width, height) as renderer:
        try:
            writer = imageio.get_writer(path, fps=fps, codec=VIDEO_CODEC, quality=VIDEO_QUALITY,
                                        macro_block_size=VIDEO_MACRO_BLOCK_PX)
        except OSError as exc:
            raise VizFileError(f"cannot write video {str(path)!r} ({exc})") from exc
        with writer:
            for k in iterator:
                data.qpos[:ROBOT_NQ] = log_qpos[ticks[k], :ROBOT_NQ]
                mujoco.mj_forward(model, data)
                renderer.update_scene(data, camera=camera, scene_option=option)
                frame = renderer.render()
                if text is not None:
                    frame = text.draw(frame, f"t = {times[ticks[k]]:5.2f} s   v = {speed[k]:4.2f} m/s")
                writer.append_data(frame)
    return path


def snapshot_strip(model: mujoco.MjModel,
                   qpos_list: Sequence[np.ndarray] | Mapping[str, np.ndarray] | np.ndarray,
                   path: str | Path, n: int = 6, camera: str = "side", width: int = 480,
                   height: int = 270, times: Sequence[np.ndarray] | None = None) -> Path:
    """Motion snapshots (the paper's Fig. 6): ``n`` evenly spaced frames of each run side by side,
    one run per row.

    Args:
        model: the scene.
        qpos_list: one (T, 17) qpos array, a list of them, or ``{label: array}`` to name the rows.
        path: PNG to write.
        n: frames per run, from the first tick to the last.
        camera, width, height: as :func:`render_frames` (size of one frame).
        times: (T,) time of each run's ticks [s] for the frame titles (default: LOG_DT_S ticks).
    """
    if n < 1:
        raise ConfigError(f"n must be >= 1 (got {n})")
    if isinstance(qpos_list, np.ndarray):
        qpos_list = [qpos_list]
    if isinstance(qpos_list, Mapping):
        labels, runs = list(qpos_list.keys()), list(qpos_list.values())
    else:
        labels, runs = [None] * len(qpos_list), list(qpos_list)
    if not runs:
        raise ConfigError("qpos_list must hold at least one run")
    px = 1.0 / STYLE.dpi
    fig, axes = plt.subplots(len(runs), n, squeeze=False, layout="constrained",
                             figsize=(n * width * px, len(runs) * (height * px + 0.35)))
    for r, (label, run) in enumerate(zip(labels, runs, strict=True)):
        run = np.atleast_2d(np.asarray(run, dtype=float))
        ticks = np.unique(np.linspace(0, len(run) - 1, n).round().astype(int))
        t = np.asarray(times[r], dtype=float) if times is not None else np.arange(len(run)) * LOG_DT_S
        frames = render_frames(model, run[ticks], camera=camera, width=width, height=height)
        for c, ax in enumerate(axes[r]):
            ax.set_xticks([])
            ax.set_yticks([])
            if c >= len(frames):
                ax.set_axis_off()
                continue
            ax.imshow(frames[c])
            ax.set_title(f"t = {t[ticks[c]]:.2f} s", fontsize=STYLE.legend_font_pt + 1)
        if label is not None:
            axes[r, 0].set_ylabel(label)
    return _save(fig, path)
