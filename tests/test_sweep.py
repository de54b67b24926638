"""Sweeps (afmpc.sweep) and ``afmpc compare``: records, failures kept per course, resume, summary."""

from __future__ import annotations

import json
import math
from dataclasses import asdict

import pytest

from afmpc import engines, sweep
from afmpc.cli import main
from afmpc.errors import ConfigError
from afmpc.summary import Touchdown
from afmpc.sweep import CourseTask, Landing
from afmpc.terrain import Stone, Terrain

SHORT_S = 0.5  # simulated seconds per run: enough to settle and take a few steps


class _NoPool:
    """Stands in for the process pool where a sweep must not run anything."""

    def __init__(self, *args, **kwargs) -> None:
        raise AssertionError("the sweep started workers although every task was done")


def infeasible_course(path) -> str:
    """A course whose second stepping stone is 0.6 m past the first: no step reaches it."""
    Terrain((
        Stone(x=0.6, top=0.0, size_x=1.6, size_y=1.0, shape="flat"),
        Stone(x=1.55, top=0.0, size_x=0.07, size_y=0.6, shape="flat"),
        Stone(x=2.15, top=0.0, size_x=0.07, size_y=0.6, shape="flat"),
        Stone(x=2.95, top=0.0, size_x=1.2, size_y=1.0, shape="flat"),
    )).save(path)
    return str(path)


def lines(path) -> list[str]:
    return path.read_text(encoding="utf-8").splitlines()


# ---------------------------------------------------------------------------- tasks
def test_course_tasks_are_deterministic_and_share_courses_across_modes() -> None:
    a = sweep.course_tasks(4, seed=7, stones_min=6, stones_max=10)
    b = sweep.course_tasks(4, seed=7, stones_min=6, stones_max=10)
    assert a == b and len(a) == 4 * len(sweep.MODES)
    for i in range(4):
        course = [t for t in a if t.course == i]
        assert {t.mode for t in course} == set(sweep.MODES)
        assert {(t.seed, t.n_stones) for t in course} == {(7 + i, course[0].n_stones)}
        assert 6 <= course[0].n_stones <= 10
    assert len({t.key for t in a}) == len(a)
    with pytest.raises(ConfigError):
        sweep.course_tasks(2, seed=0, stones_min=8, stones_max=6)
    with pytest.raises(ConfigError):
        CourseTask(mode="fixed")  # neither a seed nor a file


# ---------------------------------------------------------------------------- one run
def test_run_course_records_errors_instead_of_raising(monkeypatch) -> None:
    def config_error(*args, **kwargs):
        raise ConfigError("the controller refused")

    def bug(*args, **kwargs):
        raise ZeroDivisionError("oops")

    task = CourseTask(mode="fixed", seed=1, n_stones=3, duration_s=SHORT_S)
    monkeypatch.setattr(sweep, "run_walk", config_error)
    record = sweep.run_course(task)
    assert record["success"] is False and record["reason"] == "error: the controller refused"
    assert record["outcome"] == sweep.ERROR
    assert record["stepping_stones"] == 3 and record["stones_reached"] == 0
    monkeypatch.setattr(sweep, "run_walk", bug)
    record = sweep.run_course(task)
    assert record["reason"].startswith("crashed: ZeroDivisionError: oops")
    assert record["outcome"] == sweep.CRASHED
    json.dumps(record, allow_nan=False)  # a failed record is still valid JSON


def test_optimized_run_reports_plan_and_footholds() -> None:
    record = sweep.run_course(CourseTask(mode="optimized", seed=0, n_stones=6, duration_s=1.0))
    assert record["plan"]["status"] == "Solve_Succeeded" and record["plan"]["solve_time_s"] > 0
    feet = record["footholds"]
    assert feet and [f["step"] for f in feet] == list(range(len(feet)))
    periods = record["plan"]["step_periods_s"]
    assert sum(periods[: len(feet)]) <= 1.0 < sum(periods[: len(feet) + 1])  # landings due by 1 s
    for f in feet:
        if f["actual_x"] is not None:
            assert math.isclose(f["error_m"], f["actual_x"] - f["planned_x"])
    assert "touchdowns" not in record


