"""Adaptive-frequency force-and-moment MPC (paper eq. 8-9d).

A QP over a horizon of ``k`` steps whose sampling times ``dt[0..k-1]`` may all differ: each step's
A[i], B[i] is rebuilt from its own dt and predicted foot positions. The dynamics are condensed
(x = S_x x_0 + S_u U), and eq. 9d (a swing foot exerts nothing) is applied by elimination: the
decision variables are only the stance feet's inputs, 5 per stance foot and step (50 for a walking
horizon of single supports, 100 standing). ``build`` makes the QP (tests inspect it), ``solve``
solves it with the shared :class:`afmpc.qp.QpSolver` (DAQP by default; ProxQP warm-started while
the number of variables stays the same).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from afmpc.contact import N_INPUT, ContactLimits, patch_cop_rows
from afmpc.dynamics import (
    NU,
    NX,
    NX_AUG,
    SrbParams,
    body_constants,
    discrete_horizon_matrices,
    foot_input_index,
    skew,
)
from afmpc.errors import ConfigError, SolverError
from afmpc.model import L_SELECT, N_JOINTS, N_LEG, RobotModel
from afmpc.qp import QpSettings, QpSolver

#: Authors' state weights for [Theta, p_c, omega, pdot_c] (robot.md).
DEFAULT_Q = (850.0, 600.0, 250.0, 300.0, 300.0, 350.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0)


@dataclass(frozen=True)
class MpcConfig:
    """Weights and limits of the MPC.

    Attributes:
        horizon: number of prediction steps k (10 = one two-step gait cycle).
        q_weights: diagonal of Q_i on the 12 physical states (gravity state unweighted). The
            sideways position's 600 at 150 (a line foot cannot push the body sideways in single
            support): 91 of 100 at 0.5 m/s, the same count (decision seeds 9700-9799, single
            supports up to 0.8 s then); not kept.
        r_weight: diagonal of R_i on every input (N^-2, (N m)^-2).
        limits: contact limits of a stance foot.
        srb: the single rigid body the MPC predicts with.
        eps_abs: the QP solver's absolute tolerance.
        max_iter: its iteration limit.
        qp_solver: "daqp" or "proxqp" (:class:`afmpc.qp.QpSettings`).
        compiled: discretize and condense the horizon with the numba kernel
            (:mod:`afmpc.mpc_compiled`, agrees with the NumPy reference to rounding); False: the
            NumPy reference (:func:`afmpc.dynamics.discrete_horizon_matrices`, :func:`condense`).
    """

    horizon: int = 10
    q_weights: tuple[float, ...] = DEFAULT_Q
    r_weight: float = 1e-6
    limits: ContactLimits = field(default_factory=ContactLimits)
    srb: SrbParams = field(default_factory=SrbParams)
    eps_abs: float = 1e-7
    max_iter: int = 1000
    qp_solver: str = "daqp"
    compiled: bool = True

    def __post_init__(self) -> None:
        if not 1 <= self.horizon <= 50:
            raise ConfigError(f"horizon must be in [1, 50], got {self.horizon}")
        if len(self.q_weights) != NX or min(self.q_weights) < 0.0:
            raise ConfigError(f"q_weights needs {NX} non-negative values")
        if self.r_weight <= 0.0:
            raise ConfigError(f"r_weight must be > 0, got {self.r_weight}")
        if not self.eps_abs > 0.0:
            raise ConfigError(f"eps_abs must be > 0, got {self.eps_abs}")
        if self.max_iter < 1:
            raise ConfigError(f"max_iter must be >= 1, got {self.max_iter}")
        _ = self.qp  # checks the solver's name now


    @property
    def qp(self) -> QpSettings:
        """The QP solver's settings."""
        return QpSettings(eps_abs=self.eps_abs, max_iter=self.max_iter, solver=self.qp_solver)


