"""afmpc.gait: per-step sampling times, the contact sequence and the MPC horizon (paper IV-A).

Most checks use one hand-made schedule, step dt = [0.02, 0.03, 0.05, 0.04] s, left foot in stance
first, 5 samples per step. Worked out by hand:

=====  ======  ========  ==========  ============  ===============
step   dt [s]  T [s]     start [s]   stance        samples
=====  ======  ========  ==========  ============  ===============
0      0.02    0.10      0.00        left          0-4   (0, .02, .04, .06, .08)
1      0.03    0.15      0.10        right         5-9   (.10, .13, .16, .19, .22)
2      0.05    0.25      0.25        left          10-14 (.25, .30, .35, .40, .45)
3      0.04    0.20      0.50        right         15-19 (.50, .54, .58, .62, .66)
4...   0.04    0.20      0.70 + ...  alternating   20... (past the end: the last step repeats)
=====  ======  ========  ==========  ============  ===============
"""

from __future__ import annotations

import numpy as np
import pytest

from afmpc.errors import ConfigError
from afmpc.gait import DT_MAX_S, DT_MIN_S, KNOTS_PER_STEP, GaitSchedule, Step

DTS = (0.02, 0.03, 0.05, 0.04)
L, R, BOTH = (True, False), (False, True), (True, True)
STEP_START = (0.0, 0.10, 0.25, 0.50, 0.70, 0.90, 1.10)
SAMPLE_START = np.array(
    [0.0, 0.02, 0.04, 0.06, 0.08]
    + [0.10, 0.13, 0.16, 0.19, 0.22]
    + [0.25, 0.30, 0.35, 0.40, 0.45]
    + [0.50, 0.54, 0.58, 0.62, 0.66]
    + [0.70 + 0.04 * i for i in range(15)]
)
SAMPLE_DT = np.array([0.02] * 5 + [0.03] * 5 + [0.05] * 5 + [0.04] * 20)
SAMPLE_CONTACT = [L] * 5 + [R] * 5 + [L] * 5 + [R] * 5 + [L] * 5 + [R] * 5 + [L] * 5


@pytest.fixture
def sched() -> GaitSchedule:
    return GaitSchedule.walking(list(DTS), first_stance=0)


def test_per_step_periods_and_contacts(sched: GaitSchedule) -> None:
    assert KNOTS_PER_STEP == 5 and (DT_MIN_S, DT_MAX_S) == (0.02, 0.05)
    assert len(sched.steps) == 4
    np.testing.assert_allclose(sched.step_dt(), DTS)
    np.testing.assert_allclose([s.duration_s for s in sched.steps], [0.10, 0.15, 0.25, 0.20], atol=1e-15)
    assert [s.n_samples for s in sched.steps] == [5] * 4
    assert [s.contact for s in sched.steps] == [L, R, L, R]  # alternating, never double support
    assert [s.swing_foot for s in sched.steps] == [1, 0, 1, 0]
    assert sched.duration_s == pytest.approx(0.70, abs=1e-12)
    for j in range(7):
        assert sched.step_end(j) == pytest.approx(STEP_START[j] + (DTS[min(j, 3)] * 5), abs=1e-12)
        assert sched.step_duration(j) == pytest.approx(5 * DTS[min(j, 3)], abs=1e-15)
    right_first = GaitSchedule.walking(list(DTS), first_stance=1)
    assert [s.contact for s in right_first.steps] == [R, L, R, L]


@pytest.mark.parametrize("i0", [0, 3, 4, 5, 9, 10, 14, 15, 19, 20, 24])
def test_horizon_dt_and_contacts(sched: GaitSchedule, i0: int) -> None:
    """The MPC horizon from sample i0: its own dt per sample, across step boundaries and the end."""
    dt, contact, t = sched.horizon(i0, 10)
    np.testing.assert_allclose(dt, SAMPLE_DT[i0 : i0 + 10], atol=1e-15)
    assert [tuple(c) for c in contact] == SAMPLE_CONTACT[i0 : i0 + 10]
    np.testing.assert_allclose(t, SAMPLE_START[i0 : i0 + 10], atol=1e-12)
    np.testing.assert_allclose(t[1:], t[:-1] + dt[:-1], atol=1e-12)  # contiguous


def test_horizon_examples_spelled_out(sched: GaitSchedule) -> None:
    dt, contact, _ = sched.horizon(sched.sample_at(0.09), 10)  # last sample of step 0
    np.testing.assert_allclose(dt, [0.02, 0.03, 0.03, 0.03, 0.03, 0.03, 0.05, 0.05, 0.05, 0.05])
    assert contact[:, 0].tolist() == [True, False, False, False, False, False, True, True, True, True]
    assert not np.any(contact.all(axis=1)) and np.all(contact.any(axis=1))
    dt, contact, _ = sched.horizon(sched.sample_at(0.6), 10)  # inside the last step, runs off the end
    np.testing.assert_allclose(dt, [0.04] * 10)
    assert contact[:, 1].tolist() == [True, True, True, False, False, False, False, False, True, True]


@pytest.mark.parametrize(
    "t, sample",
    [
        (0.0, 0),
        (0.019, 0),
        (0.02, 1),  # a boundary belongs to the interval it starts
        (0.0999, 4),
        (0.1, 5),
        (0.02 * 5, 5),  # the same boundary as a rounded sum
        (0.249, 9),
        (0.25, 10),
        (0.5, 15),
        (0.6999, 19),
        (0.7, 20),
        (0.7 + 0.04 * 7 + 0.001, 27),
        (2.0, 20 + 32),
    ],
)
def test_sample_at(sched: GaitSchedule, t: float, sample: int) -> None:
    assert sched.sample_at(t) == sample


