"""Shared pieces of the figures and renders: log channels, styles, file errors, figure saving."""

from __future__ import annotations

# MUJOCO_GL is set by afmpc.viz (this package's __init__, always imported first).
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from afmpc.errors import AfmpcError
from afmpc.scene import SceneParams
from afmpc.terrain import Stone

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


def pose_robot(model, data, qpos: np.ndarray, full: bool = True) -> None:
    """Put the robot of a scene (``model``, ``data``: MuJoCo) in a logged pose: the first ROBOT_NQ
    entries of ``qpos`` (a log row may carry more), then forward (``full``: what a camera or viewer
    needs, e.g. the subtree CoM a tracking camera follows) or kinematics only (body poses)."""
    import mujoco

    data.qpos[:ROBOT_NQ] = qpos[:ROBOT_NQ]
    (mujoco.mj_forward if full else mujoco.mj_kinematics)(model, data)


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
