"""Settings by name (:mod:`afmpc.settings`): parsing, refusals, sweeps and the ``--set`` option."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from afmpc.cli import main
from afmpc.controller_config import ControllerConfig
from afmpc.errors import ConfigError
from afmpc.factory import WalkOptions
from afmpc.provenance import config_digest
from afmpc.settings import (
    apply_controller_settings,
    apply_settings,
    apply_walk_settings,
    parse_setting,
    split_settings,
)
from afmpc.sweep import CourseTask, plan_options, walk_options
from afmpc.swing import SwingConfig


def test_a_setting_is_a_name_and_a_value() -> None:
    assert parse_setting("swing.kd_foot=0,1,1") == ("swing.kd_foot", "0,1,1")
    assert parse_setting(" mpc.horizon = 12 ") == ("mpc.horizon", "12")
    for bad in ("swing.kd_foot", "=1", "swing..kp=1", "1swing=2"):
        with pytest.raises(ConfigError, match="setting"):
            parse_setting(bad)


def test_values_are_read_by_the_kind_of_the_field() -> None:
    base = ControllerConfig()
    c = apply_settings(base, [
        ("swing.kd_foot", "0,1,1"),  # a tuple of floats, as many as it has
        ("mpc.horizon", "12"),  # an int
        ("liftoff_hold.late_landing", "off"),  # a bool
        ("swing.hip_yaw_torque_max_nm", "none"),  # float | None
        ("mpc.srb.inertia_body", "1,0,0,0,2,0,0,0,3"),  # an array keeps its shape
        ("touchdown_phase", "0.3"),  # a field of the controller itself
    ])
    assert c.swing.kd_foot == (0.0, 1.0, 1.0) and isinstance(c.swing.kd_foot, tuple)
    assert c.mpc.horizon == 12 and isinstance(c.mpc.horizon, int)
    assert c.liftoff_hold.late_landing is False
    assert c.swing.hip_yaw_torque_max_nm is None
    np.testing.assert_array_equal(c.mpc.srb.inertia_body, np.diag([1.0, 2.0, 3.0]))
    assert c.touchdown_phase == 0.3
    # a copy: the defaults are untouched, and everything not set is the default
    assert config_digest(base) == config_digest(ControllerConfig()) and base.swing == SwingConfig()
    assert c.wbc == base.wbc and c.swing.kp == base.swing.kp


@pytest.mark.parametrize(("setting", "message"), [
    (("swing.kd_fot", "1"), "unknown field 'kd_fot' (did you mean 'kd_foot'"),
    (("sving.kp", "1"), "unknown field 'sving' (did you mean 'swing'"),
    (("swing", "1"), "'swing' is a group of settings; set one of its fields, e.g. swing.apex_m"),
    (("swing.apex_m.x", "1"), "'apex_m' is a value, not a group"),
    (("swing.kd_foot", "1,2"), "expected 3 comma-separated values, got 2"),
    (("mpc.horizon", "1.5"), "expected an integer, got '1.5'"),
    (("swing.apex_m", "inf"), "expected a finite number"),
    (("mpc.horizon", "none"), "it cannot be none"),
    (("liftoff_hold.enabled", "maybe"), "expected true or false"),
    (("mpc.horizon", "0"), "'mpc.horizon=0': horizon must be in [1, 50], got 0"),  # the dataclass's own check
])
def test_a_wrong_setting_is_refused_with_its_name_and_why(setting, message) -> None:
    with pytest.raises(ConfigError) as err:
        apply_settings(ControllerConfig(), [setting])
    assert message in str(err.value) and setting[0] in str(err.value)
    assert "\n" not in str(err.value)


def test_the_run_and_the_planner_take_their_own_prefixes() -> None:
    groups = split_settings([("walk.swing_samples", "5"), ("plan.w_speed", "20"), ("mpc.horizon", "12")])
    assert groups == {
        "controller": [("mpc.horizon", "12")], "walk": [("swing_samples", "5")], "plan": [("w_speed", "20")],
    }
    w = apply_walk_settings(WalkOptions(), [("walk.swing_samples", "5"), ("mpc.horizon", "12")])
    assert w.swing_samples == 5 and isinstance(w.swing_samples, int)  # a None default: the field's type
    assert w.controller.mpc.horizon == 12
    for name, option in (("walk.speed_mps", "--speed"), ("plan.step_to", "--step-to"),
                         ("controller", "--controller"), ("step_qp.enabled", "--step-qp")):
        with pytest.raises(ConfigError, match=f"use {option}"):
            split_settings([(name, "1")])


def test_the_contact_limits_stay_one_for_the_planner_the_mpc_and_the_wbc() -> None:
    w = apply_walk_settings(WalkOptions(), [("limits.mu", "0.4")])
    assert w.controller.mpc.limits.mu == w.controller.wbc.limits.mu == 0.4
    task = CourseTask(mode="optimized", seed=3, settings=(("limits.toe_m", "0.07"),))
    limits = walk_options(task).controller.mpc.limits
    assert limits == walk_options(task).controller.wbc.limits == plan_options(task).limits
    assert limits.toe_m == 0.07
    for name in ("mpc.limits.mu", "wbc.limits.mu", "plan.limits.mu", "tracking.limits.mu"):
        with pytest.raises(ConfigError, match=r"use limits\.FIELD \(the planner's, the MPC's and the WBC's"):
            split_settings([(name, "0.4")])
    with pytest.raises(ConfigError, match="'limits' is a group of settings"):
        split_settings([("limits", "0.4")])
    # the Python API without the split still keeps the two controller copies together
    with pytest.raises(ConfigError, match="must agree"):
        apply_controller_settings(ControllerConfig(), [("mpc.limits.mu", "0.4")])


def test_the_plan_tracking_settings_reach_the_reference_with_the_mpcs_limits(robot) -> None:
    from afmpc.factory import plan_controller
    from afmpc.terrain import generate_course
    from afmpc.trajopt import TrajOptOptions, plan_trajectory

    walk = apply_walk_settings(
        WalkOptions(), [("tracking.no_faster_than_plan", "false"), ("limits.mu", "0.6")]
    )
    plan = plan_trajectory(generate_course(3, 2), TrajOptOptions(limits=walk.controller.mpc.limits))
    reference = plan_controller(robot, plan, walk).reference
    assert reference.config.no_faster_than_plan is False
    assert reference.config.limits == walk.controller.mpc.limits
    assert reference.config.limits.mu == 0.6
    assert plan_controller(robot, plan, WalkOptions()).reference.config.no_faster_than_plan is True


def test_fields_with_their_own_option_are_refused_under_any_path() -> None:
    for name, option in (("walk.controller.controller", "the controller's own names"),
                         ("walk.controller.swing.kp", "the controller's own names"),
                         ("mpc.srb.inertia_body", "--mpc-inertia")):
        with pytest.raises(ConfigError, match=f"use {option}"):
            split_settings([(name, "1")])


def test_a_float_field_holding_an_int_takes_a_decimal() -> None:
    assert apply_walk_settings(WalkOptions(ramp_s=1), [("walk.ramp_s", "0.5")]).ramp_s == 0.5


def test_a_sweep_task_carries_its_settings_into_its_options_and_its_key() -> None:
    settings = (("swing.kd_foot", "0,1,1"), ("plan.w_speed", "20"))
    task = CourseTask(mode="optimized", seed=3, settings=settings)
    assert walk_options(task).controller.swing.kd_foot == (0.0, 1.0, 1.0)
    assert plan_options(task).w_speed == 20.0
    plain = CourseTask(mode="optimized", seed=3)
    w = walk_options(plain)
    swing = dataclasses.replace(w.controller.swing, kd_foot=(0.0, 1.0, 1.0))
    expected = dataclasses.replace(w, controller=dataclasses.replace(w.controller, swing=swing))
    assert config_digest(walk_options(task)) == config_digest(expected) != config_digest(w)
    assert task.key != plain.key  # another configuration: a resumed sweep does not reuse the record
    # a record's task read back from JSON (lists) is the same task, with the same key
    again = CourseTask(**{**dataclasses.asdict(task), **json.loads(json.dumps({"settings": settings}))})
    assert again == task and again.key == task.key
    with pytest.raises(ConfigError, match="use --speed"):
        CourseTask(mode="optimized", seed=3, settings=(("plan.speed_mps", "1"),))
    for bad in (("swing.kd_foot", "0,1,1"), (("swing..kp", "1"),), (("a", "b", "c"),)):
        with pytest.raises(ConfigError):  # not pairs, or not a name
            CourseTask(mode="optimized", seed=3, settings=bad)


def test_walk_set_runs_what_the_python_api_runs_with_that_configuration(tmp_path) -> None:
    """`afmpc walk --set` against an independent reference: the same run built in Python."""
    from afmpc.episode import run_walk

    out = tmp_path / "walk"
    argv = ["walk", "--flat", "--duration", "0.3", "--set", "wbc.kp_pos=50,50,150", "-o", str(out)]
    assert main(argv) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["settings"] == [["wbc.kp_pos", "50,50,150"]]
    base = ControllerConfig()
    controller = dataclasses.replace(base, wbc=dataclasses.replace(base.wbc, kp_pos=(50.0, 50.0, 150.0)))
    _, ep = run_walk(None, WalkOptions(mode="fixed", duration_s=0.3, controller=controller))
    _, ep_default = run_walk(None, WalkOptions(mode="fixed", duration_s=0.3))
    with np.load(out / "log.npz") as log:
        np.testing.assert_array_equal(log["tau"], ep.log["tau"])
        assert not np.array_equal(log["tau"], ep_default.log["tau"])  # the setting changed the run


@pytest.mark.parametrize(("argv", "message"), [
    (["walk", "--flat", "--set", "swing.kd_fot=1"], "unknown field 'kd_fot'"),
    (["walk", "--flat", "--set", "swing.kd_foot"], "expected NAME=VALUE"),
    (["compare", "--courses", "1", "--modes", "fixed", "--set", "mpc.horizon=0"],
     "horizon must be in [1, 50]"),
    (["plan", "course.json", "--set", "swing.kp=1,1,1"], "afmpc plan takes the planner's settings only"),
    (["height", "--set", "plan.w_speed=1"], "afmpc height takes the controller's settings only"),
    (["walk", "--flat", "--set", "plan.w_speed=1"], "'plan.w_speed': the fixed mode makes no plan"),
    (["compare", "--courses", "1", "--modes", "fixed", "--set", "plan.w_speed=1"],
     "'plan.w_speed': only the optimized mode plans"),
    (["plan", "course.json", "--set", "limits.mu=0.4"], "'limits.mu': use --mu instead"),
    (["plan", "course.json", "--set", "walk.swing_samples=5"], "'walk.swing_samples': afmpc plan takes"),
])
def test_a_wrong_set_option_is_a_one_line_error(argv, message, tmp_path, capsys, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    if argv[0] == "plan":
        assert main(["terrain", "--seed", "3", "-o", "course.json"]) == 0
        capsys.readouterr()
    try:
        code = main([*argv, "-o", str(tmp_path / "out")] if argv[0] != "plan" else argv)
    except SystemExit as exc:  # argparse's own refusal of the option's text
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert message in err and "Traceback" not in err


def test_height_set_changes_the_controller_and_says_so(tmp_path) -> None:
    out = tmp_path / "height"
    argv = ["height", "--duration", "0.5", "--set", "wbc.kp_pos=100,100,50", "--set", "limits.mu=0.45", "-o",
            str(out)]
    assert main(argv) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["settings"] == [["wbc.kp_pos", "100,100,50"], ["limits.mu", "0.45"]]
    assert main(["height", "--duration", "0.5", "-o", str(tmp_path / "plain")]) == 0
    with np.load(out / "log_mpc_wbc.npz") as a, np.load(tmp_path / "plain" / "log_mpc_wbc.npz") as b:
        assert not np.array_equal(a["tau"], b["tau"])  # a softer height gain: other torques
