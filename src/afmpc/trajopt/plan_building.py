"""A solved NLP's decision vector turned into a :class:`afmpc.plan.Plan`."""

from __future__ import annotations

import json
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from afmpc.plan import Plan, SolverReport
from afmpc.terrain import Terrain

if TYPE_CHECKING:
    from afmpc.trajopt.footsteps import FootstepSelection
    from afmpc.trajopt.nlp import TrajOptProblem


def to_plan(
    problem: TrajOptProblem,
    w: np.ndarray,
    course: Terrain,
    report: SolverReport,
    selection: FootstepSelection,
) -> Plan:
    """The plan of decision vector ``w``; ``course`` is stored as the terrain file's contents; the
    report gets the speed reached at the first stepping stone and where the profile reaches the
    command (``SolverReport.first_stone_speed_mps``, ``full_speed_stone``)."""
    lay = problem.layout
    N, S = lay.n_intervals, problem.n_steps
    v = problem.index.unpack(w)
    t = lay.knot_times(v["step_dt"])
    contact = np.zeros((N + 1, 2), dtype=np.int8)
    contact[:N] = lay.contact()
    contact[N, lay.stance_leg(S)] = 1
    first = next((j for j in range(S + 1) if lay.foothold_kind(j) == "stone"), None)
    first_speed = float(v["x"][lay.step_start(first), 9]) if first is not None else float("nan")
    # where the speed profile reaches the command: 0 by the first stepping stone's touchdown
    ramp_end = selection.profile.x0_m + selection.profile.ramp_m
    reached = [j for j, x in enumerate(selection.foothold_x) if x >= ramp_end - 1e-9]
    full = -1
    if reached:
        full = 0 if first is None or reached[0] <= first else lay.foothold_stone(reached[0])
    report = replace(report, first_stone_speed_mps=first_speed, full_speed_stone=full)
    return Plan(
        t=t,
        dt=np.repeat(v["step_dt"], lay.knots),
        x=v["x"].copy(),
        p_foot=v["p_foot"].copy(),
        q=v["q"].copy(),
        u=v["u"].copy(),
        contact=contact,
        step_dt=v["step_dt"],
        step_stance=np.array([lay.stance_leg(l) for l in range(S)], dtype=np.int64),
        step_stone=np.array([lay.foothold_stone(l) for l in range(S + 1)], dtype=np.int64),
        mass_kg=float(problem.params.mass_kg),
        inertia=np.array(problem.params.inertia_body, float),
        gravity=np.array(problem.params.gravity, float),
        speed_mps=float(problem.options.speed_mps),
        terrain_json=json.dumps(course.to_dict()),
        report=report,
        step_knots=np.array(lay.knots, dtype=np.int64),
        step_swing_knots=np.array([K - lay.double_knots(l) for l, K in enumerate(lay.knots)], dtype=np.int64),
    )