@pytest.mark.parametrize(
    "t, step, phase, contact",
    [
        (0.0, 0, 0.0, L),
        (0.05, 0, 0.5, L),
        (0.1, 1, 0.0, R),
        (0.175, 1, 0.5, R),
        (0.30, 2, 0.2, L),
        (0.69, 3, 0.95, R),
        (0.70, 4, 0.0, L),  # past the end: the last step's period, stance alternating
        (0.80, 4, 0.5, L),
        (0.95, 5, 0.25, R),
        (1.16, 6, 0.3, L),
    ],
)
def test_phase_at(sched: GaitSchedule, t: float, step: int, phase: float, contact) -> None:
    ph = sched.phase_at(t)
    assert ph.step_index == step
    assert ph.phase == pytest.approx(phase, abs=1e-9)
    assert ph.step.contact == contact
    assert ph.t_step_start_s == pytest.approx(STEP_START[step], abs=1e-12)
    assert ph.step.dt_s == pytest.approx(DTS[min(step, 3)])


def test_phase_and_horizon_agree_everywhere(sched: GaitSchedule) -> None:
    """For every ms up to 1.5 s: the sample containing t starts at or before t and ends after it,
    and the phase is the elapsed fraction of its step."""
    for t in np.arange(0.0, 1.5, 0.001):
        i = sched.sample_at(t)
        dt, contact, t0 = sched.horizon(i, 1)
        assert t0[0] - 1e-9 <= t < t0[0] + dt[0] + 1e-9
        ph = sched.phase_at(t)
        assert ph.sample_index == i
        assert tuple(contact[0]) == ph.step.contact
        assert 0.0 <= ph.phase < 1.0
        assert ph.phase == pytest.approx((t - ph.t_step_start_s) / ph.step.duration_s, abs=1e-9)


def test_settle_phase_precedes_the_steps() -> None:
    """settle_s is rounded to whole settle samples: 0.2 s at 0.03 s gives 7 samples, 0.21 s."""
    s = GaitSchedule.walking(list(DTS), settle_s=0.2, settle_dt_s=0.03)
    assert s.steps[0] == Step(0.03, 7, BOTH)
    assert [st.contact for st in s.steps[1:]] == [L, R, L, R]
    assert s.duration_s == pytest.approx(0.21 + 0.70, abs=1e-12)
    ph = s.phase_at(0.1)
    assert ph.step_index == 0 and ph.step.contact == BOTH and ph.step.swing_foot is None
    assert s.phase_at(0.21).step_index == 1 and s.phase_at(0.21).step.contact == L
    dt, contact, _ = s.horizon(s.sample_at(0.15), 10)  # sample 5: two settle samples, then walking
    np.testing.assert_allclose(dt, [0.03, 0.03] + [0.02] * 5 + [0.03] * 3)
    assert [tuple(c) for c in contact] == [BOTH] * 2 + [L] * 5 + [R] * 3
    assert GaitSchedule.walking(list(DTS), settle_s=0.0).steps[0].contact == L


def test_standing_schedule_is_double_support_forever() -> None:
    s = GaitSchedule.standing(1.0, dt_s=0.03)
    assert s.steps == (Step(0.03, 34, BOTH),)  # ceil(1.0 / 0.03)
    dt, contact, _ = s.horizon(s.sample_at(5.0), 10)  # far past the end
    np.testing.assert_allclose(dt, 0.03)
    assert contact.all()


@pytest.mark.parametrize("bad, index", [([0.02, 0.06], 1), ([0.019, 0.03], 0), ([0.03, 0.04, 0.0], 2)])
def test_bad_dt_names_the_step(bad, index: int) -> None:
    with pytest.raises(ConfigError, match=rf"^step {index}: dt "):
        GaitSchedule.walking(bad)


def test_dt_bounds_are_inclusive() -> None:
    s = GaitSchedule.walking([DT_MIN_S, DT_MAX_S])
    np.testing.assert_allclose(s.step_dt(), [0.02, 0.05])


@pytest.mark.parametrize(
    "steps, text",
    [
        ([], "at least one step"),
        ([Step(0.03, 5, L), Step(0.0, 5, R)], "gait step 1"),
        ([Step(0.03, 0, L)], "gait step 0"),
        ([Step(0.03, 5, L), Step(0.03, 5, (False, False))], "gait step 1"),
    ],
)
def test_bad_schedules_raise(steps, text: str) -> None:
    with pytest.raises(ConfigError, match=text):
        GaitSchedule(steps)


def test_a_long_step_stands_on_both_feet_before_its_swing() -> None:
    """With swing_samples, a step of more samples keeps its dt and its duration but spends the
    extra samples in double support (a hold, so the plan counts the two as one step); steps of
    that many samples or fewer are unchanged."""
    dts, knots = [0.04, 0.05, 0.03], [5, 8, 6]
    plain = GaitSchedule.walking(dts, n_samples=knots)
    split = GaitSchedule.walking(dts, n_samples=knots, swing_samples=5)
    assert split.duration_s == pytest.approx(plain.duration_s)
    assert [(s.dt_s, s.n_samples, s.contact, s.hold) for s in split.steps] == [
        (0.04, 5, (True, False), False),
        (0.05, 3, BOTH, True),
        (0.05, 5, (False, True), False),
        (0.03, 1, BOTH, True),
        (0.03, 5, (True, False), False),
    ]
    assert [split.single_support_index(j) for j in range(5)] == [0, 1, 1, 2, 2]
    with pytest.raises(ConfigError):
        GaitSchedule.walking(dts, n_samples=knots, swing_samples=0)
