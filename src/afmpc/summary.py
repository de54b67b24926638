"""Typed results of a run: what ``summary.json`` holds, as dataclasses.

Each summary serialises (:meth:`WalkSummary.to_dict`, :meth:`HeightSummary.to_dict`) to the JSON
fields the README documents; scripts read those, Python callers the attributes. NaN (JSON null)
marks a number a run could not have (e.g. the average speed of a run that never left the start).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class TimingStats:
    """Median and 99th percentile of a solver's update times [ms] (NaN when it never ran)."""

    median: float
    p99: float

    @classmethod
    def of(cls, values_ms: np.ndarray) -> TimingStats:
        """Stats of the positive entries (a zero marks a tick without an update)."""
        values = np.asarray(values_ms, float)
        values = values[values > 0.0]
        if values.size == 0:
            return cls(float("nan"), float("nan"))
        return cls(float(np.median(values)), float(np.percentile(values, 99)))


@dataclass(frozen=True)
class RateRange:
    """Lowest and highest MPC rate of a run [Hz] (1 / dt of the steps it walked)."""

    min: float
    max: float


@dataclass(frozen=True)
class Touchdown:
    """A foot coming down: first tick of a contact interval after a swing.

    Attributes:
        t: time [s]; foot: "L" or "R"; x, y, z: foot_center position [m]; stone: index of the stone
        it touches (-1: none of them, e.g. the floor of a gap); on_stone: it touches the stone's top
        with at least ``afmpc.metrics.MIN_OVERLAP_M`` of the foot; tick: index into the 1 kHz log;
        flight_s: time the foot was in the air before it [s] (NaN for a foot's first contact of
        the run): a landing after a swing, or a bounce of a few ms.
    """

    t: float
    foot: str
    x: float
    y: float
    z: float
    stone: int
    on_stone: bool
    tick: int = -1
    flight_s: float = float("nan")

    def to_dict(self) -> dict[str, Any]:
        return {k: v for k, v in asdict(self).items() if k != "tick"}


@dataclass(frozen=True)
class PlanTracking:
    """How closely the robot followed its reference (the plan, followed by step phase, in the
    optimized mode; the speed command's body path in the others), over the whole run.

    Attributes:
        rms_com_x_m, rms_com_z_m: RMS error of the trunk CoM against the reference's trunk CoM along
            x and z [m] (the same point: the planner's and the MPC's p_c).
        rms_pitch_rad: RMS trunk pitch [rad].
        touchdown_foot_pitch_median_rad, touchdown_foot_pitch_max_rad: median and largest |pitch|
            of the landing foot at its landings [rad] (positive pitch: toe down): touchdowns after
            at least ``afmpc.metrics.MIN_FLIGHT_S`` in the air; NaN without one.
    """

    rms_com_x_m: float
    rms_com_z_m: float
    rms_pitch_rad: float
    touchdown_foot_pitch_median_rad: float
    touchdown_foot_pitch_max_rad: float


@dataclass(frozen=True)
class FootholdError:
    """A planned landing against the touchdown matched with it (:func:`afmpc.metrics.foothold_errors`).

    ``error_m`` = actual - planned along x [m] (positive: the foot landed ahead); ``actual_x`` and
    ``error_m`` are None when no touchdown matched; ``on_stone``: the foot landed on the planned
    stone's top.
    """

    step: int
    stone: int
    planned_x: float
    actual_x: float | None
    error_m: float | None
    on_stone: bool


@dataclass
class WalkSummary:
    """The summary of a walking run (``summary.json`` of ``afmpc walk``).

    ``avg_speed_mps`` is the mean forward CoM speed: on flat ground over ``avg_speed_window_s``
    (after the speed-up ramp), on a course from leaving the start platform to the first touchdown
    on the goal platform. ``footholds`` and ``foothold_error_median_m`` (stepping stones only) are
    the optimized mode's planned against actual footholds; ``course`` names the course (CLI);
    ``step_qp``: the step QP sized the steps (the optimized mode with it on; ``--no-step-qp``: the
    step rules did).
    """

    success: bool
    reason: str
    mode: str
    controller: str
    speed_cmd_mps: float
    distance_m: float
    duration_s: float
    avg_speed_mps: float
    avg_speed_window_s: list[float] | None
    steps: int
    missed_footholds: int
    stones_reached: int
    stepping_stones: int
    mpc_solve_ms: TimingStats
    wbc_solve_ms: TimingStats
    mpc_rate_hz: RateRange
    mpc_failures: int
    wbc_failures: int
    real_time_factor: float
    touchdowns: list[Touchdown]
    plan_tracking: PlanTracking | None = None
    footholds: list[FootholdError] | None = None
    foothold_error_median_m: float | None = None
    course: str | None = None
    step_qp: bool = False

    def to_dict(self) -> dict[str, Any]:
        """The JSON fields; the optional ones only when set."""
        out = {}
        for name in self.__dataclass_fields__:
            value = getattr(self, name)
            if value is None and name in ("footholds", "foothold_error_median_m", "course"):
                continue
            if name == "touchdowns":
                value = [td.to_dict() for td in value]
            elif name == "footholds":
                value = [asdict(f) for f in value]
            elif hasattr(value, "__dataclass_fields__"):
                value = asdict(value)
            out[name] = value
        return out


@dataclass
class HeightSummary:
    """The summary of one height-tracking run (Fig. 5); the errors are NaN when the robot fell
    before the command started."""

    controller: str
    amplitude_m: float
    frequency_hz: float
    mpc_dt_s: float
    duration_s: float
    fell: bool
    reason: str
    rms_height_error_m: float
    max_height_error_m: float
    mpc_solve_ms: TimingStats
    wbc_solve_ms: TimingStats
    mpc_failures: int
    wbc_failures: int
    real_time_factor: float

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)
