"""The NLP's CasADi functions: per knot, per interval, per supporting foot, and the blocks they form.

:func:`knot_function` (kinematics and the state's cost at a knot), :func:`interval_function` (the
dynamics defect and the stance foot's contact and torque rows over an interval) and
:func:`support_function` (a second foot's contact and torque rows over a double-support interval)
are SX functions that tests evaluate on their own; the ``*_block`` functions give them the flat
``z`` argument :class:`afmpc.trajopt.blocks.Block` maps over the horizon.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from afmpc.contact import INF, KNOTS_PER_STEP, N_ROWS
from afmpc.dynamics import NU, NX, OMEGA, P_C, THETA, V_C, SrbParams, force_index, moment_index
from afmpc.model import L_SELECT, LEGS
from afmpc.trajopt.options import TrajOptOptions
from afmpc.trajopt.symbolic import LegKinematics, contact_rows, discrete_step, rot_sx

#: Rows of :func:`interval_function`'s constraint vector: the dynamics defect, the stance foot's
#: contact rows (``ContactLimits.rows``) and its leg's joint torques.
G_DYNAMICS = slice(0, NX)
G_CONTACT = slice(NX, NX + N_ROWS)
G_TORQUE = slice(NX + N_ROWS, NX + N_ROWS + 5)


def knot_function(
    legs: tuple[LegKinematics, LegKinematics], options: TrajOptOptions, mass_kg: float
) -> ca.Function:
    """Per knot (x, p_feet, q, y_ref, z_ref, v_ref) -> (kinematics residuals of eq. 6e (10), the
    state's cost terms, both hips (6), the whole CoM's offset from p_c (3) [m])."""
    o = options
    x, pf, q = ca.SX.sym("x", NX), ca.SX.sym("p_feet", 6), ca.SX.sym("q", 10)
    y_ref, z_ref, v_ref = ca.SX.sym("y_ref"), ca.SX.sym("z_ref"), ca.SX.sym("v_ref")
    g, hips = [], []
    com_moment = ca.SX.zeros(3)
    for n in range(2):
        p_sole, axis, p_hip, _, _, leg_moment = legs[n].function(x[THETA], x[P_C], q[5 * n : 5 * n + 5])
        # the joints put the sole at the foot position, the foot level and heading +x
        g += [p_sole - pf[3 * n : 3 * n + 3], axis[1:3]]
        hips.append(p_hip)
        com_moment += leg_moment
    v = x[V_C]
    cost = (
        o.w_speed * (v[0] - v_ref) ** 2
        + o.w_attitude * ca.sumsqr(x[THETA])
        + o.w_lateral_speed * v[1] ** 2
        + o.w_vertical_speed * v[2] ** 2
        + o.w_omega * ca.sumsqr(x[OMEGA])
        + o.w_lateral_position * (x[P_C][1] - y_ref) ** 2
        + o.w_height * (x[P_C][2] - z_ref) ** 2
    )
    return ca.Function(
        "knot",
        [x, pf, q, y_ref, z_ref, v_ref],
        [ca.vertcat(*g), cost, ca.vertcat(*hips), com_moment / mass_kg],
    )


def _support_terms(
    leg: LegKinematics, tau_max: np.ndarray, options: TrajOptOptions, on_stone: bool,
    x: ca.SX, q: ca.SX, u: ca.SX,
) -> tuple[ca.SX, ca.SX, np.ndarray, np.ndarray]:
    """The rows of a foot in support: ``options.limits.rows(cop)`` on its [F, M_y, M_z] and its
    leg's joint torques (eq. 6f), their bounds (lo, hi), and its input's cost.

    The centre-of-pressure range ``cop`` is ``limits.cop_interval()`` on a platform and
    ``options.stone_cop()`` ``on_stone`` (the foot's middle on the nominal stone's centre), where
    the moment cost is taken about the stone's centre."""
    o, s, lim = options, leg.leg, options.limits
    cop, d_ref = (o.stone_cop(), o.stone_offset_m) if on_stone else (lim.cop_interval(), 0.0)
    f, m = u[force_index(s)], u[moment_index(s)]
    _, _, _, J_lin, J_ang, _ = leg.function(x[THETA], x[P_C], q[5 * s : 5 * s + 5])
    Lw = rot_sx(2, x[THETA][2]) @ ca.DM(L_SELECT)
    tau = J_lin.T @ f + J_ang.T @ (Lw @ m)
    rows = ca.vertcat(contact_rows(lim, cop, ca.vertcat(f, m)), tau)
    row_lo, row_hi = lim.bounds()
    # ContactLimits.bounds() says "no bound" with INF (finite, for the QP solvers): IPOPT gets inf
    row_lo, row_hi = np.where(row_lo <= -INF, -np.inf, row_lo), np.where(row_hi >= INF, np.inf, row_hi)
    # M_y + d_ref F_z: the pitching moment about the point d_ref (the stone's centre on a stone)
    cost = o.w_force * ca.sumsqr(f) + o.w_moment * ((m[0] + d_ref * f[2]) ** 2 + m[1] ** 2)
    return rows, cost, np.r_[row_lo, -tau_max], np.r_[row_hi, tau_max]


