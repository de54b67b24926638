"""A solved NLP's decision vector turned into a :class:`afmpc.plan.Plan`."""

from __future__ import annotations

import json
from typing import TYPE_CHECKING

import numpy as np

from afmpc.contact import KNOTS_PER_STEP
from afmpc.plan import Plan, SolverReport
from afmpc.terrain import Terrain

if TYPE_CHECKING:
    from afmpc.trajopt.nlp import TrajOptProblem


def to_plan(problem: TrajOptProblem, w: np.ndarray, course: Terrain, report: SolverReport) -> Plan:
    """The plan of decision vector ``w``; ``course`` is stored as the terrain file's contents."""
    lay, K = problem.layout, KNOTS_PER_STEP
    N, S = lay.n_intervals, problem.n_steps
    v = problem.index.unpack(w)
    dt = np.repeat(v["step_dt"], K)
    t = np.concatenate([[0.0], np.cumsum(dt)])
    contact = np.zeros((N + 1, 2), dtype=np.int8)
    for l in range(S + 1):
        contact[K * l : K * l + K, lay.stance_leg(l)] = 1
    n_all = len(course.stones)
    return Plan(
        t=t,
        dt=dt,
        x=v["x"].copy(),
        p_foot=v["p_foot"].copy(),
        q=v["q"].copy(),
        u=v["u"].copy(),
        contact=contact,
        step_dt=v["step_dt"],
        step_stance=np.array([lay.stance_leg(l) for l in range(S)], dtype=np.int64),
        step_stone=np.array(
            [lay.foothold_stone(l, n_all) for l in range(S + 1)], dtype=np.int64
        ),
        mass_kg=float(problem.params.mass_kg),
        inertia=np.array(problem.params.inertia_body, float),
        gravity=np.array(problem.params.gravity, float),
        speed_mps=float(problem.options.speed_mps),
        terrain_json=json.dumps(course.to_dict()),
        report=report,
    )

