"""Gait schedule with a sampling time per step (paper section III-B, IV-A).

A walking step l has its own MPC sampling time dt_l and its own number of samples K_l (5 in the
paper; more for a step longer than 5 DT_MAX_S): the stance foot stays down for K_l dt_l while the
other foot swings for the same K_l dt_l (no double support). The schedule is a sequence of such steps,
optionally preceded by a double-stance phase (standing, or settling before the first step). The MPC
is re-solved at every sampling instant, so its frequency is 1/dt_l: 20 to 50 Hz for walking.
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from afmpc.contact import DT_MAX_S, DT_MIN_S, KNOTS_PER_STEP
from afmpc.errors import ConfigError

BOTH = (True, True)
#: Slack on the dt bounds for periods that come from a solver (IPOPT keeps bounds to ~1e-8).
_DT_TOL_S = 1e-6


@dataclass(frozen=True)
class Step:
    """One phase of the gait.

    Attributes:
        dt_s: MPC sampling time during this phase [s].
        n_samples: number of sampling intervals in the phase (K_l >= 5 for a walking step).
        contact: stance flags (left, right).
        hold: a double support inserted at the start of the single-support step after it (a lift-off
            held by the controller): the two are one step of the plan.
    """

    dt_s: float
    n_samples: int
    contact: tuple[bool, bool]
    hold: bool = False

    @property
    def duration_s(self) -> float:
        return self.dt_s * self.n_samples

    @property
    def longest_s(self) -> float:
        """The longest this phase may last: its samples at the MPC's longest sampling time [s]."""
        return self.n_samples * DT_MAX_S

    @property
    def swing_foot(self) -> int | None:
        """Index of the swinging foot, None in double stance."""
        if all(self.contact):
            return None
        return 0 if not self.contact[0] else 1


@dataclass(frozen=True)
class Sample:
    """One MPC sampling interval of the schedule.

    Attributes:
        dt_s: its sampling time [s]; step: the gait phase it belongs to; step_index: that phase's
            index (past the end of the schedule: virtual steps that keep alternating).
    """

    dt_s: float
    step: Step
    step_index: int


@dataclass(frozen=True)
class GaitPhase:
    """Where the gait is at a time t."""

    step_index: int
    sample_index: int  # global index of the sampling interval containing t
    phase: float  # in [0, 1) within the step
    step: Step
    t_step_start_s: float


