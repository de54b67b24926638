"""Rerun recordings (afmpc.recording, ``afmpc walk --rerun``, ``afmpc replay --rerun``): the file read
back with Rerun's own reader holds every entity with the expected samples and the logged poses."""

from __future__ import annotations

import numpy as np
import pytest

from afmpc.cli import main
from afmpc.errors import ConfigError
from afmpc.recording import PLOT_SERIES, recording_contents, write_recording
from afmpc.terrain import generate_course
from afmpc.viz import frame_ticks

pytest.importorskip("rerun")

BODIES = ("trunk", *(f"{side}_{link}_link" for side in "LR"
                     for link in ("hip_yaw", "hip_roll", "thigh", "calf", "foot")))


def _trunk_translations(path) -> np.ndarray:
    from rerun.chunk import RrdReader

    rows = []
    for chunk in RrdReader(path).stream().to_chunks():
        if chunk.entity_path == "/world/robot/trunk" and not chunk.is_static:
            batch = chunk.to_record_batch()
            rows += batch.column(batch.schema.names.index("Transform3D:translation")).to_pylist()
    return np.array([r[0] for r in rows])


@pytest.mark.slow
def test_walk_and_replay_write_the_same_recording(tmp_path, capsys) -> None:
    generate_course(4, 3).save(tmp_path / "course.json")
    out = tmp_path / "walk"
    walked = tmp_path / "walk.rrd"
    assert main(["walk", "--terrain", str(tmp_path / "course.json"), "--mode", "fixed", "--duration", "0.6",
                 "--rerun", str(walked), "-o", str(out)]) in (0, 1)
    assert f"wrote {walked}" in capsys.readouterr().out
    log = dict(np.load(out / "log.npz"))
    n = len(log["t"])
    frames = len(frame_ticks(log["t"], 100.0))
    contents = recording_contents(walked)

    for body in BODIES:  # every body posed at every frame, its geoms drawn once
        assert contents[f"world/robot/{body}"]["temporal"] == frames
        assert any(e.startswith(f"world/robot/{body}/geom_") for e in contents)
    stones = [e for e in contents if e.startswith("world/stones/")]
    assert len(stones) == 3 + 2 and all(contents[e]["static"] == 1 for e in stones)
    for entity in ("world/com", "world/com/reference", "world/forces/left", "world/forces/right"):
        assert contents[entity]["temporal"] == frames
    assert contents["world/footholds/actual"]["static"] == 1
    assert "world/footholds/planned" not in contents  # the fixed mode has no plan
    for entity, channel, *_ in PLOT_SERIES:
        expected = int(np.sum(log["mpc_ms"] > 0)) if channel == "mpc_ms" else n
        assert contents[entity]["temporal"] == expected, entity
    assert 0 < contents["plots/solve_ms/mpc"]["temporal"] < n  # one MPC solve per dt, not per tick

    # the trunk's pose is the logged one (MuJoCo's free joint position is the trunk origin)
    ticks = frame_ticks(log["t"], 100.0)
    np.testing.assert_allclose(_trunk_translations(walked), log["qpos"][ticks, :3], atol=1e-6)

    from rerun.chunk import RrdReader

    assert len(RrdReader(walked).blueprints()) == 1  # the default layout travels with the data

    replayed = tmp_path / "replay.rrd"
    assert main(["replay", str(out / "log.npz"), "--rerun", str(replayed)]) == 0
    assert recording_contents(replayed) == contents  # course.json is found next to the log


def test_recording_rejects_a_log_without_poses(tmp_path) -> None:
    with pytest.raises(ConfigError, match="no qpos, foot"):
        write_recording({"t": np.zeros(3), "x": np.zeros((3, 12)), "contact": np.zeros((3, 2)),
                         "u": np.zeros((3, 10))}, generate_course(1, 2), tmp_path / "x.rrd")
    assert not (tmp_path / "x.rrd").exists()


def test_replay_bad_log_is_one_line(tmp_path, capsys) -> None:
    bad = tmp_path / "log.npz"
    bad.write_text("not a zip")
    assert main(["replay", str(bad), "--rerun", str(tmp_path / "x.rrd")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("afmpc replay: error: cannot read log") and "\n" not in err


def test_walk_rerun_into_an_impossible_folder_fails_before_walking(tmp_path, capsys) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    argv = ["walk", "--flat", "--rerun", str(blocker / "sub" / "x.rrd"), "-o", str(tmp_path / "w")]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("afmpc walk: error: --rerun: cannot create folder") and "\n" not in err
    assert not (tmp_path / "w").exists()
