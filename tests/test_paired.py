"""Two sweeps compared run by run (:mod:`afmpc.paired`, ``afmpc diff``)."""

from __future__ import annotations

import json

import pytest

from afmpc.cli import main
from afmpc.errors import AfmpcError
from afmpc.paired import failure_kind, mcnemar_p, paired, paired_table


def record(seed: int, success: bool, speed: float = 0.5, reason: str = "", mode: str = "optimized",
           avg: float | None = None, z: float | None = None, key: str | None = None) -> dict:
    return {
        "key": key or f"{mode}-{seed}-{speed}-{reason}", "mode": mode, "seed": seed, "terrain_file": None,
        "n_stones": 6, "speed_cmd_mps": speed, "platform_m": 1.0, "success": success,
        "reason": "reached the goal" if success else reason, "avg_speed_mps": avg if success else None,
        "plan_tracking": {"rms_com_z_m": z, "rms_com_x_m": z, "rms_pitch_rad": z,
                          "touchdown_foot_pitch_median_rad": z} if success else None,
    }


CALF = "non-foot contact (L_calf_link on stone_5 at x = 1.95 m)"
OFF_TOP = "reached the goal, but 1 touchdown(s) missed a stone top"
TILTED = "trunk tilted (roll 0.01, pitch 0.80 rad)"


def test_failures_are_sorted_by_kind() -> None:
    assert failure_kind(record(1, True)) is None
    assert failure_kind(record(1, False, reason=CALF)) == "calf"
    assert failure_kind(record(1, False, reason=OFF_TOP)) == "off a top"
    assert failure_kind(record(1, False, reason=TILTED)) == "tilted"
    assert failure_kind(record(1, False, reason="plan failed: stone 2 ...")) == "no plan"
    assert failure_kind(record(1, False, reason="something new")) == "other"


def test_runs_are_paired_by_task_and_counted_course_by_course() -> None:
    a = [record(1, True, avg=0.6, z=0.01), record(2, False, reason=CALF), record(3, True, avg=0.7, z=0.03),
         record(4, True, avg=0.5, z=0.02), record(1, True, speed=2.0, avg=1.8, z=0.02),
         record(9, True)]  # a course B does not have: left out
    b = [record(3, False, reason=OFF_TOP, key="other code"), record(1, True, avg=0.8, z=0.02),
         record(2, True, avg=0.9, z=0.04), record(4, True, avg=0.7, z=0.00),
         record(1, False, speed=2.0, reason=TILTED)]
    g05, g20 = paired(a, b)
    assert (g05.speed_mps, g05.runs, g05.successes) == (0.5, 4, (3, 3))
    assert (g05.won, g05.lost) == ([2], [3])
    assert g05.failures == ({"calf": 1}, {"off a top": 1})
    assert g05.mean_speed_mps == (pytest.approx(0.6), pytest.approx(0.8))
    assert g05.tracking["rms_com_z_m"] == (pytest.approx(0.02), pytest.approx(0.02))
    assert (g20.speed_mps, g20.successes, g20.lost, g20.mean_speed_mps) == (2.0, (1, 0), [1], (1.8, None))
    table = paired_table([g05, g20])
    assert "| optimized | 0.5 m/s | 3 → 3 of 4 | 1 | 1 | 1 | calf 1 | off a top 1 | 0.60 → 0.80 |" in table
    assert "| 2 m/s | 1 → 0 of 1 | 0 | 1 | 1 | – | tilted 1 | 1.80 → – |" in table


def test_the_split_of_won_and_lost_courses_gets_the_exact_mcnemar_p() -> None:
    import math

    def two_tails(won: int, lost: int) -> float:  # the binomial's two tails at p = 1/2, summed
        n = won + lost
        return min(1.0, 2.0 * sum(math.comb(n, k) for k in range(min(won, lost) + 1)) / 2.0**n)

    for won, lost in ((9, 3), (6, 9), (0, 5), (12, 0), (40, 20), (1, 1)):
        assert mcnemar_p(won, lost) == pytest.approx(two_tails(won, lost), rel=1e-12)
    assert mcnemar_p(0, 0) == 1.0
    assert mcnemar_p(9, 3) == pytest.approx(2 * (1 + 12 + 66 + 220) / 4096)  # by hand
    a = [record(i, i >= 10, speed=2.0, reason=CALF) for i in range(20)]
    b = [record(i, True, speed=2.0) for i in range(20)]
    (g,) = paired(a, b)
    assert (len(g.won), len(g.lost), g.p_value) == (10, 0, pytest.approx(2 / 1024))
    assert "| 10 | 0 | 0.002 |" in paired_table([g])


def test_sweeps_without_a_common_run_or_with_a_repeated_task_are_refused() -> None:
    with pytest.raises(AfmpcError, match="share no run"):
        paired([record(1, True)], [record(2, True)])
    with pytest.raises(AfmpcError, match="sweep B has two runs of one task"):
        paired([record(1, True)], [record(1, True, key="x"), record(1, False, reason=CALF, key="y")])


def test_afmpc_diff_prints_and_writes_the_comparison(tmp_path, capsys) -> None:
    for name, recs in (("a", [record(1, True, avg=0.6, z=0.01), record(2, False, reason=CALF)]),
                       ("b", [record(1, False, reason=TILTED), record(2, True, avg=0.7, z=0.02)])):
        (tmp_path / name).mkdir()
        (tmp_path / name / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in recs))
    out = tmp_path / "diff.json"
    assert main(["diff", str(tmp_path / "a"), str(tmp_path / "b" / "results.jsonl"), "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "| optimized | 0.5 m/s | 1 → 1 of 2 | 1 | 1 | 1 | calf 1 | tilted 1 |" in text
    assert "optimized at 0.5 m/s: won [2]; lost [1]" in text
    data = json.loads(out.read_text())
    assert data["groups"][0]["won"] == [2] and data["groups"][0]["successes"] == [1, 1]


def test_afmpc_diff_of_a_missing_sweep_is_a_one_line_error(tmp_path, capsys) -> None:
    assert main(["diff", str(tmp_path / "nowhere"), str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "sweep A: no results file" in err


def test_a_resumed_sweep_counts_its_later_runs_and_unmatched_runs_are_reported(tmp_path, capsys) -> None:
    first = record(1, False, reason=CALF, key="old code")
    again = record(1, True, avg=0.6, z=0.01, key="new code")  # the same task, run again after a change
    with pytest.raises(AfmpcError, match="resumed after a change"):
        paired([first, again], [record(1, True)])
    (g,) = paired([first, again], [record(1, True, avg=0.5, z=0.01)], repeated="last")
    assert g.successes == (1, 1) and g.runs == 1
    for name, recs in (("a", [first, again, record(5, True, avg=0.6, z=0.01)]), ("b", [record(1, True)])):
        (tmp_path / name).mkdir()
        (tmp_path / name / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in recs))
    assert main(["diff", str(tmp_path / "a"), str(tmp_path / "b")]) == 0
    out = capsys.readouterr().out
    assert "A: 1 run(s) the other sweep does not have, left out; 1 earlier run(s)" in out
    assert "| 1 → 1 of 1 |" in out


def test_course_files_and_seeds_pair_in_one_group() -> None:
    file = {"seed": None, "terrain_file": "c.json"}
    a = [record(1, False, reason=CALF), {**record(0, True, avg=0.5), **file}]
    b = [record(1, True, avg=0.5), {**record(0, False, reason=TILTED), **file}]
    (g,) = paired(a, b)
    assert (g.won, g.lost) == ([1], ["c.json"])
