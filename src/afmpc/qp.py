"""One thin wrapper around two dense QP solvers, shared by the MPC (eq. 8-9d) and the WBC (eq. 12-13).

A problem is ``minimize 1/2 x^T H x + g^T x  s.t.  A x = b,  l <= C x <= u``. :class:`QpSolver`
solves it with the solver its settings name:

* ``daqp`` (the default): DAQP's dual active-set method, solved from scratch every time. It ends on
  the exact optimum of its final active set, so its result depends only on the problem, not on
  earlier solves. Measured on the recorded QPs of a flat and a stepping-stone walk
  (``benchmarks/bench_qp_solvers.py``, interleaved, machine under load): MPC 0.21 ms median vs
  ProxQP's 1.45 ms, WBC 0.031 ms vs 0.062 ms, and closer to a tight reference solve (max |x - x*|
  median 6e-6 vs 3e-3 on the MPC, 2e-11 vs 2e-9 on the WBC). Warm-starting it from the previous
  active set saved nothing there.
* ``proxqp``: ProxQP's dense solver, one warm-started instance per *key* the caller chooses (the
  WBC: stance pattern and size; the MPC: size); an instance is dropped after a failure (so the next
  solve starts cold rather than from a failed iterate).

Either way the solve is timed and the :class:`QpSolution`'s residuals are recomputed from the
problem data, not taken from the solver's scaled internal ones.
"""

from __future__ import annotations

import time
from collections.abc import Hashable
from dataclasses import dataclass

import daqp
import numpy as np

from afmpc import reproducible
from afmpc.errors import ConfigError

reproducible.select_qp_build()  # the portable build, or a warning when another one is loaded
import proxsuite  # noqa: E402

_SOLVED = proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
_WARM_START = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
#: ProxQP's infeasibility thresholds. Its defaults (1e-4) report the MPC's and the WBC's QPs, well
#: posed but badly conditioned (the MPC's input weight R = 1e-6), as primal infeasible after a few
#: iterations; 1e-9 lets it converge on them.
EPS_INFEASIBLE = 1e-9
SOLVERS = ("daqp", "proxqp")
#: DAQP's sense flags: an equality row, and its exit flags by name.
_DAQP_EQUALITY = 5
_DAQP_STATUS = {
    1: "DAQP_OPTIMAL", 2: "DAQP_SOFT_OPTIMAL", -1: "DAQP_INFEASIBLE", -2: "DAQP_CYCLING",
    -3: "DAQP_UNBOUNDED", -4: "DAQP_ITERLIMIT", -5: "DAQP_NONCONVEX", -6: "DAQP_OVERDETERMINED_INITIAL",
}


@dataclass(frozen=True)
class QpSettings:
    """Solver settings.

    Attributes:
        eps_abs: absolute tolerance on the primal and dual residuals (units of the rows: N, N m or
            the cost's gradient); the relative tolerance is 0 so that the accuracy does not depend
            on the problem's scale.
        max_iter: iteration limit (a real-time loop cannot wait for a hard problem).
        eps_infeasible: primal and dual infeasibility thresholds (see :data:`EPS_INFEASIBLE`).
        solver: "daqp" or "proxqp" (see the module's docstring). DAQP reads ``eps_abs`` as its
            primal tolerance (a row counts as violated beyond it) and ``max_iter`` as its limit on
            active-set changes; ``eps_infeasible`` is ProxQP's alone.
    """

    eps_abs: float
    max_iter: int
    eps_infeasible: float = EPS_INFEASIBLE
    solver: str = "daqp"

    def __post_init__(self) -> None:
        if not self.eps_abs > 0.0:
            raise ConfigError(f"eps_abs must be > 0, got {self.eps_abs}")
        if self.max_iter < 1:
            raise ConfigError(f"max_iter must be >= 1, got {self.max_iter}")
        if not self.eps_infeasible > 0.0:
            raise ConfigError(f"eps_infeasible must be > 0, got {self.eps_infeasible}")
        if self.solver not in SOLVERS:
            raise ConfigError(f"QP solver must be one of {SOLVERS}, got {self.solver!r}")


