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

from afmpc.viz.common import (
    COM_X,
    COM_Z,
    FOOT_COLORS,
    FOOT_MARKERS,
    FOOT_NAMES,
    FRAME_TIME_TOL_S,
    LEG_GEOM_GROUP,
    LOG_DT_S,
    OVERLAY,
    OVERLAY_CANVAS_IN,
    OVERLAY_DPI,
    PITCH,
    ROBOT_NQ,
    STYLE,
    VEL_X,
    VIDEO_CODEC,
    VIDEO_MACRO_BLOCK_PX,
    VIDEO_QUALITY,
    FigureStyle,
    Log,
    OverlayStyle,
    VizFileError,
    log_time,
    pose_robot,
    save_figure,
    step_starts,
    stone_profile,
    touchdown_ticks,
)
from afmpc.viz.plots import draw_terrain, height_command, plot_height, plot_velocity, plot_walk
from afmpc.viz.render import (
    frame_ticks,
    render_frames,
    render_png,
    snapshot_strip,
    standing_qpos,
    write_video,
)

__all__ = [
    "COM_X", "COM_Z", "FOOT_COLORS", "FOOT_MARKERS", "FOOT_NAMES", "FRAME_TIME_TOL_S", "LEG_GEOM_GROUP",
    "LOG_DT_S", "OVERLAY", "OVERLAY_CANVAS_IN", "OVERLAY_DPI", "PITCH", "ROBOT_NQ", "STYLE", "VEL_X",
    "VIDEO_CODEC", "VIDEO_MACRO_BLOCK_PX", "VIDEO_QUALITY", "FigureStyle", "Log", "OverlayStyle",
    "VizFileError", "draw_terrain", "frame_ticks", "height_command", "log_time", "plot_height",
    "plot_velocity", "plot_walk", "pose_robot", "render_frames", "render_png", "save_figure",
    "snapshot_strip", "standing_qpos", "step_starts", "stone_profile", "touchdown_ticks", "write_video",
]
