"""Tracking the optimized plan (section II-B): the plan's dt, CoM path and footholds drive the loop.

The MPC takes the plan's sampling times as its own and the plan's knots as its reference; the WBC
tracks the plan's CoM trajectory linearly interpolated to 1 kHz; the swing legs aim at the plan's
footholds. Past the plan's end (it ends on the goal platform at speed) the reference continues at
the final velocity and the footholds continue with the final stride.
"""

from __future__ import annotations

import numpy as np

from afmpc.controller import LocomotionController
from afmpc.gait import GaitSchedule
from afmpc.model import RobotModel
from afmpc.plan import Plan
from afmpc.sim import RobotState
from afmpc.wbc import BodyTarget


class PlanReference:
    """A :class:`afmpc.controller.Reference` that reads an optimized :class:`Plan`."""

    def __init__(self, plan: Plan) -> None:
        self.plan = plan
        steps = plan.step_schedule()
        self._targets = np.array([s.swing_target for s in steps])  # (S, 3) landing of step l's swing
        self._swing_foot = np.array([1 - s.stance for s in steps])
        stride = self._targets[-1] - self._targets[-2] if len(steps) >= 2 else np.zeros(3)
        self._stride = np.array([stride[0], 0.0, 0.0])
        self._x_end = plan.x[-1].copy()
        self._t_end = plan.duration

    def _x(self, t: float) -> np.ndarray:
        if t <= self._t_end:
            return self.plan.interpolate(t)[0]
        x = self._x_end.copy()
        x[3:6] += x[9:12] * (t - self._t_end)  # continue at the final velocity
        return x

    def body(self, t: float, state: RobotState) -> BodyTarget:
        x = self._x(t)
        return BodyTarget(p=x[3:6], v=x[9:12], rpy=x[0:3], omega=x[6:9])

    def x_ref(self, t: np.ndarray, state: RobotState) -> np.ndarray:
        return np.array([self._x(float(ti)) for ti in t])

    def foothold(self, step_index: int, foot: int, state: RobotState, robot: RobotModel) -> np.ndarray:
        if step_index < len(self._targets):
            return self._targets[step_index].copy()
        # After the plan: each foot keeps stepping by two strides from its last planned landing.
        last = int(np.flatnonzero(self._swing_foot == foot)[-1])
        return self._targets[last] + self._stride * 2 * ((step_index - last) // 2)


def plan_schedule(plan: Plan) -> GaitSchedule:
    """The plan's gait: one step per planned step, the planned dt, the planned stance feet."""
    return GaitSchedule.walking(
        [float(dt) for dt in plan.step_dt], first_stance=int(plan.step_stance[0]), settle_s=0.0
    )


def plan_controller(robot: RobotModel, plan: Plan, options, state: RobotState) -> LocomotionController:
    """The loop of the optimized mode for ``plan`` (options: :class:`afmpc.episode.WalkOptions`)."""
    return LocomotionController(robot, plan_schedule(plan), PlanReference(plan), options.controller)
