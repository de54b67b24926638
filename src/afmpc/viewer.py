"""Watching a run in MuJoCo's interactive viewer: live while it is simulated, or replayed from its log.

* :func:`replay` plays a logged run (``log.npz``'s ``qpos``) in the viewer, paced to the wall clock
  (``slowmo`` times slower), without simulating anything.
* :func:`live_simulation` gives a per-tick observer that shows a walk's simulation live: the viewer
  draws the simulator's own ``MjData`` after each control tick, and the loop waits so that it runs
  in real time (or ``slowmo`` times slower); a simulation slower than that just runs at its pace.

The viewer needs a display (X or Wayland; a virtual X server such as ``xvfb-run`` will do). Without
one :func:`require_display` raises :class:`ViewerError` with one line saying so.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import mujoco
import numpy as np

from afmpc.errors import AfmpcError, ConfigError
from afmpc.scene import TRUNK_BODY
from afmpc.sim import Simulator
from afmpc.viz import LEG_GEOM_GROUP, frame_ticks, pose_robot

#: Frames per second the viewer is updated at [1/s] (the simulation runs at 1 kHz).
VIEWER_FPS = 60.0
#: Tracking camera: distance from the trunk [m], elevation [deg], azimuth [deg] (from the robot's right).
CAMERA_DISTANCE_M = 1.8
CAMERA_ELEVATION_DEG = -15.0
CAMERA_AZIMUTH_DEG = 90.0


class ViewerError(AfmpcError):
    """The interactive viewer cannot open (no display, no OpenGL window)."""


def display_problem() -> str | None:
    """Why no viewer window can open here, or None if a display is set."""
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return ("the viewer needs a display and none is set (DISPLAY is empty); run under a desktop or "
                "'xvfb-run', or use --video / --rerun instead")
    return None


def require_display() -> None:
    """Raise :class:`ViewerError` if :func:`display_problem` finds no display."""
    problem = display_problem()
    if problem is not None:
        raise ViewerError(problem)


def check_slowmo(slowmo: float) -> float:
    """``slowmo`` (the wall-clock seconds per simulated second) if it is in [0.1, 100]."""
    if not 0.1 <= slowmo <= 100.0:
        raise ConfigError(f"slowmo must be in [0.1, 100], got {slowmo}")
    return slowmo


def open_viewer(model: mujoco.MjModel, data: mujoco.MjData):
    """A passive viewer window on ``data``, its camera tracking the trunk, the leg capsules shown."""
    require_display()
    import mujoco.viewer

    try:
        handle = mujoco.viewer.launch_passive(model, data, show_left_ui=False, show_right_ui=False)
    except Exception as exc:  # GLFW reports a display it cannot use as a plain exception
        raise ViewerError(f"the viewer cannot open a window on display "
                          f"{os.environ.get('DISPLAY', '')!r} ({exc})") from exc
    with handle.lock():
        handle.cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        handle.cam.trackbodyid = model.body(TRUNK_BODY).id
        handle.cam.distance = CAMERA_DISTANCE_M
        handle.cam.elevation = CAMERA_ELEVATION_DEG
        handle.cam.azimuth = CAMERA_AZIMUTH_DEG
        handle.opt.geomgroup[LEG_GEOM_GROUP] = 1
    return handle


class _Pacer:
    """Waits so that simulated time advances ``slowmo`` times slower than the wall clock."""

    def __init__(self, slowmo: float) -> None:
        self.slowmo = check_slowmo(slowmo)
        self._start: tuple[float, float] | None = None

    def wait(self, sim_t: float) -> None:
        now = time.perf_counter()
        if self._start is None:
            self._start = (now, sim_t)
            return
        ahead = self._start[0] + (sim_t - self._start[1]) * self.slowmo - now
        if ahead > 0.0:
            time.sleep(ahead)


def replay(model: mujoco.MjModel, qpos: np.ndarray, times: np.ndarray, slowmo: float = 1.0,
           hold: bool = True, handle=None) -> bool:
    """Play the logged ``qpos`` (T, 17) at ``times`` (T,) [s] in the viewer.

    Args:
        model: the scene the run was simulated in.
        slowmo: wall-clock seconds per simulated second (2: half speed).
        hold: after the last frame keep the window open until the user closes it.
        handle: a viewer from :func:`open_viewer` to play in (default: open one, close it after).

    Returns:
        True if the whole run was shown, False if the window was closed before its end.
    """
    qpos, times = np.asarray(qpos, dtype=float), np.asarray(times, dtype=float)
    if qpos.ndim != 2 or qpos.shape[0] != times.shape[0] or qpos.shape[0] == 0:
        raise ConfigError(f"qpos (shape {qpos.shape}) needs one row per time (shape {times.shape})")
    pacer = _Pacer(slowmo)
    own = handle is None
    data = mujoco.MjData(model)
    if own:
        handle = open_viewer(model, data)
    complete = True
    try:
        for i in frame_ticks(times, VIEWER_FPS):
            if not handle.is_running():
                complete = False
                break
            pacer.wait(float(times[i]))
            with handle.lock():
                handle.d.time = times[i]
                pose_robot(handle.m, handle.d, qpos[i])
            handle.sync()
        while hold and complete and handle.is_running():
            time.sleep(1.0 / VIEWER_FPS)
    finally:
        if own:
            handle.close()
    return complete


@contextmanager
def live_simulation(slowmo: float = 1.0, hold: bool = False) -> Iterator[Callable[[Simulator], None]]:
    """A context giving an observer for :func:`afmpc.episode.run_walk`'s ``on_step``: the run shows
    its simulation live in the viewer, in real time (``slowmo`` times slower). Closing the window
    stops pacing; the run itself goes on to its end. ``hold``: keep the window open at the end
    until it is closed.
    """
    require_display()
    check_slowmo(slowmo)
    state: dict = {}

    def on_step(sim: Simulator) -> None:
        if "viewer" not in state:
            state.update(viewer=open_viewer(sim.model, sim.data), pacer=_Pacer(slowmo), next_frame=0.0)
        viewer = state["viewer"]
        if sim.data.time >= state["next_frame"] and viewer.is_running():
            state["pacer"].wait(sim.data.time)
            viewer.sync()
            state["next_frame"] = sim.data.time + 1.0 / VIEWER_FPS

    try:
        yield on_step
        if "viewer" not in state:
            raise ViewerError("the walk never stepped its simulator, so the live viewer saw nothing "
                              "(use 'afmpc replay LOG --viewer')")
        while hold and state["viewer"].is_running():
            time.sleep(1.0 / VIEWER_FPS)
    finally:
        if "viewer" in state:
            state["viewer"].close()
