"""The NLP of eq. 4-6 for one gait layout: decision variables, constraints, bounds, IPOPT.

Multiple shooting with CasADi (exact derivatives), solved by IPOPT + MUMPS. The constraints per
knot, per interval and per second supporting foot are the SX functions of
:mod:`afmpc.trajopt.functions`; :class:`TrajOptProblem` maps them over the horizon as blocks of an MX
graph whose derivatives are assembled block by block (:mod:`afmpc.trajopt.blocks`). Everything
that depends on the course (start state, foothold bounds, platform heights) enters as variable
bounds or parameters, so one built problem serves every course with the same layout.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from afmpc.contact import DT_MAX_S, DT_MIN_S
from afmpc.dynamics import NU, NX, OMEGA, P_C, THETA, V_C, SrbParams, force_index, moment_index
from afmpc.errors import ConfigError, SolverError
from afmpc.model import RobotModel
from afmpc.plan import Plan, SolverReport
from afmpc.terrain import Terrain
from afmpc.trajopt.blocks import Block, BlockDerivatives
from afmpc.trajopt.compiled import CompileReport
from afmpc.trajopt.footsteps import FootstepSelection, select_footsteps
from afmpc.trajopt.functions import (
    interval_block,
    interval_function,
    knot_block,
    knot_function,
    period_block,
    policy_block,
    support_block,
    support_function,
)
from afmpc.trajopt.guess import initial_guess
from afmpc.trajopt.options import GaitLayout, TrajOptOptions
from afmpc.trajopt.plan_building import to_plan
from afmpc.trajopt.symbolic import LegKinematics


@dataclass
class _Index:
    """Where each block of the decision vector w lives (all column-major CasADi reshapes)."""

    n_knots: int
    n_steps: int

    def __post_init__(self) -> None:
        n = self.n_knots
        self.x = 0
        self.p_foot = self.x + NX * n
        self.q = self.p_foot + 6 * n
        self.u = self.q + 10 * n
        self.dt = self.u + NU * (n - 1)
        self.size = self.dt + self.n_steps

    def unpack(self, w: np.ndarray) -> dict[str, np.ndarray]:
        n = self.n_knots
        return {
            "x": w[self.x : self.p_foot].reshape(n, NX),
            "p_foot": w[self.p_foot : self.q].reshape(n, 2, 3),
            "q": w[self.q : self.u].reshape(n, 10),
            "u": w[self.u : self.dt].reshape(n - 1, NU),
            "step_dt": w[self.dt : self.size].copy(),
        }

    def pack(self, x, p_foot, q, u, step_dt) -> np.ndarray:
        return np.concatenate(
            [np.ravel(x), np.ravel(p_foot), np.ravel(q), np.ravel(u), np.ravel(step_dt)]
        )


class TrajOptProblem:
    """The NLP for one gait layout and one set of options, built once, solved for many courses.

    Build with ``TrajOptProblem(layout, options, model)``, then :meth:`solve` a course. Course data
    (start state, foothold bounds, platform heights) only sets variable bounds and the initial guess.
    ``model`` None: a new :class:`RobotModel` (share one through :class:`afmpc.trajopt.ProblemCache`).
    """

    def __init__(
        self,
        layout: GaitLayout,
        options: TrajOptOptions | None = None,
        model: RobotModel | None = None,
        params: SrbParams | None = None,
    ) -> None:
        t0 = time.perf_counter()
        self.layout = layout
        self.options = options if options is not None else TrajOptOptions()
        self.model = model if model is not None else RobotModel()
        self.params = params if params is not None else SrbParams(mass_kg=self.model.mass_kg)
        self.legs = (LegKinematics(self.model, 0), LegKinematics(self.model, 1))
        self.n_steps = layout.n_steps
        self.n_knots = layout.n_intervals + 1
        self.index = _Index(self.n_knots, self.n_steps)
        q_pin = self.model.standing_configuration()
        #: Nominal standing foot positions relative to the trunk CoM (2, 3).
        self.model.update(q_pin)
        self.foot_offset = self.model.foot_positions()
        self._build()
        self.build_time_s = time.perf_counter() - t0

    def interval_function(self, s: int, on_stone: bool = False) -> tuple[ca.Function, np.ndarray, np.ndarray]:
        """:func:`interval_function` for stance foot ``s`` with this problem's model and options."""
        tau_max = self.model.tau_max[5 * s : 5 * s + 5]
        return interval_function(self.legs[s], tau_max, self.params, self.options, on_stone)

    # ------------------------------------------------------------------ build
    def _build(self) -> None:
        o, lay = self.options, self.layout
        N, S = lay.n_intervals, self.n_steps
        step_of = lay.interval_steps()
        idx = self.index
        # An MX graph of mapped block calls, with the derivatives assembled block by block
        # (afmpc.trajopt.blocks): on a 6-stone course one SX graph built in 1.9 s (1.1 s of it the
        # Lagrangian Hessian) and solved with 3.8 ms per Hessian evaluation; plain MX built in
        # 0.5 s but IPOPT's MX derivatives took 24 ms per Hessian evaluation.
        w = ca.MX.sym("w", idx.size)
        # parameters: the course's lateral line (the start platform's centre) and, per knot, the
        # nominal CoM height over the stance foot's surface (see ``references``)
        ref = ca.MX.sym("ref", 1 + 2 * (N + 1))
        knots = np.arange(N + 1)
        x_i = idx.x + NX * knots[None, :] + np.arange(NX)[:, None]  # (12, N+1) w index of X[:, k]
        pf_i = idx.p_foot + 6 * knots[None, :] + np.arange(6)[:, None]
        q_i = idx.q + 10 * knots[None, :] + np.arange(10)[:, None]
        u_i = idx.u + NU * knots[None, :-1] + np.arange(NU)[:, None]
        dt_i = idx.dt + np.arange(S)

        g: list = []
        lbg: list[np.ndarray] = []
        ubg: list[np.ndarray] = []

        def add(expr, lo, hi) -> None:
            g.append(expr)
            m = expr.shape[0]
            lbg.append(np.broadcast_to(np.asarray(lo, float), (m,)).copy())
            ubg.append(np.broadcast_to(np.asarray(hi, float), (m,)).copy())

        derivatives = BlockDerivatives(idx.size, w, ref)

        def n_rows() -> int:  # rows of g so far: where the next block's rows start
            return sum(r.size for r in lbg)

        def block(fn, z_index, params) -> tuple[ca.MX, ca.MX]:
            return derivatives.add(Block(fn, z_index, params, n_rows()))

        knot = knot_function(self.legs, o, self.params.mass_kg)
        knot_params = ca.vertcat(ca.repmat(ref[0], 1, N + 1), ref[1 : N + 2].T, ref[N + 2 :].T)
        g_knot, c_knot = block(knot_block(knot), np.vstack([x_i, pf_i, q_i]), knot_params)
        add(g_knot, 0.0, 0.0)
        cost = ca.sum2(c_knot)

        for s, on_stone in ((0, False), (1, False), (0, True), (1, True)):
            cols = np.array([
                k for k in range(N)
                if lay.stance_leg(step_of[k]) == s and (lay.foothold_kind(step_of[k]) == "stone") == on_stone
            ], dtype=int)
            if not cols.size:
                continue
            fn, lo, hi = self.interval_function(s, on_stone)
            z = np.vstack([x_i[:, cols], x_i[:, cols + 1], pf_i[:, cols], q_i[:, cols], u_i[:, cols],
                           dt_i[np.asarray(step_of)[cols]][None, :]])
            g_int, c_int = block(interval_block(fn, knot, o.gravity_moment), z, ca.MX(0, cols.size))
            add(g_int, np.tile(lo, cols.size), np.tile(hi, cols.size))
            cost += ca.sum2(c_int)

        # a double support's second foot (the one that lifts off later in the step, on P_{l-1})
        contact = lay.contact()
        for s, on_stone in ((0, False), (1, False), (0, True), (1, True)):
            cols = np.array([
                k for k, l in enumerate(step_of)
                if contact[k, s] and lay.stance_leg(l) != s
                and (l > 0 and lay.foothold_kind(l - 1) == "stone") == on_stone
            ], dtype=int)
            if not cols.size:
                continue
            fn, lo, hi = support_function(self.legs[s], self.model.tau_max[5 * s : 5 * s + 5], o, on_stone)
            z = np.vstack([x_i[:, cols], q_i[:, cols], u_i[:, cols]])
            g_sup, c_sup = block(support_block(fn), z, ca.MX(0, cols.size))
            add(g_sup, np.tile(lo, cols.size), np.tile(hi, cols.size))
            cost += ca.sum2(c_sup)

        if S > 1:  # the period's change from step to step
            K = np.asarray(lay.knots, float)
            _, c_period = block(
                period_block(o.w_period_change), np.vstack([dt_i[:-1], dt_i[1:]]),
                ca.MX(ca.DM(np.vstack([K[:-1], K[1:]]))),
            )
            cost += ca.sum2(c_period)

        # the stance foot stays put; the other stays put through the double support, then follows
        # a fixed-shape arc from lift-off (knot k0 + D_l) to touchdown: linear rows, built on an SX
        # copy of w for their constant Jacobian
        w_sx = ca.SX.sym("w", idx.size)
        PF = ca.reshape(w_sx[idx.p_foot : idx.q], 6, N + 1)
        linear = []
        for l in range(S):
            s = lay.stance_leg(l)
            sw = 1 - s
            k0, K_l, D_l = lay.step_start(l), lay.knots[l], lay.double_knots(l)
            ks = range(k0 + 1, k0 + K_l + 1)
            linear.append(ca.vec(PF[3 * s : 3 * s + 3, ks] - ca.repmat(PF[3 * s : 3 * s + 3, k0], 1, K_l)))
            p_lo = PF[3 * sw : 3 * sw + 3, k0]
            p_td = PF[3 * sw : 3 * sw + 3, k0 + K_l]
            for j in range(1, D_l + 1):
                linear.append(PF[3 * sw : 3 * sw + 3, k0 + j] - p_lo)
            n_swing = K_l - D_l
            for j in range(1, n_swing):
                r = j / n_swing
                lift = ca.DM([0.0, 0.0, 4 * o.swing_height_m * r * (1 - r)])
                linear.append(PF[3 * sw : 3 * sw + 3, k0 + D_l + j] - ((1 - r) * p_lo + r * p_td + lift))
        linear = ca.vertcat(*linear)
        A = ca.Function("A", [w_sx], [ca.jacobian(linear, w_sx)])(np.zeros(idx.size))
        b = -np.asarray(ca.Function("b", [w_sx], [linear])(np.zeros(idx.size))).ravel()
        add(derivatives.add_linear(n_rows(), A), b, b)

        # eq. 6g at every touchdown (footholds P_l, l >= 1, land at knot K l), on the platforms too,
        # where along x it holds within a band. With the platform footholds left free the optimum
        # walked the run-up with crossed feet on the centre line and put each foot under the body,
        # so that it lifted off 0.3 m behind the hip with the knee straight, where the swing leg
        # cannot follow; held exactly along x, the run-up's speed jumped between two knots.
        touchdowns = np.arange(1, S + 1)
        k_td = np.array([lay.step_start(l) for l in touchdowns])
        leg = np.array([lay.stance_leg(l) for l in touchdowns])
        stance_step = np.minimum(touchdowns, S - 1)
        z = np.vstack([pf_i[3 * leg, k_td], pf_i[3 * leg + 1, k_td], x_i[:, k_td], q_i[:, k_td],
                       dt_i[stance_step][None, :]])
        # T of 6g: the foot's whole contact, its step and the next step's double support (with
        # that step's dt taken as this one's), so that the CoM passes it at mid-contact
        contact_knots = np.array(
            [lay.knots[m] + lay.double_knots(l + 1) for l, m in zip(touchdowns, stance_step, strict=True)]
        )
        params = ca.MX(ca.DM(np.vstack([contact_knots.astype(float), leg])))
        g_policy, _ = block(policy_block(knot), z, params)
        tol = o.platform_policy_tolerance_m
        on_stone = np.array([lay.foothold_kind(l) == "stone" for l in touchdowns])
        # a foot landing beside the stance foot on its stone (step-to) follows 6g sideways only:
        # along x both footholds are the stone's, and 6g at both would stop the body between them
        x_tol = np.where(on_stone, 0.0, tol)
        x_tol[[lay.is_beside(l) for l in touchdowns]] = np.inf
        zero = np.zeros(S)
        add(g_policy, np.column_stack([-x_tol, zero]).ravel(), np.column_stack([x_tol, zero]).ravel())

        self._g_lb = np.concatenate(lbg)
        self._g_ub = np.concatenate(ubg)
        g_all = ca.vertcat(*g)
        nlp = {"x": w, "p": ref, "f": cost, "g": g_all}
        ipopt = {
            "print_level": 0,
            "sb": "yes",
            "linear_solver": "mumps",
            "tol": o.ipopt_tol,
            "constr_viol_tol": o.constr_viol_tol,
            "max_iter": o.max_iter,
            "max_wall_time": o.max_wall_time_s,
            "mu_strategy": "adaptive",
        }
        #: The NLP (MX: x, p, f, g) and IPOPT's derivative functions of it (grad_f, jac_g, hess_lag).
        self.nlp = nlp
        #: How the derivative blocks were made (compiled, loaded from the cache, interpreted).
        self.compile_report = CompileReport()
        self.derivatives = derivatives.functions(cost, g_all, o.compiled_derivatives, self.compile_report)
        opts = {"ipopt": ipopt, "print_time": False, **self.derivatives}
        self.solver = ca.nlpsol("trajopt", "ipopt", nlp, opts)
        self.n_constraints = int(self._g_lb.size)

    # ------------------------------------------------------------------ course-dependent data
    def foothold_bounds(self, terrain: Terrain) -> tuple[np.ndarray, np.ndarray]:
        """Bounds (S + 1, 2, 3) of the footholds P_0..P_S [m]: per foothold, the stance foot's box."""
        o, lay = self.options, self.layout
        S = self.n_steps
        lo = np.zeros((S + 1, 3))
        hi = np.zeros((S + 1, 3))
        for j in range(S + 1):
            stone = terrain.stones[lay.foothold_stone(j)]
            kind = lay.foothold_kind(j)
            if kind == "stone":
                # The line foot reaches 0.08 m ahead of foot_center and 0.04 m behind: centring the
                # foot's middle, not its ankle, on the stone keeps the toe off the next stone.
                lo[j, 0] = hi[j, 0] = stone.x - o.stone_offset_m
            else:
                lo[j, 0], hi[j, 0] = o.limits.foot_range(stone.x_min, stone.x_max, o.foot_margin_m)
            half_y = 0.5 * stone.size_y - o.foot_margin_m
            lo[j, 1], hi[j, 1] = stone.y - half_y, stone.y + half_y
            lo[j, 2] = hi[j, 2] = stone.top
        lo[0, 0] = hi[0, 0] = terrain.start_foot_x  # the initial stance is given
        return lo, hi

    @property
    def com_height_m(self) -> float:
        """Nominal height of the CoM above the soles [m]."""
        return float(-self.foot_offset[:, 2].mean())

    def select(self, terrain: Terrain) -> FootstepSelection:
        """The footstep selection of a (nominal) course; it must give this problem's layout."""
        selection = select_footsteps(terrain, self.options, self.com_height_m)
        if selection.layout != self.layout:
            raise ValueError("the course's footstep selection does not match this problem's layout")
        return selection

    def references(self, terrain: Terrain, selection: FootstepSelection) -> np.ndarray:
        """Cost parameters: [y_ref, z_ref (N+1), v_ref (N+1)]: the course's lateral line, the nominal
        CoM height above the surface of each knot's stance foothold, and the speed profile at the
        knots' estimated times."""
        lay = self.layout
        steps = [*lay.interval_steps(), lay.n_steps]
        z = [terrain.stones[lay.foothold_stone(l)].top + self.com_height_m for l in steps]
        v = selection.profile.speed_at_time(selection.knot_times())
        return np.concatenate([[terrain.start.y], z, v])

    def initial_state(self, terrain: Terrain) -> tuple[np.ndarray, np.ndarray]:
        """Standing at rest: x0 (12,) and the two feet (2, 3) at ``terrain.start_foot_x``."""
        feet = self.foot_offset.copy()
        feet[:, 0] = terrain.start_foot_x
        feet[:, 2] = terrain.start.top
        x0 = np.zeros(NX)
        x0[P_C] = [
            terrain.start_foot_x - self.foot_offset[:, 0].mean(),
            -self.foot_offset[:, 1].mean(),
            terrain.start.top - self.foot_offset[:, 2].mean(),
        ]
        return x0, feet

    def bounds(self, terrain: Terrain, selection: FootstepSelection) -> tuple[np.ndarray, np.ndarray]:
        """Variable bounds (lbx, ubx) for a (nominal) course. The stance foot's input is bounded by
        the contact rows of :func:`interval_function`; the swing foot's is held at zero here."""
        o, lay, idx = self.options, self.layout, self.index
        N, S = lay.n_intervals, self.n_steps
        inf = np.inf
        x_lo = np.full((N + 1, NX), -inf)
        x_hi = np.full((N + 1, NX), inf)
        x_lo[:, THETA], x_hi[:, THETA] = -o.max_angle_rad, o.max_angle_rad
        x0, feet0 = self.initial_state(terrain)
        x_lo[0], x_hi[0] = x0, x0
        # end condition: at the profile's speed (the command), level, not turning, no vertical speed
        v_end = selection.profile.speed_at(float(selection.foothold_x[-1]))
        x_lo[N, V_C][[0, 2]] = x_hi[N, V_C][[0, 2]] = [v_end, 0.0]
        x_lo[N, THETA], x_hi[N, THETA] = 0.0, 0.0
        x_lo[N, OMEGA], x_hi[N, OMEGA] = 0.0, 0.0

        pf_lo = np.full((N + 1, 2, 3), -inf)
        pf_hi = np.full((N + 1, 2, 3), inf)
        P_lo, P_hi = self.foothold_bounds(terrain)
        pf_lo[0], pf_hi[0] = feet0, feet0
        for l in range(1, S + 1):
            n = lay.stance_leg(l)
            pf_lo[lay.step_start(l), n], pf_hi[lay.step_start(l), n] = P_lo[l], P_hi[l]

        q_lo = np.tile(self.model.q_min + o.joint_margin_rad, (N + 1, 1))
        q_hi = np.tile(self.model.q_max - o.joint_margin_rad, (N + 1, 1))

        u_lo = np.zeros((N, NU))
        u_hi = np.zeros((N, NU))
        contact = lay.contact()
        for n in range(2):  # a foot in support is free; a swinging one exerts nothing (eq. 9d)
            for cols in (force_index(n), moment_index(n)):
                u_lo[contact[:, n], cols], u_hi[contact[:, n], cols] = -inf, inf
        dt_lo = np.full(S, DT_MIN_S)
        dt_hi = np.full(S, DT_MAX_S)
        lbx = idx.pack(x_lo, pf_lo, q_lo, u_lo, dt_lo)
        ubx = idx.pack(x_hi, pf_hi, q_hi, u_hi, dt_hi)
        return lbx, ubx

    # ------------------------------------------------------------------ solve
    def solve(
        self, terrain: Terrain, course: Terrain | None = None, selection: FootstepSelection | None = None
    ) -> Plan:
        """Solve for a nominal map ``terrain``; ``course`` (default: ``terrain``) is stored in the
        plan as the terrain file's contents; ``selection`` None: :meth:`select`. Raises
        :class:`SolverError` if IPOPT fails, :class:`afmpc.errors.InfeasiblePlanError` if no
        footstep sequence is feasible."""
        selection = selection if selection is not None else self.select(terrain)
        size = self.options.nominal_stone_size_x_m
        for i, stone in enumerate(terrain.stepping_stones, start=1):
            if abs(stone.size_x - size) > 1e-9:  # the stones' CoP rows were built for that size
                raise ConfigError(
                    f"stone {i}: {stone.size_x:.3f} m long on the planner's map, the problem was "
                    f"built for nominal stones of {size:.3f} m (nominal_stone_size_x_m)"
                )
        lbx, ubx = self.bounds(terrain, selection)
        w0 = np.clip(initial_guess(self, terrain, selection), lbx, ubx)
        t0 = time.perf_counter()
        sol = self.solver(
            x0=w0, p=self.references(terrain, selection), lbx=lbx, ubx=ubx, lbg=self._g_lb,
            ubg=self._g_ub,
        )
        solve_time = time.perf_counter() - t0
        stats = self.solver.stats()
        w = np.asarray(sol["x"]).ravel()
        gval = np.asarray(sol["g"]).ravel()
        viol = max(
            float(np.max(np.maximum(self._g_lb - gval, gval - self._g_ub), initial=0.0)),
            float(np.max(np.maximum(lbx - w, w - ubx), initial=0.0)),
        )
        report = SolverReport(
            solver="ipopt",
            status=str(stats.get("return_status", "unknown")),
            success=bool(stats.get("success", False)),
            iterations=int(stats.get("iter_count", -1)),
            solve_time_s=solve_time,
            build_time_s=self.build_time_s,
            max_violation=viol,
            cost=float(sol["f"]),
            derivatives=self.compile_report.summary,
        )
        if not report.success:
            raise SolverError(
                "ipopt",
                report.status,
                f"{report.iterations} iterations, worst constraint violation {viol:.2e}",
            )
        return to_plan(self, w, course if course is not None else terrain, report, selection)
