"""Figures, renders and video of afmpc.viz, from a synthetic 1 s walk (no controller runs here)."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import imageio.v2 as imageio
import mujoco
import numpy as np
import pytest

from afmpc import viz
from afmpc.errors import ConfigError
from afmpc.gait import KNOTS_PER_STEP
from afmpc.scene import build_scene
from afmpc.terrain import Terrain, generate_course

DURATION_S = 1.0
SPEED_MPS = 1.0
COM_HEIGHT_M = 0.55
STEP_DTS_S = (0.03, 0.04, 0.05, 0.035)
SMALL = {"width": 160, "height": 90}


@pytest.fixture(scope="module")
def terrain() -> Terrain:
    return generate_course(seed=3, n_stones=4)


@pytest.fixture(scope="module")
def model(terrain: Terrain) -> mujoco.MjModel:
    return build_scene(terrain)


@pytest.fixture(scope="module")
def standing(terrain: Terrain) -> np.ndarray:
    return viz.standing_qpos(terrain)


def fake_walk(standing_qpos: np.ndarray) -> dict[str, np.ndarray]:
    """A 1 kHz log of a made-up walk: alternating steps of changing period, CoM moving at 1 m/s."""
    t = np.arange(0.0, DURATION_S, viz.LOG_DT_S)
    T = t.size
    step_dt = np.empty(T)
    step_index = np.empty(T, dtype=int)
    t_end, k = 0.0, 0
    for i, ti in enumerate(t):
        while ti >= t_end:
            dt = STEP_DTS_S[k % len(STEP_DTS_S)]
            t_end += KNOTS_PER_STEP * dt
            k += 1
        step_dt[i], step_index[i] = dt, k - 1
    contact = np.zeros((T, 2))
    contact[:, 0] = step_index % 2 == 0
    contact[:, 1] = step_index % 2 == 1
    x = np.zeros((T, 12))
    x[:, 1] = 0.05 * np.sin(2 * np.pi * 2 * t)  # pitch
    x[:, 3] = SPEED_MPS * t
    x[:, 5] = COM_HEIGHT_M + 0.01 * np.sin(2 * np.pi * 3 * t)
    x[:, 9] = SPEED_MPS + 0.1 * np.sin(2 * np.pi * 3 * t)
    # each foot stays where it touched down, half a step ahead of the CoM
    foot = np.zeros((T, 2, 3))
    for n, ticks in enumerate(viz.touchdown_ticks(contact)):
        for a, b in zip(ticks, [*ticks[1:], T], strict=True):
            foot[a:b, n, 0] = x[a, 3] + 0.1
    qpos = np.tile(standing_qpos, (T, 1))
    qpos[:, 0] += x[:, 3]
    return {
        "t": t,
        "x": x,
        "qpos": qpos,
        "contact": contact,
        "stance": contact.copy(),
        "foot": foot,
        "p_ref": np.column_stack([SPEED_MPS * t, np.zeros(T), np.full(T, COM_HEIGHT_M)]),
        "v_ref": np.column_stack([np.full(T, SPEED_MPS), np.zeros((T, 2))]),
        "mpc_solved": np.ones(T, dtype=bool),
        "mpc_ms": np.full(T, 1.5),
        "wbc_ms": np.full(T, 0.4),
        "step_index": step_index,
        "step_dt": step_dt,
    }


@pytest.fixture(scope="module")
def walk(standing: np.ndarray) -> dict[str, np.ndarray]:
    return fake_walk(standing)


def assert_png(path) -> np.ndarray:
    assert path.exists() and path.stat().st_size > 0
    image = imageio.imread(path)
    assert image.ndim == 3 and image.shape[0] > 0 and image.shape[1] > 0
    return image


def test_touchdown_ticks_and_step_starts() -> None:
    contact = np.array([[1, 0], [1, 0], [0, 1], [0, 1], [1, 0], [1, 1]])
    left, right = viz.touchdown_ticks(contact)
    np.testing.assert_array_equal(left, [0, 4])
    np.testing.assert_array_equal(right, [2, 5])
    np.testing.assert_array_equal(viz.step_starts(np.array([0, 0, 1, 1, 1, 2])), [0, 2, 5])


def test_frame_ticks_sample_the_log_at_fps() -> None:
    t = np.arange(1000) * 0.001
    ticks = viz.frame_ticks(t, fps=30)
    assert ticks.size == 30  # frames at 0, 1/30, ..., 29/30 s <= 0.999 s
    np.testing.assert_array_equal(ticks[:3], [0, 33, 66])
    assert viz.frame_ticks(np.arange(1001) * 0.001, fps=10).size == 11  # the frame at 1.0 s is kept


def test_stone_profile_follows_the_top(terrain: Terrain) -> None:
    for stone in terrain.stones:
        outline = viz.stone_profile(stone, samples=9, depth_m=0.1)
        top = outline[:9]
        assert top[0, 0] == pytest.approx(stone.x_min) and top[-1, 0] == pytest.approx(stone.x_max)
        assert top[4, 1] == pytest.approx(stone.top)
        assert outline[-1, 1] == pytest.approx(top[:, 1].min() - 0.1)


def test_plot_height(tmp_path, walk) -> None:
    z_ref = COM_HEIGHT_M + 0.05 * np.sin(2 * np.pi * walk["t"])
    mpc = {"t": walk["t"], "x": walk["x"], "z_ref": z_ref}
    x_wbc = walk["x"].copy()
    x_wbc[:, 5] = z_ref + 0.002
    wbc = {"t": walk["t"], "x": x_wbc, "z_ref": z_ref}
    assert_png(viz.plot_height({"MPC": mpc, "MPC+WBC": wbc}, tmp_path / "height.png"))


def test_plot_walk_and_velocity(tmp_path, walk, terrain) -> None:
    planned = {
        "t": walk["t"][::50],
        "vx": np.full(walk["t"][::50].size, SPEED_MPS),
        "footholds": np.column_stack([np.arange(6) * 0.2, np.zeros(6), np.zeros(6)]),
    }
    assert_png(viz.plot_walk(walk, terrain, tmp_path / "walk.png", planned=planned))
    assert_png(viz.plot_walk({"t": walk["t"]}, None, tmp_path / "empty.png"))  # nothing to draw
    assert_png(viz.plot_velocity(walk, tmp_path / "velocity.png", planned=planned))


def test_plot_to_unwritable_path_is_an_afmpc_error(tmp_path, walk) -> None:
    with pytest.raises(viz.VizFileError, match="cannot write"):
        viz.plot_velocity(walk, tmp_path / "missing_dir" / "v.png")


def test_render_png_shows_the_scene(tmp_path, terrain) -> None:
    image = assert_png(viz.render_png(terrain, tmp_path / "scene.png", **SMALL))
    assert image.shape[:2] == (SMALL["height"], SMALL["width"])
    assert image.reshape(-1, image.shape[2]).std(axis=0).max() > 10.0  # not one colour


def test_render_frames_rejects_bad_camera_and_size(model, standing) -> None:
    with pytest.raises(ConfigError, match="camera"):
        viz.render_frames(model, standing[None], camera="nope")
    with pytest.raises(ConfigError, match="offscreen buffer"):
        viz.render_frames(model, standing[None], width=5000, height=100)


def test_write_video_frame_count(tmp_path, model, walk) -> None:
    fps = 20
    path = viz.write_video(model, walk["qpos"], walk["t"], tmp_path / "walk.mp4", fps=fps, **SMALL)
    expected = viz.frame_ticks(walk["t"], fps).size
    assert expected == round(DURATION_S * fps)
    with imageio.get_reader(path) as reader:
        frames = list(reader.iter_data())  # len(reader) is inf for ffmpeg, so not list(reader)
    assert len(frames) == expected
    assert frames[0].shape[:2] == (SMALL["height"], SMALL["width"])


def test_snapshot_strip(tmp_path, model, walk) -> None:
    runs = {"fixed": walk["qpos"], "adaptive": walk["qpos"][::-1]}
    image = assert_png(viz.snapshot_strip(model, runs, tmp_path / "strip.png", n=3, **SMALL))
    assert image.shape[1] > image.shape[0]  # a strip: wider than tall
