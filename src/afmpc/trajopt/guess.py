"""The NLP's initial guess for a course: close in shape to the optimum, cheap to compute."""

from __future__ import annotations

import contextlib
from typing import TYPE_CHECKING

import numpy as np

from afmpc.contact import DT_MAX_S, DT_MIN_S
from afmpc.dynamics import NU, NX, P_C, force_index
from afmpc.errors import IKError
from afmpc.terrain import Terrain

if TYPE_CHECKING:
    from afmpc.trajopt.footsteps import FootstepSelection
    from afmpc.trajopt.nlp import TrajOptProblem


def initial_guess(problem: TrajOptProblem, terrain: Terrain, selection: FootstepSelection) -> np.ndarray:
    """A guess that is close in shape: the selection's footholds and periods (the speed profile),
    the CoM over each stance foot at mid-stance, m g on the stance foot, q from ``leg_ik``."""
    o, lay, idx = problem.options, problem.layout, problem.index
    N, S = lay.n_intervals, problem.n_steps
    knots = np.asarray(lay.knots)
    start = [lay.step_start(l) for l in range(S + 1)]
    P_lo, P_hi = problem.foothold_bounds(terrain)
    x0, feet0 = problem.initial_state(terrain)
    P = 0.5 * (P_lo + P_hi)
    P[:, 0] = selection.foothold_x
    for j in range(S + 1):
        n = lay.stance_leg(j)
        P[j, 1] = problem.foot_offset[n, 1] + x0[P_C][1]
    P = np.clip(P, P_lo, P_hi)
    step_dt = np.clip(selection.periods_s / knots, DT_MIN_S, DT_MAX_S)
    T = knots * step_dt
    t = lay.knot_times(step_dt)
    # CoM x through the stance foot at mid-stance; z at nominal height over the foothold
    off = -problem.foot_offset[:, 0].mean()
    v_end = selection.profile.speed_at(float(selection.foothold_x[-1]))
    t_mid = np.array([t[start[l]] + 0.5 * T[l] for l in range(S)])
    anchors_t = np.concatenate([[0.0], t_mid[1:], [t[-1]]])
    anchors_x = np.concatenate(
        [[x0[P_C][0]], P[1:S, 0] + off, [P[S, 0] + off - 0.5 * v_end * T[-1]]]
    )
    x = np.zeros((N + 1, NX))
    x[:, 3] = np.interp(t, anchors_t, anchors_x)
    x[:, 4] = x0[4]
    x[:, 5] = x0[5]
    x[1:, 9] = np.diff(x[:, 3]) / np.diff(t)
    x[0, 9] = 0.0
    x[N, 9] = v_end
    # feet: stance held, swing along the same arc as the constraint
    p_foot = np.zeros((N + 1, 2, 3))
    p_foot[0] = feet0
    prev = feet0.copy()  # last foothold of each foot
    for l in range(S):
        s = lay.stance_leg(l)
        sw = 1 - s
        stance = P[l] if l > 0 else feet0[s]
        target = P[l + 1]
        K, D = int(knots[l]), lay.double_knots(l)
        for j in range(K + 1):
            k = start[l] + j
            r = max(j - D, 0) / (K - D)
            p_foot[k, s] = stance
            arc = (1 - r) * prev[sw] + r * target
            arc[2] += 4 * o.swing_height_m * r * (1 - r)
            p_foot[k, sw] = arc
        prev[s] = stance
        prev[sw] = target
    u = np.zeros((N, NU))
    contact = lay.contact()
    weight = -problem.params.mass_kg * problem.params.gravity[2]
    share = contact / contact.sum(axis=1, keepdims=True)  # the feet in support share the weight
    for n in range(2):
        u[:, force_index(n)] = np.outer(share[:, n], [0.0, 0.0, weight])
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

