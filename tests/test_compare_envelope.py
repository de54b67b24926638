"""`afmpc compare --speeds / --platform`: the same courses at every speed, platforms drawn per
course, one table per speed and the robustness figure."""

from __future__ import annotations

import json

import numpy as np
import pytest

from afmpc.cli import main
from afmpc.report import success_by
from afmpc.sweep import course_tasks, load_course

SHORT_S = 0.3


def test_speeds_and_platforms_keep_the_courses_of_the_seed() -> None:
    plain = course_tasks(4, 7, 6, 10, ("fixed",))
    tasks = course_tasks(4, 7, 6, 10, ("fixed", "optimized"), speeds=(0.5, 2.0), platform_range_m=(0.6, 1.6))
    assert len(tasks) == 2 * 4 * 2
    for v in (0.5, 2.0):
        at_v = [t for t in tasks if t.speed_mps == v and t.mode == "fixed"]
        assert [(t.seed, t.n_stones) for t in at_v] == [(t.seed, t.n_stones) for t in plain]
    platforms = {t.course: t.platform_m for t in tasks}
    assert all(0.6 <= p <= 1.6 for p in platforms.values()) and len(set(platforms.values())) == 4
    # the same platform at every speed and mode, and reproducibly so
    assert all(t.platform_m == platforms[t.course] for t in tasks)
    again = course_tasks(4, 7, 6, 10, ("fixed",), speeds=(1.0,), platform_range_m=(0.6, 1.6))
    assert [t.platform_m for t in again] == [platforms[c] for c in range(4)]
    # the course is the seed's with the start platform of that length (same rear edge and stones)
    t = tasks[0]
    course, default = load_course(t), load_course(plain[0])
    assert course.start.size_x == pytest.approx(t.platform_m)
    assert course.start.x_min == pytest.approx(default.start.x_min)
    shift = default.start.x_max - course.start.x_max
    moved = [s.x + shift for s in course.stones[1:-1]]
    np.testing.assert_allclose([s.x for s in default.stones[1:-1]], moved)


def test_success_by_groups_and_bins() -> None:
    records = [
        {"mode": "optimized", "success": True, "speed_cmd_mps": 0.5, "platform_m": 0.65},
        {"mode": "optimized", "success": False, "speed_cmd_mps": 0.5, "platform_m": 0.75},
        {"mode": "optimized", "success": True, "speed_cmd_mps": 1.5, "platform_m": 1.15},
        {"mode": "fixed", "success": False, "speed_cmd_mps": 1.5, "platform_m": None},
    ]
    assert success_by(records, "speed_cmd_mps") == {"optimized": [(0.5, 1, 2), (1.5, 1, 1)],
                                                    "fixed": [(1.5, 0, 1)]}
    binned = success_by(records, "platform_m", np.array([0.6, 0.8, 1.0, 1.2]))
    assert binned == {"optimized": [(0.7, 1, 2), (1.1, 1, 1)]}


def test_compare_speeds_writes_a_table_per_speed_and_the_robustness_figure(tmp_path, capsys) -> None:
    out = tmp_path / "cmp"
    argv = ["compare", "--courses", "2", "--seed", "5", "--stones-min", "1", "--stones-max", "2",
            "--modes", "fixed", "--speeds", "1.0,2.0", "--platform", "0.8,1.2", "--duration", str(SHORT_S),
            "--workers", "2", "-o", str(out)]
    assert main(argv) == 0
    records = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    assert sorted(r["speed_cmd_mps"] for r in records) == [1.0, 1.0, 2.0, 2.0]
    assert all(0.8 <= r["platform_m"] <= 1.2 for r in records)
    table = (out / "comparison.md").read_text(encoding="utf-8")
    assert "at 1 m/s" in table and "at 2 m/s" in table and table.count("| fixed | 0/2 (0 %) |") == 2
    report = json.loads((out / "comparison.json").read_text())
    assert set(report["speeds"]) == {"1", "2"} and report["platform_m"] == [0.8, 1.2]
    assert (out / "robustness.png").stat().st_size > 10_000


@pytest.mark.parametrize("argv", [["--speeds", "0.05"], ["--speeds", ","], ["--platform", "0.3,1.0"],
                                  ["--platform", "1.2,0.8"], ["--platform", "1.0"]])
def test_bad_speeds_or_platform_is_an_argparse_error(tmp_path, capsys, argv) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["compare", "-o", str(tmp_path / "x"), *argv])
    assert exc.value.code == 2
    assert capsys.readouterr().err.strip().splitlines()[-1].startswith("afmpc compare: error:")