@dataclass(frozen=True)
class Horizon:
    """What the MPC is told about the next k steps (from the gait scheduler or the plan).

    Attributes:
        dt: (k,) sampling time of each step [s], each in [0.02, 0.05] for walking.
        contact: (k, 2) bool, foot n in stance during step i.
        p_feet: (k, 2, 3) predicted contact points during step i [m].
        x_ref: (k, 12) reference for x_{i+1}, the state at the end of step i.
        cop: optional (k, 2, 2) centre-of-pressure range (d_min, d_max) of each foot in each step
            [m] (see :meth:`ContactLimits.rows`); None: the whole foot.
        com_offset: optional (3,) whole-robot CoM relative to p_c [m], world frame, held over the
            horizon: the moment of gravity about p_c (:func:`afmpc.dynamics.gravity_moment`).
        leg_torque: optional joint-torque rows of the stance legs (:class:`LegTorqueRows`).
    """

    dt: np.ndarray
    contact: np.ndarray
    p_feet: np.ndarray
    x_ref: np.ndarray
    cop: np.ndarray | None = None
    com_offset: np.ndarray | None = None
    leg_torque: LegTorqueRows | None = None

    def __post_init__(self) -> None:
        k = len(self.dt)
        shapes = {
            "contact": (k, 2),
            "p_feet": (k, 2, 3),
            "x_ref": (k, NX),
            "cop": (k, 2, 2),
            "com_offset": (3,),
        }
        for name, shape in shapes.items():
            if getattr(self, name) is not None and np.shape(getattr(self, name)) != shape:
                raise ConfigError(f"horizon {name} must have shape {shape}")
        if np.any(np.asarray(self.dt) <= 0.0):
            raise ConfigError("horizon dt must be > 0")
        lt = self.leg_torque
        if lt is not None:
            leg, a = (2, N_LEG), (2, N_LEG, N_INPUT)
            if np.shape(lt.A) != a or np.shape(lt.bias) != leg or np.shape(lt.tau_max) != leg:
                raise ConfigError(f"horizon leg_torque needs A {a}, bias and tau_max {leg}")
            if not all(0 <= s <= k for s in lt.steps):
                raise ConfigError(f"horizon leg_torque steps {lt.steps} must be within 0..{k}")
        for name in ("dt", "p_feet", "x_ref", "cop", "com_offset"):
            value = getattr(self, name)
            if value is not None and not np.all(np.isfinite(value)):
                raise ConfigError(f"horizon {name} is not finite")