class GaitSchedule:
    """A sequence of steps; answers which step and sampling interval a time falls in.

    After the last step the final step's pattern repeats (so a horizon can always be filled).
    """

    def __init__(self, steps: Sequence[Step]) -> None:
        if not steps:
            raise ConfigError("a gait schedule needs at least one step")
        for i, s in enumerate(steps):
            if s.dt_s <= 0.0 or s.n_samples < 1:
                raise ConfigError(f"gait step {i}: dt_s must be > 0 and n_samples >= 1")
            if not any(s.contact):
                raise ConfigError(f"gait step {i}: a walking gait has a stance foot in every step")
        self.steps = tuple(steps)
        # Sampling intervals, flattened: their dt, start time and owning step.
        dts, owner = [], []
        for i, s in enumerate(self.steps):
            dts += [s.dt_s] * s.n_samples
            owner += [i] * s.n_samples
        self.sample_dt = np.array(dts)
        self.sample_step = np.array(owner)
        self.sample_t = np.concatenate([[0.0], np.cumsum(self.sample_dt)])
        self._sample_t_list = self.sample_t.tolist()  # for bisect: np.searchsorted on one float costs more
        self.step_t = np.concatenate([[0.0], np.cumsum([s.duration_s for s in self.steps])])
        # A control tick asks for the phase of the same time 3-5 times (controller, reference,
        # log) and for the same samples every tick: both are pure functions of this immutable
        # schedule, so the last phase and every sample asked for are kept.
        self._phase: tuple[float, GaitPhase] | None = None
        self._samples: dict[int, Sample] = {}
        self._is_ss = np.array([s.swing_foot is not None for s in self.steps])
        # as Python ints: the tracker numbers steps several times a tick (numpy scalar reads cost more)
        self._ss_before = [0, *np.cumsum(self._is_ss).tolist()]

    # ------------------------------------------------------------------ constructors
    @classmethod
    def standing(cls, duration_s: float, dt_s: float = 0.03) -> GaitSchedule:
        """Double stance for ``duration_s`` with a constant sampling time."""
        n = max(1, int(np.ceil(duration_s / dt_s)))
        return cls([Step(dt_s, n, BOTH)])

    @classmethod
    def walking(
        cls,
        step_dt_s: Sequence[float],
        first_stance: int = 0,
        settle_s: float = 0.0,
        settle_dt_s: float = 0.03,
        n_samples: Sequence[int] | None = None,
        swing_samples: int | Sequence[int] | None = None,
    ) -> GaitSchedule:
        """Alternating single support, one sampling time per step, after an optional settle phase.

        Args:
            step_dt_s: sampling time of each step [s], each within [DT_MIN_S, DT_MAX_S].
            first_stance: foot in stance during the first step (0 left, 1 right).
            settle_s: double-stance time before the first step [s].
            settle_dt_s: sampling time during the settle phase [s].
            n_samples: sampling intervals of each step (None: :data:`KNOTS_PER_STEP` each).
            swing_samples: a step of more sampling intervals than this swings in its last
                ``swing_samples`` only and keeps both feet down before (a double support,
                ``hold``, of the same dt: the two are one step of the plan), one count for
                every step or one per step; None: every step swings throughout.
        """
        if n_samples is None:
            n_samples = [KNOTS_PER_STEP] * len(step_dt_s)
        if len(n_samples) != len(step_dt_s):
            raise ConfigError(f"{len(n_samples)} sample counts for {len(step_dt_s)} steps")
        if swing_samples is None:
            swing_samples = [int(n) for n in n_samples]
        elif isinstance(swing_samples, int):
            swing_samples = [swing_samples] * len(step_dt_s)
        if len(swing_samples) != len(step_dt_s):
            raise ConfigError(f"{len(swing_samples)} swing sample counts for {len(step_dt_s)} steps")
        if any(n < 1 for n in swing_samples):
            raise ConfigError(f"swing_samples must be >= 1, got {min(swing_samples)}")
        for i, dt in enumerate(step_dt_s):
            if not DT_MIN_S - _DT_TOL_S <= dt <= DT_MAX_S + _DT_TOL_S:
                raise ConfigError(f"step {i}: dt {dt:.4f} s outside [{DT_MIN_S}, {DT_MAX_S}] s")
        steps = []
        if settle_s > 0.0:
            steps.append(Step(settle_dt_s, max(1, round(settle_s / settle_dt_s)), BOTH))
        for i, (dt, n, n_sw) in enumerate(zip(step_dt_s, n_samples, swing_samples, strict=True)):
            stance = (first_stance + i) % 2
            contact = (stance == 0, stance == 1)
            n_swing = min(int(n), int(n_sw))
            if n_swing < n:
                steps.append(Step(float(dt), int(n) - n_swing, BOTH, hold=True))
            steps.append(Step(float(dt), n_swing, contact))
        return cls(steps)

    # ------------------------------------------------------------------ queries
    @property
    def duration_s(self) -> float:
        return float(self.step_t[-1])

    def sample_at(self, t: float) -> int:
        """Index of the sampling interval containing time t (beyond the end: virtual samples)."""
        i = bisect.bisect_right(self._sample_t_list, t + 1e-12) - 1  # np.searchsorted(side="right")
        if i < len(self.sample_dt):
            return max(i, 0)
        extra = (t - self.sample_t[-1]) / self.steps[-1].dt_s
        return len(self.sample_dt) + int(extra + 1e-9)

    def sample(self, i: int) -> Sample:
        """Sampling interval i, past the end extending the last two steps."""
        s = self._samples.get(i)
        if s is None:
            s = self._samples[i] = self._make_sample(i)
        return s

    def _make_sample(self, i: int) -> Sample:
        if i < len(self.sample_dt):
            j = int(self.sample_step[i])
            return Sample(float(self.sample_dt[i]), self.steps[j], j)
        # Past the end: alternate the final step's stance pattern (keeps walking in place).
        last = self.steps[-1]
        over = i - len(self.sample_dt)
        k = over // last.n_samples
        j = len(self.steps) + k
        contact = last.contact if (k % 2 == 1 or all(last.contact)) else last.contact[::-1]
        return Sample(last.dt_s, Step(last.dt_s, last.n_samples, contact), j)

    def sample_start(self, i: int) -> float:
        """Start time of sampling interval i [s]."""
        if i < len(self.sample_t):
            return float(self.sample_t[i])
        return float(self.sample_t[-1] + (i - len(self.sample_dt)) * self.steps[-1].dt_s)

    def phase_at(self, t: float) -> GaitPhase:
        """Where the gait is at time t [s]."""
        last = self._phase
        if last is not None and last[0] == t:
            return last[1]
        phase = self._phase_at(t)
        self._phase = (t, phase)
        return phase

    def _phase_at(self, t: float) -> GaitPhase:
        i = self.sample_at(t)
        s = self.sample(i)
        step, j = s.step, s.step_index
        if j < len(self.steps):
            t0 = float(self.step_t[j])
        else:
            t0 = float(self.step_t[-1] + (j - len(self.steps)) * step.duration_s)
        phase = min(max((t - t0) / step.duration_s, 0.0), 1.0 - 1e-12)
        return GaitPhase(j, i, phase, step, t0)

    def horizon(self, i0: int, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """dt (k,), contact (k, 2) and start times (k,) of sampling intervals i0 .. i0+k-1."""
        dt = np.empty(k)
        contact = np.empty((k, 2), bool)
        t = np.empty(k)
        for n in range(k):
            s = self.sample(i0 + n)
            dt[n] = s.dt_s
            contact[n] = s.step.contact
            t[n] = self.sample_start(i0 + n)
        return dt, contact, t

    def step_duration(self, j: int) -> float:
        """Duration of step j [s] (past the end: the last step's)."""
        return self.steps[min(j, len(self.steps) - 1)].duration_s

    def step_end(self, j: int) -> float:
        """End time of step j [s] (past the end: continuing with the last step's duration)."""
        if j < len(self.steps):
            return float(self.step_t[j + 1])
        return float(self.step_t[-1] + (j + 1 - len(self.steps)) * self.steps[-1].duration_s)

    def step_dt(self) -> np.ndarray:
        """Sampling time of each step (settle phase included)."""
        return np.array([s.dt_s for s in self.steps])

    # ------------------------------------------------------------------ single-support numbering
    def single_support_index(self, j: int) -> int:
        """How many single-support steps come before step j: a single-support step's number among
        them, and for a double-support step (a settle phase, a held lift-off) the number of the
        single-support step that follows it. Past the end every virtual step counts."""
        n = len(self.steps)
        return self._ss_before[min(j, n)] + max(j - n, 0)

    def single_support_step(self, l: int) -> int:
        """Index of the l-th single-support step (the inverse of :meth:`single_support_index`)."""
        ss = np.flatnonzero(self._is_ss)
        if l < len(ss):
            return int(ss[l])
        return len(self.steps) + l - len(ss)

    def last_swing_step(self, j: int, foot: int, first: int) -> int | None:
        """The latest step i in [first, j) in which ``foot`` swings (where it lands), or None."""
        for i in range(j - 1, first - 1, -1):
            if self.step_at(i).swing_foot == foot:
                return i
        return None

    def step_at(self, j: int) -> Step:
        """Step j (past the end: the virtual steps :meth:`sample` continues with)."""
        if j < len(self.steps):
            return self.steps[j]
        last = self.steps[-1]
        k = j - len(self.steps)
        contact = last.contact if (k % 2 == 1 or all(last.contact)) else last.contact[::-1]
        return Step(last.dt_s, last.n_samples, contact)

    def with_double_support(self, j: int, dt_s: float, n_samples: int = 1) -> GaitSchedule:
        """This schedule with a held lift-off (a double-support step of ``n_samples`` x ``dt_s``,
        ``hold``) inserted before step j (steps j.. start that much later), or step j's hold
        lengthened by ``n_samples`` if it is one."""
        steps = list(self.steps)
        if steps[j].hold:
            steps[j] = Step(steps[j].dt_s, steps[j].n_samples + n_samples, BOTH, hold=True)
        else:
            steps.insert(j, Step(dt_s, n_samples, BOTH, hold=True))
        return GaitSchedule(steps)