# The per-solve containers are plain slotted dataclasses: a frozen one costs ~3 us to create, which
# the WBC would pay twice per 1 kHz tick.
@dataclass(slots=True)
class QpData:
    """The problem as solved: minimize 1/2 x^T H x + g^T x  s.t.  A x = b,  lo <= C x <= hi."""

    H: np.ndarray
    g: np.ndarray
    A: np.ndarray | None
    b: np.ndarray | None
    C: np.ndarray
    lo: np.ndarray
    hi: np.ndarray


@dataclass(slots=True)
class QpSolution:
    """One solve's outcome; its residuals are recomputed from the problem data when read (a 1 kHz
    loop that does not read them does not pay for them).

    Attributes:
        x: the solver's final iterate (n,) (the solution when ``found``).
        y, z: its multipliers of the equality (n_eq,) and inequality (n_in,) rows.
        found: the solver reports the problem solved.
        status: the solver's status name (e.g. ``PROXQP_SOLVED``, ``PROXQP_MAX_ITER_REACHED``).
        iterations: the solver's iteration count.
        solve_ms: set-up (init or warm-started update) plus solve [ms].
        data: the problem.
    """

    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    found: bool
    status: str
    iterations: int
    solve_ms: float
    data: QpData

    @property
    def primal_residual(self) -> float:
        """Max violation of A x = b and lo <= C x <= hi (units of the rows)."""
        d = self.data
        Cx = d.C @ self.x
        primal = max(0.0, float(np.max(Cx - d.hi, initial=0.0)), float(np.max(d.lo - Cx, initial=0.0)))
        if d.A is not None and d.A.shape[0]:
            primal = max(primal, float(np.max(np.abs(d.A @ self.x - d.b))))
        return primal

    @property
    def dual_residual(self) -> float:
        """Max |H x + g + A^T y + C^T z| (stationarity of the Lagrangian)."""
        d = self.data
        grad = d.H @ self.x + d.g + d.C.T @ self.z
        if d.A is not None and d.A.shape[0]:
            grad += d.A.T @ self.y
        return float(np.max(np.abs(grad)))

    @property
    def complementarity(self) -> float:
        """Max |z_i| times the distance of row i to the bound its multiplier's sign acts on (0 at an
        exact optimum). ProxQP stops on the primal and dual residuals alone (its duality-gap check
        is off), so this can exceed them."""
        d = self.data
        Cx = d.C @ self.x
        gap = np.where(self.z > 0.0, d.hi - Cx, Cx - d.lo)
        return float(np.max(np.abs(self.z * gap), where=self.z != 0.0, initial=0.0))


