"""``afmpc walk`` and ``afmpc height``: short closed-loop runs, their files, one-line errors."""

from __future__ import annotations

import json
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

from afmpc.cli import main
from afmpc.reference import step_dt_for_speed

SPEED_MPS = 1.0
DURATION_S = 2.0  # settle 0.2 s + ramp 1 s, then ~0.8 s at speed

#: The summary.json fields that `afmpc walk --help` and summarize_walk document.
WALK_FIELDS = {
    "success", "reason", "mode", "distance_m", "duration_s", "avg_speed_mps", "steps", "missed_footholds",
    "stones_reached", "stepping_stones", "mpc_solve_ms", "wbc_solve_ms", "mpc_rate_hz", "real_time_factor",
    "touchdowns",
}


def test_walk_flat_walks_forward_at_the_command(tmp_path, capsys) -> None:
    out = tmp_path / "walk"
    argv = ["walk", "--flat", "--speed", str(SPEED_MPS), "--duration", str(DURATION_S), "-o", str(out)]
    assert main(argv) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary) >= WALK_FIELDS
    assert summary["success"] is True and summary["mode"] == "fixed"
    assert summary["duration_s"] == pytest.approx(DURATION_S, abs=0.01)
    # ramping up from standstill, then at the command: about 1.3 m, and forward, not sideways
    assert 1.0 < summary["distance_m"] < 1.6
    assert abs(summary["avg_speed_mps"] - SPEED_MPS) < 0.25
    assert summary["steps"] >= 8 and summary["missed_footholds"] == 0
    # the fixed mode's dt: 0.225 m steps at the command, 0.045 s at 1 m/s
    assert summary["mpc_rate_hz"]["min"] == pytest.approx(1 / step_dt_for_speed(SPEED_MPS))
    assert summary["mpc_solve_ms"]["median"] > 0 and summary["wbc_solve_ms"]["median"] > 0
    assert {"t", "foot", "x", "y", "z", "stone", "on_stone"} <= set(summary["touchdowns"][0])
    for name in ("walk.png", "velocity.png"):
        assert (out / name).stat().st_size > 10_000
    with np.load(out / "log.npz") as log:
        assert log["qpos"].shape == (round(DURATION_S * 1000), 17)
        assert abs(log["x"][-1, 4]) < 0.15  # lateral drift of the CoM [m]
    assert "fixed walk on flat ground: SUCCESS" in capsys.readouterr().out


def one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert err and "\n" not in err and "Traceback" not in err
    return err


@pytest.mark.parametrize(("argv", "option"), [
    (["--speed", "9"], "--speed"),
    (["--mode", "foo"], "--mode"),
    (["--duration", "-1"], "--duration"),
    (["--flat", "--seed", "3"], "--seed"),
])
def test_walk_bad_option_is_an_argparse_error(tmp_path, capsys, argv, option) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["walk", "-o", str(tmp_path / "w"), *argv])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    last = err.strip().splitlines()[-1]  # argparse prints its usage above the error line
    assert last.startswith("afmpc walk: error:") and option in last and "Traceback" not in err
    assert not (tmp_path / "w").exists()


def test_walk_missing_terrain_file_is_one_line(tmp_path, capsys) -> None:
    missing = tmp_path / "nowhere.json"
    assert main(["walk", "--terrain", str(missing), "-o", str(tmp_path / "w")]) == 2
    err = one_line_error(capsys)
    assert err.startswith("afmpc walk: error:") and "nowhere.json" in err
    assert not (tmp_path / "w").exists()


