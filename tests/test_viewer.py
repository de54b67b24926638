"""The interactive viewer (afmpc.viewer): a window that draws the robot where a display exists, and a
one-line error where none does."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from afmpc.cli import main
from afmpc.viewer import display_problem

#: The test's viewer script: the robot painted magenta in the standing pose, then hidden; prints the
#: magenta pixel counts of a screenshot of each. ``os._exit``: GLFW's render thread can raise an X
#: error while the interpreter shuts down.
SCRIPT = r'''
import os, sys, time
import numpy as np
from PIL import ImageGrab
from afmpc.factory import flat_terrain
from afmpc.recording import robot_bodies
from afmpc.scene import build_scene
from afmpc.viewer import open_viewer, replay
from afmpc.viz import standing_qpos
import mujoco

terrain = flat_terrain(3.0)
model = build_scene(terrain)
robot = np.isin(model.geom_bodyid, robot_bodies(model))
model.geom_matid[robot] = -1
model.geom_rgba[robot] = (1.0, 0.0, 1.0, 1.0)
data = mujoco.MjData(model)
handle = open_viewer(model, data)

def magenta(deadline_s, want_some):
    end = time.time() + deadline_s
    while True:
        handle.sync()
        time.sleep(0.5)
        img = np.asarray(ImageGrab.grab(xdisplay=os.environ["DISPLAY"]))[..., :3].astype(int)
        n = int(((img[..., 0] > 120) & (img[..., 2] > 120) & (img[..., 1] < 90)).sum())
        if (n > 0) == want_some or time.time() > end:
            return n, img

replay(model, standing_qpos(terrain)[None], np.zeros(1), hold=False, handle=handle)
magenta(60.0, True)  # the window is up and drawing
for _ in range(8):  # the tracking camera eases onto the trunk
    handle.sync()
    time.sleep(0.5)
shown, img = magenta(10.0, True)
from PIL import Image
Image.fromarray(img.astype(np.uint8)).save(sys.argv[1])
with handle.lock():
    model.geom_rgba[robot, 3] = 0.0
hidden, _ = magenta(5.0, False)
print(shown, hidden, flush=True)
handle.close()
os._exit(0)
'''


def _display(tmp_path: Path):
    """A display to open windows on: $DISPLAY, else a private Xvfb; None (and why) when neither."""
    if display_problem() is None:
        return os.environ.get("DISPLAY"), None, None
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        return None, None, "no display: DISPLAY is not set and Xvfb is not installed"
    read, write = os.pipe()  # Xvfb picks a free display and writes its number to ``write``
    proc = subprocess.Popen([xvfb, "-displayfd", str(write), "-screen", "0", "1024x768x24", "-nolisten",
                             "tcp"], pass_fds=(write,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(write)
    with os.fdopen(read) as f:
        number = f.readline().strip()
    if proc.poll() is not None or not number:
        proc.kill()
        return None, None, "no display: DISPLAY is not set and Xvfb could not start"
    return f":{number}", proc, None


@pytest.mark.slow
def test_viewer_draws_the_robot(tmp_path) -> None:
    display, xvfb, why = _display(tmp_path)
    if display is None:
        pytest.skip(why)
    shot = Path(os.environ.get("AFMPC_SCREENSHOT", tmp_path / "viewer.png"))
    try:
        env = {**os.environ, "DISPLAY": display, "PYTHONPATH": os.pathsep.join(sys.path)}
        out = subprocess.run([sys.executable, "-c", SCRIPT, str(shot)], env=env, capture_output=True,
                             text=True, timeout=180)
    finally:
        if xvfb is not None:
            xvfb.terminate()
            xvfb.wait()
    counts = out.stdout.split()
    assert out.returncode == 0 and len(counts) == 2, out.stderr[-2000:]
    shown, hidden = map(int, counts)
    assert shown > 2000, f"the robot covers only {shown} px of the screenshot"
    assert hidden < 0.02 * shown, f"{hidden} magenta px left with the robot hidden"
    assert shot.stat().st_size > 10_000


@pytest.mark.slow
def test_live_viewer_paces_the_walk(tmp_path) -> None:
    """``afmpc walk --viewer --slowmo 10``: the simulation shows live and runs 10 times slower than
    real time (its real-time factor is at most 0.1), then the command ends normally."""
    display, xvfb, why = _display(tmp_path)
    if display is None:
        pytest.skip(why)
    code = "import sys; from afmpc.cli import main; sys.exit(main(sys.argv[1:]))"
    argv = ["walk", "--flat", "--duration", "0.3", "--viewer", "--slowmo", "10", "-o", str(tmp_path / "w")]
    try:
        env = {**os.environ, "DISPLAY": display, "PYTHONPATH": os.pathsep.join(sys.path)}
        out = subprocess.run([sys.executable, "-c", code, *argv], env=env, capture_output=True, text=True,
                             timeout=180)
    finally:
        if xvfb is not None:
            xvfb.terminate()
            xvfb.wait()
    assert out.returncode in (0, 1), out.stderr[-2000:]  # 1: flat ground with a time limit "fails"
    summary = json.loads((tmp_path / "w" / "summary.json").read_text())
    assert summary["duration_s"] == pytest.approx(0.3, abs=0.01)
    assert summary["real_time_factor"] <= 0.105


@pytest.mark.parametrize("argv", [["walk", "--flat", "--duration", "0.1", "--viewer"],
                                  ["replay", "missing.npz", "--viewer"]])
def test_viewer_without_display_is_one_line(tmp_path, capsys, monkeypatch, argv) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main([*argv, *(["-o", str(tmp_path / "w")] if argv[0] == "walk" else [])]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"afmpc {argv[0]}: error: the viewer needs a display") and "\n" not in err
    assert not (tmp_path / "w").exists()  # nothing ran


def test_slowmo_needs_viewer(tmp_path, capsys) -> None:
    assert main(["walk", "--flat", "--slowmo", "2", "-o", str(tmp_path / "w")]) == 2
    assert capsys.readouterr().err.strip() == "afmpc walk: error: --slowmo needs --viewer"