# ---------------------------------------------------------------------------- foothold matching
def test_foothold_errors_match_by_foot_and_time() -> None:
    landings = [
        Landing(step=0, foot=1, t_s=0.2, x_m=0.10, stone=0, window_s=0.2),
        Landing(step=1, foot=0, t_s=0.4, x_m=0.30, stone=1, window_s=0.2),
        Landing(step=2, foot=1, t_s=0.6, x_m=0.50, stone=2, window_s=0.2),
        Landing(step=3, foot=0, t_s=0.8, x_m=0.70, stone=3, window_s=0.2),
        Landing(step=4, foot=1, t_s=1.5, x_m=0.90, stone=4, window_s=0.2),  # after the run's end
    ]
    def td(t, foot, x, stone, on_stone=True):
        return Touchdown(t=t, foot=foot, x=x, y=0.0, z=0.0, stone=stone, on_stone=on_stone)

    touchdowns = [
        td(0.0, "L", 0.0, 0),  # standing start
        td(0.21, "R", 0.12, 0),
        td(0.25, "R", 0.13, 0),  # a bounce
        td(0.39, "L", 0.28, 1),
        td(0.62, "R", 0.45, -1, on_stone=False),  # into the gap
        # step 3: the left foot never came down
    ]
    errors = sweep.foothold_errors(landings, touchdowns, end_s=1.0)
    assert [e.step for e in errors] == [0, 1, 2, 3]
    assert [e.actual_x for e in errors] == [0.12, 0.28, 0.45, None]
    assert errors[1].error_m == pytest.approx(-0.02)
    assert [e.on_stone for e in errors] == [True, True, False, False]
    errors = [asdict(e) for e in errors]  # as a record holds them
    record = {"stepping_stones": 3, "footholds": errors}
    assert sweep.stepping_errors(record) == pytest.approx([-0.02, -0.05])  # stones 1-3 only


# ---------------------------------------------------------------------------- summary
def _record(mode, success, reached, stones, speed=None, rate=(33.3, 33.3), mpc=1.0, wbc=0.2, rtf=1.5,
            footholds=None, reason=None) -> dict:
    return {
        "mode": mode, "success": success, "reason": reason or ("reached the goal" if success else "fell"),
        "stones_reached": reached, "stepping_stones": stones, "avg_speed_mps": speed,
        "mpc_rate_hz": {"min": rate[0], "max": rate[1]}, "mpc_solve_ms": {"median": mpc, "p99": 2 * mpc},
        "wbc_solve_ms": {"median": wbc, "p99": 2 * wbc}, "real_time_factor": rtf, "footholds": footholds,
    }


def _foot(stone, error) -> dict:
    return {"step": 0, "stone": stone, "planned_x": 1.0, "actual_x": 1.0 + error, "error_m": error,
            "on_stone": True}


def test_summarize_and_markdown_on_hand_made_records() -> None:
    records = [
        _record("fixed", False, 1, 4, mpc=1.0),
        _record("fixed", False, 1, 6, mpc=2.0),
        _record("optimized", True, 4, 4, speed=1.4, rate=(20.0, 50.0),
                footholds=[_foot(0, 0.30), _foot(1, 0.01), _foot(2, -0.03), _foot(5, 0.5)]),
        _record("optimized", True, 6, 6, speed=1.6, rate=(25.0, 45.0), footholds=[_foot(3, 0.02)]),
        {**_record("optimized", False, 0, 5), "mpc_rate_hz": None, "mpc_solve_ms": None,
         "wbc_solve_ms": None, "real_time_factor": None, "reason": "plan failed: stone 2: too far",
         "outcome": sweep.PLAN_FAILED},
    ]
    s = sweep.summarize(records)
    assert list(s) == ["fixed", "optimized"]  # MODES order, only the modes present
    fixed, opt = s["fixed"], s["optimized"]
    assert (fixed["courses"], fixed["successes"], fixed["success_rate"]) == (2, 0, 0.0)
    assert fixed["stones_reached_fraction_mean"] == pytest.approx((1 / 4 + 1 / 6) / 2)
    assert (fixed["stones_reached_total"], fixed["stepping_stones_total"]) == (2, 10)
    assert fixed["foothold_error_median_m"] is None and fixed["avg_speed_mps_mean"] is None
    assert fixed["mpc_solve_ms_median"] == pytest.approx(1.5)
    assert (opt["courses"], opt["successes"], opt["plan_failures"]) == (3, 2, 1)
    assert opt["success_rate"] == pytest.approx(2 / 3)
    assert opt["stones_reached_fraction_mean"] == pytest.approx((1 + 1 + 0) / 3)
    # platform footholds (stone 0, stone 5 = the 4-stone course's goal) do not count
    assert opt["footholds_measured"] == 3
    assert opt["foothold_error_median_m"] == pytest.approx(0.02)  # median of |0.01|, |-0.03|, |0.02|
    assert opt["avg_speed_mps_mean"] == pytest.approx(1.5)
    assert opt["mpc_rate_hz"] == {"min": 20.0, "max": 50.0}
    assert opt["real_time_factor_median"] == pytest.approx(1.5)

    table = sweep.markdown_table(s).splitlines()
    assert len(table) == 4 and table[0].startswith("| mode | success |")
    assert table[2] == ("| fixed | 0/2 (0 %) | 21 % (2/10) | – | – | 33–33 Hz | 1.50 ms | 0.200 ms "
                        "| 1.50 |")
    assert table[3].startswith("| optimized | 2/3 (67 %) | 67 % (10/15) | 20.0 mm | 1.50 m/s | 20–50 Hz |")