def interval_function(
    leg: LegKinematics,
    tau_max: np.ndarray,
    params: SrbParams,
    options: TrajOptOptions,
    on_stone: bool = False,
) -> tuple[ca.Function, np.ndarray, np.ndarray]:
    """Per interval with stance foot ``leg.leg``: (x, x_next, p_feet, q, u, dt, com_offset) ->
    (g, cost) and the bounds (lo, hi) of g: rows ``G_DYNAMICS`` the dynamics defect (12),
    ``G_CONTACT`` ``options.limits.rows(cop)`` on the stance foot's [F, M_y, M_z] with
    ``limits.bounds()``, ``G_TORQUE`` the stance leg's joint torques (eq. 6f) within ``tau_max`` (5,).

    The centre-of-pressure range and the moment cost are :func:`support_function`'s, ``on_stone``
    or on a platform. ``com_offset`` (3) enters the dynamics only with ``options.gravity_moment``.
    """
    x, x_next = ca.SX.sym("x", NX), ca.SX.sym("x_next", NX)
    pf, q, u, dt = ca.SX.sym("p_feet", 6), ca.SX.sym("q", 10), ca.SX.sym("u", NU), ca.SX.sym("dt")
    r = ca.SX.sym("com_offset", 3)
    rows, cost, row_lo, row_hi = _support_terms(leg, tau_max, options, on_stone, x, q, u)
    com_offset = r if options.gravity_moment else None
    # eq. 1-3 discretized with this interval's dt (multiple-shooting defect); every foot's input
    # enters (a swinging foot's is bounded to zero)
    g = ca.vertcat(x_next - discrete_step(x, u, pf, dt, params, com_offset), rows)
    lo, hi = np.r_[np.zeros(NX), row_lo], np.r_[np.zeros(NX), row_hi]
    name = f"interval_{LEGS[leg.leg]}" + ("_stone" if on_stone else "")
    fn = ca.Function(name, [x, x_next, pf, q, u, dt, r], [g, cost])
    return fn, lo, hi


def support_function(
    leg: LegKinematics, tau_max: np.ndarray, options: TrajOptOptions, on_stone: bool = False
) -> tuple[ca.Function, np.ndarray, np.ndarray]:
    """Per double-support interval, the second foot ``leg.leg`` in support: (x, q, u) -> (rows,
    cost) and the rows' bounds (lo, hi): its contact rows (``N_ROWS``) and its leg's joint torques
    (5) within ``tau_max``, as :func:`interval_function` has them for the stance foot."""
    x, q, u = ca.SX.sym("x", NX), ca.SX.sym("q", 10), ca.SX.sym("u", NU)
    rows, cost, lo, hi = _support_terms(leg, tau_max, options, on_stone, x, q, u)
    name = f"support_{LEGS[leg.leg]}" + ("_stone" if on_stone else "")
    return ca.Function(name, [x, q, u], [rows, cost]), lo, hi


def knot_block(knot: ca.Function) -> ca.Function:
    """Block of a knot: z = [x, p_feet, q], params [y_ref, z_ref, v_ref] -> (kinematics rows, cost)."""
    z, p = ca.SX.sym("z", NX + 16), ca.SX.sym("p", 3)
    g, cost, _, _ = knot(z[:NX], z[NX : NX + 6], z[NX + 6 :], p[0], p[1], p[2])
    return ca.Function("knot_block", [z, p], [g, cost])


def interval_block(fn: ca.Function, knot: ca.Function, gravity_moment: bool) -> ca.Function:
    """Block of an interval: z = [x, x_next, p_feet, q, u, dt], no params -> (rows, cost); the
    whole CoM's offset (used only with ``gravity_moment``) from the knot's kinematics."""
    z, p = ca.SX.sym("z", 2 * NX + 16 + NU + 1), ca.SX.sym("p", 0)
    x, x_next, pf, q = z[:NX], z[NX : 2 * NX], z[2 * NX : 2 * NX + 6], z[2 * NX + 6 : 2 * NX + 16]
    u, dt = z[2 * NX + 16 : 2 * NX + 16 + NU], z[-1]
    r = knot(x, pf, q, 0.0, 0.0, 0.0)[3] if gravity_moment else ca.SX.zeros(3)
    g, cost = fn(x, x_next, pf, q, u, dt, r)
    return ca.Function(f"{fn.name()}_block", [z, p], [g, cost])


def support_block(fn: ca.Function) -> ca.Function:
    """Block of a second supporting foot: z = [x, q, u], no params -> (rows, cost)."""
    z, p = ca.SX.sym("z", NX + 10 + NU), ca.SX.sym("p", 0)
    rows, cost = fn(z[:NX], z[NX : NX + 10], z[NX + 10 :])
    return ca.Function(f"{fn.name()}_block", [z, p], [rows, cost])


def period_block(weight: float) -> ca.Function:
    """Block of two consecutive steps: z = [dt_prev, dt], params [K_prev, K] -> (no rows, the cost
    of the period's change)."""
    z, p = ca.SX.sym("z", 2), ca.SX.sym("p", 2)
    cost = weight * ((p[1] * z[1] - p[0] * z[0]) / KNOTS_PER_STEP) ** 2
    return ca.Function("period_block", [z, p], [ca.SX(0, 1), cost])


def policy_block(knot: ca.Function) -> ca.Function:
    """Block of eq. 6g at a touchdown: z = [stance foot (x, y), x, q, dt of the stance step],
    params [knots of the foot's contact (its step's and the next step's double support), stance
    leg] -> (residual p_foot - p_hip - T/2 v (2), no cost), T = those knots times the dt."""
    z, p = ca.SX.sym("z", 2 + NX + 10 + 1), ca.SX.sym("p", 2)
    x, q, dt = z[2 : 2 + NX], z[2 + NX : 2 + NX + 10], z[-1]
    hips = knot(x, ca.SX.zeros(6), q, 0.0, 0.0, 0.0)[2]
    p_hip = (1 - p[1]) * hips[0:2] + p[1] * hips[3:5]  # the stance leg's (p[1] is 0 or 1)
    t_stance = p[0] * dt
    return ca.Function("policy_block", [z, p], [z[0:2] - p_hip - (t_stance / 2) * x[9:11], ca.SX(1, 1)])
