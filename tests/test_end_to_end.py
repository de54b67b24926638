"""End to end at two speeds (issue 11, item 7): a generated course with a drawn start platform is
planned, walked to the goal in MuJoCo and scored in the optimized mode, with the CoM tracking
measured against the plan.

The course (seed 5017: 6 stones, a 1.35 m start platform) is one of the seeds 5000-5019 used to
decide controller designs in the session of 2026-12-15, not one of the reporting seeds of
BENCHMARKS.md. The tracking bounds are what the controller achieves there with some margin, not
the issue's targets (RMS height error 1.5 cm, RMS pitch 3 deg, median touchdown foot pitch
0.1 rad), which it does not reach yet (BENCHMARKS.md). The foot pitch counts landings only (after
at least ``MIN_FLIGHT_S`` in the air): with the step QP, 0.113 rad at 1.0 m/s and 0.236 at 2.0
(2026-12-15; the step rules: 0.238 at 2.0); with the touchdown band (e607b87) 0.116 and 0.251.
Counting the first contact and the bounces as well, as this test did before, the rules met 0.1
at 2.0 m/s through those extra contacts alone.
"""

from __future__ import annotations

import pytest

from afmpc.sweep import WALKED, CourseTask, walk_course

SEED, STONES, PLATFORM_M = 5017, 6, 1.35
#: median touchdown foot pitch measured there (0.116, 0.251 rad on e607b87) with some margin
FOOT_PITCH_BOUND_RAD = {1.0: 0.15, 2.0: 0.3}


@pytest.mark.slow
@pytest.mark.parametrize("speed", [1.0, 2.0])
def test_optimized_course_to_the_goal(speed: float) -> None:
    task = CourseTask(mode="optimized", seed=SEED, n_stones=STONES, speed_mps=speed, platform_m=PLATFORM_M)
    record, _ = walk_course(task)
    assert record["outcome"] == WALKED, record["reason"]
    assert record["success"], record["reason"]
    assert record["missed_footholds"] == 0
    assert record["stones_reached"] == record["stepping_stones"]
    tracking = record["plan_tracking"]
    assert tracking["touchdown_foot_pitch_median_rad"] <= FOOT_PITCH_BOUND_RAD[speed]
    assert tracking["rms_com_z_m"] <= 0.03
    assert tracking["rms_com_x_m"] <= 0.04
    assert tracking["rms_pitch_rad"] <= 0.15
