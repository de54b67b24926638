"""The NLP's initial guess for a course: close in shape to the optimum, cheap to compute."""

from __future__ import annotations

import contextlib
from typing import TYPE_CHECKING

import numpy as np

from afmpc.contact import DT_MAX_S, DT_MIN_S, KNOTS_PER_STEP
from afmpc.dynamics import NU, NX, P_C, force_index
from afmpc.errors import IKError
from afmpc.terrain import Terrain

if TYPE_CHECKING:
    from afmpc.trajopt.nlp import TrajOptProblem


def initial_guess(problem: TrajOptProblem, terrain: Terrain) -> np.ndarray:
    """A guess that is close in shape: footholds spread over the run-up, periods = gap / speed,
    the CoM over each stance foot at mid-stance, m g on the stance foot, q from ``leg_ik``."""
    o, lay, idx = problem.options, problem.layout, problem.index
    N, S, K = lay.n_intervals, problem.n_steps, KNOTS_PER_STEP
    P_lo, P_hi = problem.foothold_bounds(terrain)
    x0, feet0 = problem.initial_state(terrain)
    # foothold x: run-up evenly spread up to the first stone, stones fixed, goal at mean steps
    P = 0.5 * (P_lo + P_hi)
    first_target = P_lo[lay.n_runup + 1, 0]
    for j in range(lay.n_runup + 1):
        P[j, 0] = terrain.start_foot_x + (first_target - terrain.start_foot_x) * j / (
            lay.n_runup + 1
        )
    step_guess = o.speed_mps * K * 0.5 * (DT_MIN_S + DT_MAX_S)
    for j in range(lay.n_runup + lay.n_stones + 1, S + 1):
        P[j, 0] = max(P[j - 1, 0] + step_guess, P_lo[j, 0])
    for j in range(S + 1):
        n = lay.stance_leg(j)
        P[j, 1] = problem.foot_offset[n, 1] + x0[P_C][1]
    P = np.clip(P, P_lo, P_hi)
    # periods: gap / speed with a speed ramp over the run-up
    T = np.empty(S)
    for l in range(S):
        v = o.speed_mps * min(1.0, (l + 1) / max(lay.n_runup, 1))
        T[l] = np.clip((P[l + 1, 0] - P[l, 0]) / v, K * DT_MIN_S, K * DT_MAX_S)
    step_dt = T / K
    t = np.concatenate([[0.0], np.cumsum(np.repeat(step_dt, K))])
    # CoM x through the stance foot at mid-stance; z at nominal height over the foothold
    off = -problem.foot_offset[:, 0].mean()
    t_mid = np.array([t[K * l] + 0.5 * T[l] for l in range(S)])
    anchors_t = np.concatenate([[0.0], t_mid[1:], [t[-1]]])
    anchors_x = np.concatenate(
        [[x0[P_C][0]], P[1:S, 0] + off, [P[S, 0] + off - 0.5 * o.speed_mps * T[-1]]]
    )
    x = np.zeros((N + 1, NX))
    x[:, 3] = np.interp(t, anchors_t, anchors_x)
    x[:, 4] = x0[4]
    x[:, 5] = x0[5]
    x[1:, 9] = np.diff(x[:, 3]) / np.diff(t)
    x[0, 9] = 0.0
    x[N, 9] = o.speed_mps
    # feet: stance held, swing along the same arc as the constraint
    p_foot = np.zeros((N + 1, 2, 3))
    p_foot[0] = feet0
    prev = feet0.copy()  # last foothold of each foot
    for l in range(S):
        s = lay.stance_leg(l)
        sw = 1 - s
        stance = P[l] if l > 0 else feet0[s]
        target = P[l + 1]
        for j in range(K + 1):
            k = K * l + j
            r = j / K
            p_foot[k, s] = stance
            arc = (1 - r) * prev[sw] + r * target
            arc[2] += 4 * o.swing_height_m * r * (1 - r)
            p_foot[k, sw] = arc
        prev[s] = stance
        prev[sw] = target
    u = np.zeros((N, NU))
    for l in range(S):
        s = lay.stance_leg(l)
        u[K * l : K * l + K, force_index(s)] = [0.0, 0.0, -problem.params.mass_kg * problem.params.gravity[2]]
    q = np.tile(problem.model.nominal_q(), (N + 1, 1))
    for k in range(N + 1):
        for n in range(2):
            # out of reach: keep the nominal angles, IPOPT only needs a rough start
            with contextlib.suppress(IKError):
                q[k, 5 * n : 5 * n + 5] = problem.model.leg_ik(
                    n, p_foot[k, n] - x[k, P_C], check_limits=False
                )
    q = np.clip(q, problem.model.q_min, problem.model.q_max)
    return idx.pack(x, p_foot, q, u, step_dt)