def test_height_writes_summary_and_plot(tmp_path, capsys) -> None:
    out = tmp_path / "height"
    assert main(["height", "--duration", "1", "-o", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["controller"] == "mpc+wbc" and summary["fell"] is False
    assert summary["duration_s"] == pytest.approx(1.0, abs=0.01)
    # MPC + WBC tracks the 5 cm command within a millimetre (BENCHMARKS.md: 0.3 mm RMS, 0.6 mm max;
    # the MPC-only controller 2.2 and 4.1 mm with a trunk-like inertia, and it falls with the default)
    assert 0.0 < summary["rms_height_error_m"] < 1e-3
    assert summary["max_height_error_m"] < 2e-3
    assert (out / "height_mpc_wbc.png").stat().st_size > 10_000
    assert capsys.readouterr().out.strip().splitlines()[-1].startswith("wrote ")


def _mpc_leg_torque_ratio(log) -> float:
    """Largest |tau| / tau_max the MPC's forces ask of a stance leg at its update ticks (tau =
    g - J^T u at the logged posture; the log has no joint velocities)."""
    from afmpc.dynamics import foot_input_index
    from afmpc.model import RobotModel, mj_to_pin, yaw_of

    robot = RobotModel()
    worst = 0.0
    for i in np.flatnonzero(log["mpc_solved"]):
        q, v = mj_to_pin(log["qpos"][i], np.zeros(16))
        robot.update(q, v)
        Jc, h = robot.contact_jacobians(yaw_of(robot.trunk_pose()[0])), robot.nonlinear_effects()
        for f in np.flatnonzero(log["stance"][i]):
            legs = slice(6 + 5 * f, 11 + 5 * f)
            u = log["u_mpc"][i][foot_input_index(f)]
            tau = h[legs] - Jc[f][:, legs].T @ u
            worst = max(worst, float(np.max(np.abs(tau) / robot.tau_max[5 * f : 5 * f + 5])))
    return worst


def test_the_mpc_keeps_the_stance_legs_torques_with_its_rows(tmp_path) -> None:
    """Flat ground at 2.0 m/s: the MPC asks the knees for more than their torque (the test can
    fail), and with ``mpc_torque_limits`` its forces stay within the legs' limits."""
    ratios = []
    for settings in ([], ["--set", "mpc_torque_limits=true"]):
        out = tmp_path / f"walk{len(settings)}"
        assert main(["walk", "--flat", "--speed", "2.0", "--duration", "2.0", "-o", str(out), *settings]) == 0
        with np.load(out / "log.npz") as log:
            ratios.append(_mpc_leg_torque_ratio(log))
    assert ratios[0] > 1.5
    assert ratios[1] < 1.05


def _swing_start_jumps_m(log) -> np.ndarray:
    """How far each rising swing's first target lies from its foot [m] (a foot's stance -> swing
    ticks whose target is not below the foot: a late foot's search goes down)."""
    stance, target, foot = log["stance"].astype(bool), log["foot_target"], log["foot"]
    out = []
    for f in range(2):
        for i in np.flatnonzero(stance[:-1, f] & ~stance[1:, f]) + 1:
            if target[i, f, 2] >= foot[i, f, 2] - 0.005:
                out.append(float(np.linalg.norm(target[i, f] - foot[i, f])))
    return np.array(out)


def test_a_swing_timed_from_its_liftoff_starts_where_its_foot_is(tmp_path) -> None:
    """A 0.5 m/s course (seed 10236) whose feet are sometimes held down past their step's start:
    timed by the step, such a swing's first target is centimetres up and ahead (the test can
    fail); with ``swing.from_liftoff`` (the default) fewer swings start away from their foot
    (those lifting within their vertical-only share, or whose shorter swing would not fit the
    leg's acceleration, still follow the step). Both without ``swing.landing_gate``, which lifts a
    swing's target at once to the highest top its landing stone may have while its toe is
    behind that stone."""
    course = tmp_path / "course.json"
    terrain = ["terrain", "--seed", "10236", "--stones", "8", "--platform", "1.4139", "-o", str(course)]
    assert main(terrain) == 0
    jumps = []
    no_gate = ["--set", "swing.landing_gate=false"]
    for settings in ([*no_gate, "--set", "swing.from_liftoff=false"], no_gate):
        out = tmp_path / f"walk{len(settings)}"
        walk = ["walk", "--terrain", str(course), "--speed", "0.5", "--duration", "4", "-o", str(out)]
        main([*walk, *settings])
        with np.load(out / "log.npz") as log:
            jumps.append(_swing_start_jumps_m(log))
    assert jumps[0].size > 10 and jumps[1].size > 10
    far = [int(np.sum(j > 0.03)) for j in jumps]
    assert far[0] >= 2 and far[1] < far[0]
    # and their targets start nearer their feet in all (0.26 -> 0.12 m over 16 swings; on the box
    # stones before 2026-12-24 the swings starting within 1 mm of the foot were counted instead,
    # 13 in both runs on the mesh stones)
    assert np.sum(jumps[1]) < 0.75 * np.sum(jumps[0])