class QpSolver:
    """The settings' solver; with ProxQP, warm-started dense instances, one per caller-chosen key.

    ``max_instances``: how many keys to keep; when a new key would exceed it the oldest instance is
    dropped (None: keep every key). DAQP keeps nothing between solves.
    """

    def __init__(self, settings: QpSettings, max_instances: int | None = None) -> None:
        if max_instances is not None and max_instances < 1:
            raise ConfigError(f"max_instances must be >= 1 or None, got {max_instances}")
        self.settings = settings
        self.max_instances = max_instances
        self._qps: dict[Hashable, tuple[proxsuite.proxqp.dense.QP, tuple[int, int, int]]] = {}
        self._daqp_sense: dict[tuple[int, int], np.ndarray] = {}  # DAQP's row flags per (rows, equalities)

    @property
    def keys(self) -> tuple[Hashable, ...]:
        """The keys that have an instance to warm-start from, oldest first."""
        return tuple(self._qps)

    def reset(self) -> None:
        """Forget every instance (the next solve of each key starts cold)."""
        self._qps.clear()

    def _new(self, key: Hashable, dims: tuple[int, int, int]) -> proxsuite.proxqp.dense.QP:
        if self.max_instances is not None:
            while len(self._qps) >= self.max_instances:
                self._qps.pop(next(iter(self._qps)))
        qp = proxsuite.proxqp.dense.QP(*dims)
        s = qp.settings
        s.eps_abs = self.settings.eps_abs
        s.eps_rel = 0.0
        s.eps_primal_inf = self.settings.eps_infeasible
        s.eps_dual_inf = self.settings.eps_infeasible
        s.max_iter = self.settings.max_iter
        s.verbose = False
        self._qps[key] = (qp, dims)
        return qp

    def solve(
        self,
        key: Hashable,
        H: np.ndarray,
        g: np.ndarray,
        A: np.ndarray | None,
        b: np.ndarray | None,
        C: np.ndarray,
        lo: np.ndarray,
        hi: np.ndarray,
        *,
        same_cost: bool = False,
        stacked: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    ) -> QpSolution:
        """Solve with the instance of ``key``, warm-started from its previous result when it exists
        and has the same dimensions; ``A``, ``b`` None: no equality rows.

        ``same_cost``: H and g equal those of the key's previous solve (the WBC's relaxation cost
        is fixed per stance pattern), so a warm-started update does not re-send them to the solver.
        ``stacked``: the same rows already stacked, ([A; C], [b; hi], [b; lo]), which DAQP takes as
        they are (C-ordered float arrays).
        """
        if self.settings.solver == "daqp":
            return self._solve_daqp(H, g, A, b, C, lo, hi, stacked)
        t0 = time.perf_counter()
        dims = (H.shape[0], 0 if A is None else A.shape[0], C.shape[0])
        entry = self._qps.get(key)
        if entry is None or entry[1] != dims:
            qp = self._new(key, dims)
            qp.init(H, g, A, b, C, lo, hi)
        else:
            qp = entry[0]
            qp.settings.initial_guess = _WARM_START
            if same_cost:
                qp.update(A=A, b=b, C=C, l=lo, u=hi)
            else:
                qp.update(H=H, g=g, A=A, b=b, C=C, l=lo, u=hi)
        qp.solve()
        solve_ms = 1e3 * (time.perf_counter() - t0)
        res = qp.results
        info = res.info
        found = info.status == _SOLVED
        if not found:
            self._qps.pop(key, None)  # the next solve of this key starts cold
        return QpSolution(
            x=np.array(res.x),
            y=np.array(res.y),
            z=np.array(res.z),
            found=found,
            status=info.status.name,
            iterations=int(info.iter),
            solve_ms=solve_ms,
            data=QpData(H, g, A, b, C, lo, hi),
        )

    def _solve_daqp(
        self,
        H: np.ndarray,
        g: np.ndarray,
        A: np.ndarray | None,
        b: np.ndarray | None,
        C: np.ndarray,
        lo: np.ndarray,
        hi: np.ndarray,
        stacked: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    ) -> QpSolution:
        """One cold DAQP solve, the equality rows stacked above the inequalities (``stacked``: as
        :meth:`solve`)."""
        t0 = time.perf_counter()
        n_eq = 0 if A is None else A.shape[0]
        if stacked is not None:
            rows, upper, lower = stacked
        elif n_eq:
            rows, upper, lower = np.concatenate([A, C]), np.concatenate([b, hi]), np.concatenate([b, lo])
        else:
            rows, upper, lower = C, hi, lo
        # DAQP reads the arrays' buffers as C-ordered: a strided view (H[:2, :2]) would be misread
        contiguous = np.ascontiguousarray
        H, g, rows = contiguous(H, float), contiguous(g, float), contiguous(rows, float)
        upper, lower = contiguous(upper, float), contiguous(lower, float)
        sense = self._daqp_sense.get((rows.shape[0], n_eq))
        if sense is None:  # DAQP copies it and never writes it: one per size is enough
            sense = self._daqp_sense[rows.shape[0], n_eq] = np.zeros(rows.shape[0], dtype=np.int32)
            sense[:n_eq] = _DAQP_EQUALITY
        x, _, flag, info = daqp.solve(
            H, g, rows, upper, lower, sense,
            primal_tol=self.settings.eps_abs, iter_limit=self.settings.max_iter,
        )
        solve_ms = 1e3 * (time.perf_counter() - t0)
        lam = np.asarray(info["lam"])
        return QpSolution(
            x=np.asarray(x),
            y=lam[:n_eq],
            z=lam[n_eq:],
            found=flag == 1,
            status=_DAQP_STATUS.get(flag, f"DAQP_EXITFLAG_{flag}"),
            iterations=int(info["iterations"]),
            solve_ms=solve_ms,
            data=QpData(H, g, A, b, C, lo, hi),
        )
