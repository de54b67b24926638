"""When steps begin and end: the settings of the controller's online step timing and lift-off holds.

Both read the linear inverted pendulum about the stance foot's centre of pressure (its divergent
component xi = x + v / omega) against the plan's (see ``LocomotionController``): the step timing
moves a touchdown, the lift-off hold keeps the old stance foot down.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["LiftoffHold", "StepTiming", "can_lift_off", "time_to_reach"]


@dataclass(frozen=True)
class StepTiming:
    """Online step timing: the touchdown moves so the CoM meets the next foothold as planned.

    On stepping stones the footholds cannot move (a few cm of stone) and a line foot's centre of
    pressure has only +-2 cm on a stone, so a robot a few cm behind its time-indexed plan lands its
    foot too far ahead of its CoM, brakes, and falls further behind (measured: the lag grew from
    3 cm to 25 cm over 4 stones and the speed from 1.4 to 0.4 m/s). The remaining part of the step
    is instead sized, once per MPC sample, with the linear inverted pendulum about the stance foot's
    centre of pressure c: its divergent component xi = x + v/omega grows as
    c + (xi - c) exp(omega t), so the touchdown comes when xi reaches the next foothold plus the
    plan's offset of xi from it at that touchdown. The plan's reference is then followed by step phase.

    Attributes:
        enabled: adapt the step durations of a reference that provides ``touchdown_dcm``.
        max_lengthen_s: largest lengthening of a step [s]. Sideways the divergent component
            grows by exp(omega dT) over a lengthening dT, however long the step, and the next
            foothold must take that error: 0.045 s is the 30 % that was measured on the 0.15 s
            steps of 1.5 m/s (exp(4.2 x 0.045) = 1.2). As a share, 30 % of a 0.35 s step of
            0.5 m/s (0.105 s, x 1.55) landed feet at the 0.10 m sideways slack and the body drifted
            off (seed 6000); no lengthening at all took 2.0 m/s from 8/10 to 2/10 (6000-6009).
        max_shorten: largest shortening of a step, as a fraction of the planned duration. Smaller:
            a swing cut short lands late (the foot hovered while the next step began and the gait
            lost its order with the footholds on 16/16 courses with swing kd 30).
        freeze_phase: no resizing after this phase of the step, so the swing can land where and
            when its trajectory says.
        min_remaining_s: a step never ends sooner than this from now [s].
    """

    enabled: bool = True
    max_lengthen_s: float = 0.045
    max_shorten: float = 0.15
    freeze_phase: float = 0.6
    min_remaining_s: float = 0.02


@dataclass(frozen=True)
class LiftoffHold:
    """Lift-off by the state, not the clock: the rear foot stays down while the CoM is too far back.

    In single support on a stone the centre of pressure c has +-1.4 cm, so the CoM moves as an
    inverted pendulum about a point and the divergent component xi = x + v/omega runs away from
    c as (xi - c) exp(omega t). At 0.5 m/s the plan's 0.2 m, 0.35 s steps leave xi only 5-6 cm
    ahead of c at touchdown (L / (exp(omega T) - 1)); robots 3-5 cm behind that stalled over the
    stance foot and fell back (seeds 6000-6009: 0/10, touchdowns on stones 1-2 with xi at the foot).
    So when the swing foot has touched down and xi is too close behind the next foothold for the
    coming single support to reach the plan's touchdown offset within the longest step the step
    timing allows, the old stance foot stays down: a double-support step (one sample at a time)
    in which both stones carry the robot and the MPC pushes the CoM forward from the rear one,
    until xi - c >= (p_next + d_plan - c) exp(-omega T_max). The plan follows: a hold and the
    step after it are one planned step, its reference advancing over both.
    Measured at 0.5 m/s, seeds 6000-6009: without holds every course fell on stones 1-3 (22/78
    stones); with them 3/10 crossed and 64/78 stones were reached. Only with both feet down: a
    variant that also held a lift-off until a late swing foot touched down (stance by measured
    contact only) crossed 2/10 at 0.5 m/s but 2/10 instead of 9/10 at 1.0 m/s (the landing foot
    bounced, contact flickering in and out of stance). A second test, the sideways DCM error
    grown over the step within the foothold's 0.10 m slack, cost a course at 1.0 m/s (2 seeds).

    Attributes:
        enabled: hold lift-offs (only with a reference that provides ``touchdown_dcm``).
        max_s: longest hold of one lift-off [s].
        lengthening: the T_max of the test as a share of the step timing's own largest
            lengthening (``StepTiming.max_lengthen_s``; 0: the planned duration).
    """

    enabled: bool = True
    max_s: float = 0.6
    lengthening: float = 1.0


def time_to_reach(gap_m: float, reach_m: float, omega: float) -> float:
    """Time [s] the pendulum's divergent component takes from ``gap_m`` ahead of the centre of
    pressure to ``reach_m`` ahead of it: xi - c grows as exp(omega t), so ln(reach / gap) / omega
    (inf when it never gets there: gap <= 0 < reach; 0 when it is there already)."""
    if reach_m <= gap_m:
        return 0.0
    if gap_m <= 0.0:
        return float("inf")
    return float(np.log(reach_m / gap_m) / omega)


def can_lift_off(gap_m: float, reach_m: float, omega: float, longest_step_s: float) -> bool:
    """Whether a single support of at most ``longest_step_s`` brings the divergent component from
    ``gap_m`` to ``reach_m`` ahead of the stance foot's centre of pressure (:class:`LiftoffHold`)."""
    return time_to_reach(gap_m, reach_m, omega) <= longest_step_s