# ---------------------------------------------------------------------------- the sweep
def test_sweep_keeps_each_course_and_resumes(tmp_path, monkeypatch) -> None:
    results = tmp_path / "results.jsonl"
    good = CourseTask(mode="fixed", seed=3, n_stones=2, duration_s=SHORT_S, course=0)
    bad = CourseTask(mode="optimized", terrain_file=infeasible_course(tmp_path / "gap.json"), course=1)
    records = sweep.run_sweep([good, bad], workers=2, results_path=results, progress=False)

    assert [r["key"] for r in records] == [good.key, bad.key]
    walked, failed = records
    assert walked["reason"] == "duration reached" and walked["steps"] > 0
    assert walked["outcome"] == sweep.WALKED and failed["outcome"] == sweep.PLAN_FAILED
    assert walked["duration_s"] == pytest.approx(SHORT_S, abs=0.01)
    assert failed["success"] is False and failed["reason"].startswith("plan failed: stone 2")
    assert failed["stepping_stones"] == 2
    assert sorted(json.loads(line)["key"] for line in lines(results)) == sorted([good.key, bad.key])

    # An interrupted write leaves half a line; a resumed sweep runs only the new task, on a new line.
    with results.open("a", encoding="utf-8") as f:
        f.write('{"key": "half a rec')
    new = CourseTask(mode="manual", seed=3, n_stones=2, duration_s=0.2, course=0)
    again = sweep.run_sweep([good, bad, new], workers=2, results_path=results, progress=False)
    assert again[:2] == records and again[2]["mode"] == "manual"
    assert len(lines(results)) == 4 and json.loads(lines(results)[-1])["key"] == new.key

    monkeypatch.setattr(engines, "ProcessPoolExecutor", _NoPool)
    before = results.read_text(encoding="utf-8")
    assert sweep.run_sweep([good, bad, new], workers=2, results_path=results, progress=False) == again
    assert results.read_text(encoding="utf-8") == before


# ---------------------------------------------------------------------------- afmpc compare
def test_compare_writes_results_table_and_figure(tmp_path, capsys, monkeypatch) -> None:
    out = tmp_path / "cmp"
    argv = ["compare", "--courses", "2", "--seed", "5", "--stones-min", "1", "--stones-max", "3",
            "--modes", "fixed", "--duration", str(SHORT_S), "--workers", "2", "-o", str(out)]
    assert main(argv) == 0
    records = [json.loads(line) for line in lines(out / "results.jsonl")]
    assert sorted(r["seed"] for r in records) == [5, 6]
    assert all(r["mode"] == "fixed" and 1 <= r["n_stones"] <= 3 for r in records)
    table = (out / "comparison.md").read_text(encoding="utf-8")
    assert "| fixed | 0/2 (0 %) |" in table  # 0.5 s is too short to cross
    assert json.loads((out / "comparison.json").read_text())["modes"]["fixed"]["courses"] == 2
    assert (out / "comparison.png").stat().st_size > 10_000
    printed = capsys.readouterr().out
    assert "| fixed | 0/2 (0 %) |" in printed and printed.strip().endswith("comparison.png")

    monkeypatch.setattr(engines, "ProcessPoolExecutor", _NoPool)  # everything is in results.jsonl
    assert main(argv) == 0


def test_compare_bad_stone_range_is_one_line(tmp_path, capsys) -> None:
    assert main(["compare", "-o", str(tmp_path / "x"), "--stones-min", "8", "--stones-max", "6"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("afmpc compare: error: --stones-max") and "\n" not in err
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("argv", [["--modes", "fixed,walking"], ["--modes", ","], ["--workers", "0"]])
def test_compare_bad_option_is_an_argparse_error(tmp_path, capsys, argv) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["compare", "-o", str(tmp_path / "x"), *argv])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.strip().splitlines()[-1].startswith("afmpc compare: error:") and "Traceback" not in err


def test_step_qp_option_reaches_the_controller() -> None:
    """The step QP is on by default and --no-step-qp (CourseTask.step_qp=False) turns it off in the
    walk's controller; it is part of the task's key, so records of the two configurations never mix."""
    on = CourseTask(mode="optimized", seed=1)
    off = CourseTask(mode="optimized", seed=1, step_qp=False)
    assert sweep.walk_options(on).controller.step_qp.enabled
    assert not sweep.walk_options(off).controller.step_qp.enabled
    assert on.key != off.key
    from afmpc.cli import build_parser
    from afmpc.cli._runs import controller_config

    parser = build_parser()
    for command in ("walk", "compare"):
        assert parser.parse_args([command]).step_qp
        assert not parser.parse_args([command, "--no-step-qp"]).step_qp
        assert controller_config(parser.parse_args([command])).step_qp.enabled
        assert not controller_config(parser.parse_args([command, "--no-step-qp"])).step_qp.enabled
    for command in ("walk", "compare", "plan"):
        course = ["x.json"] if command == "plan" else []
        assert parser.parse_args([command, *course]).step_to
        assert not parser.parse_args([command, "--no-step-to", *course]).step_to
    assert sweep.plan_options(CourseTask(mode="optimized", seed=1)).step_to
    assert not sweep.plan_options(CourseTask(mode="optimized", seed=1, step_to=False)).step_to
    assert CourseTask(mode="optimized", seed=1).key != CourseTask(mode="optimized", seed=1, step_to=False).key
