"""Settings of the whole control loop (:class:`afmpc.controller.LocomotionController`)."""

from __future__ import annotations

from dataclasses import dataclass, field

from afmpc.errors import ConfigError
from afmpc.mpc import MpcConfig
from afmpc.step_events import LiftoffHold, StepQp, StepTiming
from afmpc.swing import SwingConfig
from afmpc.tracking import TrackingConfig
from afmpc.types import CONTROLLERS
from afmpc.wbc import WbcConfig

__all__ = ["ControllerConfig"]


@dataclass(frozen=True)
class ControllerConfig:
    """Settings of the whole loop.

    Attributes:
        controller: "mpc+wbc" (the paper's) or "mpc" (MPC forces mapped by tau = -J^T u).
        mpc, wbc, swing: the parts' settings.
        swing_bias_compensation: add the swing leg's inverse-dynamics torques (the swing rows of
            eq. 14: gravity, Coriolis and, with ``swing_feedforward``, the planned acceleration) to the
            Cartesian PD torques of eq. 15; the legs carry 47 % of the mass.
        swing_feedforward: give the WBC the swing feet's planned accelerations as a task between
            the contacts and the body, so that the stance leg's torques anticipate the swinging
            leg's reaction on the trunk. Off by default: on flat ground at 1.5 m/s it made the
            trunk yaw more (0.5 rad vs 0.1 rad at dt = 0.02 s) and the robot fell; on the courses
            of seeds 5010-5019 (optimized, 1.0/1.5/2.0 m/s) off: 5, 10, 7 of 10; on: 2, 0, 0, and
            with the swing foot's drift Jdot v in the task (the foot then follows its path: rms
            lag at 2.0 m/s 5.5 -> 2.6 cm along x) 0, 0, 0, mostly by trunk pitch. A line foot on a
            stone cannot react the moment of a leg accelerated at a few hundred m/s^2; the legs
            (47 % of the mass) swinging late and low under the PD alone is what today's gait and
            gains rely on.
            Only the foot's vertical row as the task (2026-12-22, seeds 9600-9659 at 2.0 m/s, to
            lift the 0.1 s swings that lag their rise by 9 cm): 51 -> 1 of 60, nearly all by roll;
            the same task below the body's: 0 of the first 20. The leg's own operational-space
            force for the planned vertical acceleration, without the WBC knowing it, threw the
            trunk up into a flight phase on seed 9642.
        mpc_com_offset: tell the MPC where the whole robot's CoM is relative to the trunk's, so its
            rigid body feels the moment of the legs' weight (with a leg lifted, 2.6 kg hang 8 cm
            to the side); the paper's model has massless legs.
        touchdown_phase: a scheduled stance foot counts as in contact before it touches only
            after this fraction of its stance (late touchdown keeps it descending until then).
            Before that fraction (and in a held step) the contact is read every tick. Measured
            and not kept (decision seeds 10200-10259, 0.5 / 1.0 / 2.0 m/s): a touchdown that
            holds until the foot's scheduled lift-off, so that a foot that loses and regains
            contact stays a stance foot for the WBC: 54 / 60 / 54 -> 52 / 59 / 53 of 60.
        mpc_torque_limits: give the MPC the stance legs' joint-torque limits at their posture now
            (:class:`afmpc.mpc.LegTorqueRows`), the limit the planner and the WBC already have.
            Without them, at 2.0 m/s the MPC's forces asked 20-32 % of the stance legs' samples
            for more torque than a joint has (the knee most, up to 3-4 times its limit), on
            crossings and falls alike (decision seeds 10400-10402, 10404, 10411, 10416); the WBC
            then cut the forces the MPC's prediction relied on. With the rows: 7.5 % and at most
            1.2 times the limit (seed 10402: the posture changes over the horizon), the WBC's
            force 72 N from the MPC's (median; p90 150 N, without 333 N). Measured and not on by
            default (decision seeds 10400-10459, platforms 0.6-1.6 m, 0.5 / 1.0 / 1.5 / 2.0 m/s):
            crossed 60 / 60 / 59 / 51 of 60 either way (2.0 m/s: won 4, lost 4), RMS height at
            2.0 m/s 2.1 -> 1.8 cm, RMS pitch 0.114 -> 0.107 rad, the MPC 0.01-0.06 ms slower
            (median). An earlier implementation measured the same (``WbcConfig.w_du``).
        step_timing: online step timing (:class:`StepTiming`).
        step_qp: step timing and footholds by one QP per sample (:class:`StepQp`); when enabled it
            replaces ``step_timing`` and the reference's foothold correction.
        tracking: how the optimized mode's reference follows its plan
            (:class:`afmpc.tracking.TrackingConfig`; its ``limits`` are the MPC's, whatever is set).
        mpc_whole_com: give the MPC the whole robot's CoM position and velocity (less the offset it
            has from the trunk's CoM when the controller starts, so the trunk reference still fits)
            instead of the trunk's. The contact forces accelerate the whole CoM, the model's
            m pddot = sum F + m g; the trunk's CoM is shaken by every swing (the legs are 47 % of
            the mass): on a stepping-stone run its velocity differed from the CoM's by 0.08 m/s rms,
            0.32 m/s peak, and its acceleration missed the forces' prediction by 3.1 m/s^2 rms along
            x (the whole CoM: 1.4 m/s^2).
    """

    controller: str = "mpc+wbc"
    mpc: MpcConfig = field(default_factory=MpcConfig)
    wbc: WbcConfig = field(default_factory=WbcConfig)
    swing: SwingConfig = field(default_factory=SwingConfig)
    swing_bias_compensation: bool = True
    swing_feedforward: bool = False
    mpc_com_offset: bool = True
    touchdown_phase: float = 0.4
    mpc_whole_com: bool = True
    mpc_torque_limits: bool = False
    step_timing: StepTiming = field(default_factory=StepTiming)
    liftoff_hold: LiftoffHold = field(default_factory=LiftoffHold)
    step_qp: StepQp = field(default_factory=StepQp)
    tracking: TrackingConfig = field(default_factory=TrackingConfig)

    def __post_init__(self) -> None:
        if self.controller not in CONTROLLERS:
            raise ConfigError(f"controller must be one of {CONTROLLERS}, got {self.controller!r}")