@dataclass(frozen=True)
class LegTorqueRows:
    """The stance legs' joint-torque limits as rows on the MPC's inputs (the planner's and the
    WBC's limit, eq. 13c, which the paper's MPC does not have).

    A stance leg's joint torques at its posture now are tau_n = b_n + A_n u_n with A_n = -J_n^T
    (J_n: the foot's 5 contact rows of :meth:`afmpc.model.RobotModel.contact_jacobians` over the
    leg's 5 joints) and b_n the leg's rows of the bias C v + g: eq. 14's leg rows with no
    acceleration (the base's acceleration, which couples in through M, is left out). A foot
    keeps |tau_n| <= tau_max over the steps of the horizon that continue its present stance; a
    foot that lands later in the horizon has no posture yet and no rows.

    Attributes:
        A: (2, 5, 5) each foot's input [F (3), M_y, M_z] to its leg's joint torques [N m].
        bias: (2, 5) the leg's bias torques [N m].
        tau_max: (2, 5) the leg's joint-torque limits [N m].
        steps: (2,) the rows hold at horizon steps i < steps[n] in which foot n is in stance.
    """

    A: np.ndarray
    bias: np.ndarray
    tau_max: np.ndarray
    steps: tuple[int, int]

    @classmethod
    def of(cls, robot: RobotModel, yaw: float, contact: np.ndarray) -> LegTorqueRows:
        """The rows at the robot's present state (``robot`` updated for it) for a horizon's
        ``contact`` (k, 2); ``yaw`` orients the moment axes as the MPC's state does."""
        Jc, h = robot.contact_jacobians(yaw), robot.nonlinear_effects()
        base = h.size - N_JOINTS  # the floating base's velocity dimensions come first
        legs = [slice(base + N_LEG * n, base + N_LEG * (n + 1)) for n in range(2)]
        A = np.stack([-Jc[n][:, legs[n]].T for n in range(2)])
        bias = np.stack([h[legs[n]] for n in range(2)])
        contact = np.asarray(contact, bool)
        # the steps up to the first in which the foot is not in stance (k: none)
        steps = tuple(int(np.argmin(c)) if not c.all() else len(c) for c in contact.T)
        return cls(A, bias, robot.tau_max.reshape(2, N_LEG), steps)

    def rows(self, feet: list[tuple[int, int]], n_z: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(C (m, n_z), lo, hi) over z, whose 5-blocks are the (step, foot) pairs ``feet``."""
        pairs = [(j, n) for j, (i, n) in enumerate(feet) if i < self.steps[n]]
        m = N_LEG * len(pairs)
        C, lo, hi = np.zeros((m, n_z)), np.empty(m), np.empty(m)
        for r, (j, n) in enumerate(pairs):
            rows = slice(N_LEG * r, N_LEG * (r + 1))
            C[rows, N_INPUT * j : N_INPUT * (j + 1)] = self.A[n]
            lo[rows] = -self.tau_max[n] - self.bias[n]
            hi[rows] = self.tau_max[n] - self.bias[n]
        return C, lo, hi


@dataclass
class MpcProblem:
    """The condensed QP: minimize 1/2 z^T H z + g^T z  s.t.  l <= C z <= u.

    z holds the stance inputs only; ``active`` (n_z,) maps them into the stacked inputs U (k*10,).
    Also keeps the prediction X = S_x x_0 + S_u U (X stacks x_1..x_k, 15 each).
    """

    active: np.ndarray
    H: np.ndarray
    g: np.ndarray
    C: np.ndarray
    l: np.ndarray
    u: np.ndarray
    Sx: np.ndarray
    Su: np.ndarray
    x0: np.ndarray
    horizon: Horizon

    def predict(self, U: np.ndarray) -> np.ndarray:
        """Predicted states (k, 15) for stacked inputs U (k*10,)."""
        return (self.Sx @ self.x0 + self.Su @ U).reshape(-1, NX_AUG)

    def inputs(self, z: np.ndarray) -> np.ndarray:
        """Stacked inputs U (k, 10) of a decision vector z, zero for swing feet."""
        U = np.zeros(self.Su.shape[1])
        U[self.active] = z
        return U.reshape(-1, NU)


@dataclass
class MpcSolution:
    """Result of one MPC update."""

    U: np.ndarray  # (k, 10) inputs over the horizon
    X: np.ndarray  # (k, 15) predicted states x_1..x_k
    status: str
    ok: bool
    build_ms: float
    solve_ms: float
    iterations: int

    @property
    def u0(self) -> np.ndarray:
        """The input to apply now (10,)."""
        return self.U[0]


def condense(Ad: np.ndarray, Bd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """S_x (k*15, 15) and S_u (k*15, k*10) with X = S_x x_0 + S_u U (X stacks x_1..x_k).

    Block row i of [S_x | S_u] is [A_i..A_0 | A_i..A_1 B_0, ..., A_i B_{i-1}, B_i, 0, ...]: A_i times
    the block row above on its nonzero columns (one product a step instead of two full-width
    ones; the zero columns to the right stay zero), written in place. Each entry is the same dot
    product as in the plain recursion x_{i+1} = A_i x_i + B_i u_i, so the result is that of
    :func:`condense_reference` to rounding (tests check it): BLAS may round a product of another
    width differently (on this project's first machines it came out bit for bit; OpenBLAS's Haswell
    kernels differ by 1-2 ulp on dense random matrices).
    """
    k = Ad.shape[0]
    M = np.zeros((k * NX_AUG, NX_AUG + k * NU))  # [S_x | S_u]
    np.matmul(Ad[0], np.eye(NX_AUG), out=M[:NX_AUG, :NX_AUG])  # A_0 @ I as the recursion (-0.0 kept)
    M[:NX_AUG, NX_AUG : NX_AUG + NU] = Bd[0]
    for i in range(1, k):
        r0, c1 = i * NX_AUG, NX_AUG + i * NU
        np.matmul(Ad[i], M[r0 - NX_AUG : r0, :c1], out=M[r0 : r0 + NX_AUG, :c1])
        M[r0 : r0 + NX_AUG, c1 : c1 + NU] = Bd[i]
    return np.ascontiguousarray(M[:, :NX_AUG]), np.ascontiguousarray(M[:, NX_AUG:])


def condense_reference(Ad: np.ndarray, Bd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`condense` as the plain recursion over full block rows (the reference of its test)."""
    k = Ad.shape[0]
    Sx = np.empty((k * NX_AUG, NX_AUG))
    Su = np.zeros((k * NX_AUG, k * NU))
    prev_x = np.eye(NX_AUG)
    prev_u = np.zeros((NX_AUG, k * NU))
    for i in range(k):
        rows = slice(i * NX_AUG, (i + 1) * NX_AUG)
        prev_x = Ad[i] @ prev_x
        prev_u = Ad[i] @ prev_u
        prev_u[:, i * NU : (i + 1) * NU] = Bd[i]
        Sx[rows] = prev_x
        Su[rows] = prev_u
    return Sx, Su


class Mpc:
    """Adaptive-frequency MPC: ``solve(x0, horizon)`` once per sampling interval."""

    def __init__(self, config: MpcConfig | None = None) -> None:
        self.config = config if config is not None else MpcConfig()
        self._rows = self.config.limits.rows()
        self._patterns: dict[bytes, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {}
        self._row_lo, self._row_hi = self.config.limits.bounds()
        q_aug = np.concatenate([self.config.q_weights, np.zeros(NX_AUG - NX)])
        self._q_bar = np.tile(q_aug, self.config.horizon)
        # One QP instance, warm-started while the number of variables stays the same; a new size
        # starts cold and replaces it (max_instances=1), as the MPC always did.
        self._solver = QpSolver(self.config.qp, 1)
        self._last: MpcSolution | None = None
        if self.config.compiled:  # numba and the kernel load now, not in the first update
            from afmpc import mpc_compiled

            mpc_compiled.warm_up()

    def _pattern(self, contact: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Decision-variable indices and the constraint block of a contact pattern (cached: a
        walking gait repeats a handful of patterns)."""
        key = contact.tobytes()
        cached = self._patterns.get(key)
        if cached is None:
            k = contact.shape[0]
            feet = [(i, n) for i in range(k) for n in range(2) if contact[i, n]]
            active = np.array([i * NU + j for i, n in feet for j in foot_input_index(n)], dtype=int)
            n_feet = len(feet)
            cached = (
                active,
                np.kron(np.eye(n_feet), self._rows),
                np.tile(self._row_lo, n_feet),
                np.tile(self._row_hi, n_feet),
            )
            self._patterns[key] = cached
        return cached

    def build(self, x0: np.ndarray, horizon: Horizon) -> MpcProblem:
        """Condense the horizon into a QP (no solving)."""
        cfg = self.config
        k = cfg.horizon
        if len(horizon.dt) != k:
            raise ConfigError(f"horizon has {len(horizon.dt)} steps, the MPC expects {k}")
        x0_aug = np.concatenate([x0, cfg.srb.gravity])
        # Linearize each step about the reference (yaw, p_c): the lever arms p_n - p_c.
        x_lin = np.vstack([x0[None], horizon.x_ref[:-1]])
        if cfg.compiled:
            Sx, Su = self._condensed_compiled(x_lin, horizon)
        else:
            Ad, Bd = discrete_horizon_matrices(
                x_lin[:, 2], x_lin[:, 3:6], horizon.p_feet, horizon.dt, cfg.srb, horizon.com_offset
            )
            Sx, Su = condense(Ad, Bd)
        contact = np.asarray(horizon.contact, bool)
        active, C, lo, hi = self._pattern(contact)
        if horizon.cop is not None or horizon.leg_torque is not None:
            stance = list(zip(*np.nonzero(contact), strict=True))  # _pattern's order of z's blocks
        if horizon.cop is not None:
            C = patch_cop_rows(C, [(j, horizon.cop[i, n]) for j, (i, n) in enumerate(stance)])
        if horizon.leg_torque is not None:
            C_tau, lo_tau, hi_tau = horizon.leg_torque.rows(stance, active.size)
            C, lo, hi = np.vstack([C, C_tau]), np.concatenate([lo, lo_tau]), np.concatenate([hi, hi_tau])
        ref = np.concatenate([horizon.x_ref, np.broadcast_to(cfg.srb.gravity, (k, 3))], axis=1)
        if cfg.compiled:
            from afmpc import mpc_compiled  # loaded by __init__

            H, g = mpc_compiled.qp_terms(Sx, Su, x0_aug, ref.ravel(), self._q_bar, active, cfg.r_weight)
        else:
            Sz = Su[:, active]
            QSz = self._q_bar[:, None] * Sz
            H = 2.0 * (Sz.T @ QSz)
            H[np.diag_indices_from(H)] += 2.0 * cfg.r_weight
            g = 2.0 * QSz.T @ (Sx @ x0_aug - ref.ravel())
        return MpcProblem(active=active, H=H, g=g, C=C, l=lo, u=hi, Sx=Sx, Su=Su, x0=x0_aug, horizon=horizon)

    def _condensed_compiled(self, x_lin: np.ndarray, horizon: Horizon) -> tuple[np.ndarray, np.ndarray]:
        """S_x, S_u by the compiled kernel (its arguments contiguous float64, as warmed up)."""
        from afmpc import mpc_compiled  # loaded by __init__

        srb = self.config.srb
        I_inv_body, _ = body_constants(srb)
        offset = horizon.com_offset
        m_skew = np.zeros((3, 3)) if offset is None else srb.mass_kg * skew(np.asarray(offset, float))

        def c(a: np.ndarray) -> np.ndarray:
            return np.ascontiguousarray(a, dtype=float)

        return mpc_compiled.condensed_horizon(
            c(x_lin[:, 2]), c(x_lin[:, 3:6]), c(horizon.p_feet), c(horizon.dt), I_inv_body,
            float(srb.mass_kg), m_skew, L_SELECT,
        )

    def solve(self, x0: np.ndarray, horizon: Horizon) -> MpcSolution:
        """Build and solve; on a solver failure keep the last feasible plan (shifted by one step).

        Raises :class:`SolverError` only when the very first solve fails (nothing to fall back on).
        """
        t0 = time.perf_counter()
        if not np.all(np.isfinite(x0)):
            # A broken state estimate: the solver would iterate to its limit on NaNs; keep the plan.
            return self._keep_last("non-finite state", 0.0, 0.0)
        prob = self.build(x0, horizon)
        t1 = time.perf_counter()
        n = prob.H.shape[0]
        if n == 0:
            raise ConfigError("MPC horizon has no stance foot at any step: nothing to control")
        sol = self._solver.solve(n, prob.H, prob.g, None, None, prob.C, prob.l, prob.u)
        build_ms = 1e3 * (t1 - t0)
        if sol.found:
            U = prob.inputs(sol.x)
            mpc_sol = MpcSolution(
                U=U,
                X=prob.predict(U.ravel()),
                status=sol.status,
                ok=True,
                build_ms=build_ms,
                solve_ms=sol.solve_ms,
                iterations=sol.iterations,
            )
            self._last = mpc_sol
            return mpc_sol
        return self._keep_last(sol.status, build_ms, sol.solve_ms)

    def _keep_last(self, status: str, build_ms: float, solve_ms: float) -> MpcSolution:
        """The last feasible plan shifted by one step, reported as not ok (status says why)."""
        if self._last is None:
            solver = f"{self.config.qp_solver} (MPC)"
            raise SolverError(solver, status, "first solve, no earlier plan to keep")
        # Keep the last feasible plan: drop its first step, repeat its last one.
        last = self._last
        U = np.vstack([last.U[1:], last.U[-1:]])
        X = np.vstack([last.X[1:], last.X[-1:]])
        self._last = MpcSolution(U, X, last.status, True, last.build_ms, last.solve_ms, 0)
        self._solver.reset()  # re-initialize next time rather than warm-start from a failed state
        return MpcSolution(U, X, status, False, build_ms, solve_ms, 0)
