"""Offscreen MuJoCo renders of a run: PNG frames, MP4 video, snapshot strips."""

from __future__ import annotations

# MUJOCO_GL is set by afmpc.viz (this package's __init__, always imported first).
import os
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path

import imageio.v2 as imageio
import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import mujoco
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from afmpc.errors import ConfigError
from afmpc.scene import SceneParams, build_scene
from afmpc.terrain import Terrain
from afmpc.viz.common import (
    FRAME_TIME_TOL_S,
    LEG_GEOM_GROUP,
    LOG_DT_S,
    OVERLAY,
    OVERLAY_CANVAS_IN,
    OVERLAY_DPI,
    ROBOT_NQ,
    STYLE,
    VIDEO_CODEC,
    VIDEO_MACRO_BLOCK_PX,
    VIDEO_QUALITY,
    OverlayStyle,
    VizFileError,
    _save,
    pose_robot,
)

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
            pose_robot(model, data, row)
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
                pose_robot(model, data, log_qpos[ticks[k]])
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
