"""QP solvers on the recorded MPC and WBC problems (benchmarks/dump_qps.py), replayed in solve order
with each solver's warm start per key, as the loop would; solve time (set-up + solve, from Python)
and accuracy against a tight ProxQP solve (eps 1e-10) of the same problem.

    OPENBLAS_NUM_THREADS=1 PYTHONPATH=src .venv/bin/python benchmarks/bench_qp_solvers.py out/qps.pkl

Solvers: ``proxqp`` (afmpc.qp.QpSolver, the loop's), ``proxqp-nopre`` (the same, its Ruiz
equilibration kept from the key's first problem instead of recomputed every update), ``daqp``
(dual active set, warm-started from the key's previous active set), ``daqp-cold``, ``piqp``
(dense interior point, cold: it has no warm start). Optional solvers that are not installed are
skipped.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import pickle
import time
from collections.abc import Callable

import numpy as np

from afmpc import qp as qp_module  # afmpc first: it selects ProxQP's portable build
from afmpc.qp import QpSettings, QpSolver

proxsuite = qp_module.proxsuite
SETTINGS = {
    "mpc": QpSettings(eps_abs=1e-7, max_iter=1000, solver="proxqp"),
    "wbc": QpSettings(eps_abs=1e-6, max_iter=200, solver="proxqp"),
}


def _stacked(q: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """[A; C], upper and lower bounds, and the number of equality rows."""
    n_eq = 0 if q["A"] is None else q["A"].shape[0]
    if n_eq:
        upper, lower = np.concatenate([q["b"], q["hi"]]), np.concatenate([q["b"], q["lo"]])
        return np.vstack([q["A"], q["C"]]), upper, lower, n_eq
    return q["C"], q["hi"], q["lo"], 0


def proxqp(owner: str, update_preconditioner: bool = True) -> Callable[[dict], np.ndarray | None]:
    solver = QpSolver(SETTINGS[owner], 1 if owner == "mpc" else None)
    if not update_preconditioner:
        entries: dict = {}

        def solve_nopre(q: dict) -> np.ndarray | None:
            dims = (q["H"].shape[0], 0 if q["A"] is None else q["A"].shape[0], q["C"].shape[0])
            key = (q["key"], dims)
            qp = entries.get(key)
            if qp is None:
                if owner == "mpc":
                    entries.clear()
                qp = entries[key] = solver._new(key, dims)
                qp.init(q["H"], q["g"], q["A"], q["b"], q["C"], q["lo"], q["hi"])
            else:
                qp.settings.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
                qp.update(H=q["H"], g=q["g"], A=q["A"], b=q["b"], C=q["C"], l=q["lo"], u=q["hi"],
                          update_preconditioner=False)
            qp.solve()
            if qp.results.info.status != proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED:
                entries.pop(key)
                return None
            return np.array(qp.results.x)

        return solve_nopre

    def solve(q: dict) -> np.ndarray | None:
        sol = solver.solve(q["key"], q["H"], q["g"], q["A"], q["b"], q["C"], q["lo"], q["hi"],
                           same_cost=q["same_cost"])
        return sol.x if sol.found else None

    return solve


def daqp_solver(owner: str, warm: bool) -> Callable[[dict], np.ndarray | None]:
    import daqp

    active: dict = {}

    def solve(q: dict) -> np.ndarray | None:
        A, hi, lo, n_eq = _stacked(q)
        key = (q["key"], A.shape)
        sense = np.zeros(A.shape[0], dtype=np.int32)
        if warm and key in active:
            sense[:] = active[key]
        sense[:n_eq] = 5
        x, _, flag, info = daqp.solve(q["H"], q["g"], A, hi, lo, sense, primal_tol=SETTINGS[owner].eps_abs)
        if flag < 1:
            active.pop(key, None)
            return None
        active[key] = (np.asarray(info["lam"]) != 0.0).astype(np.int32)
        return np.asarray(x)

    return solve


def piqp_solver(owner: str) -> Callable[[dict], np.ndarray | None]:
    import piqp

    def solve(q: dict) -> np.ndarray | None:
        s = piqp.DenseSolver()
        s.settings.eps_abs = SETTINGS[owner].eps_abs
        s.settings.eps_rel = 0.0
        A, b = (q["A"], q["b"]) if q["A"] is not None else (np.zeros((0, q["H"].shape[0])), np.zeros(0))
        s.setup(q["H"], q["g"], A, b, q["C"], q["lo"], q["hi"])
        status = s.solve()
        return np.array(s.result.x) if status == piqp.PIQP_SOLVED else None

    return solve


def reference(q: dict) -> np.ndarray:
    """A tight solve of the problem alone (cold ProxQP, eps 1e-10)."""
    n_eq = 0 if q["A"] is None else q["A"].shape[0]
    qp = proxsuite.proxqp.dense.QP(q["H"].shape[0], n_eq, q["C"].shape[0])
    qp.settings.eps_abs, qp.settings.eps_rel, qp.settings.max_iter = 1e-10, 0.0, 100000
    qp.settings.eps_primal_inf = qp.settings.eps_dual_inf = 1e-12
    qp.init(q["H"], q["g"], q["A"], q["b"], q["C"], q["lo"], q["hi"])
    qp.solve()
    return np.array(qp.results.x)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("qps")
    p.add_argument("--rounds", type=int, default=3, help="replays of every sequence, interleaved")
    args = p.parse_args()
    with open(args.qps, "rb") as f:
        qps = pickle.load(f)
    makers: dict[str, Callable] = {
        "proxqp": proxqp,
        "proxqp-nopre": lambda o: proxqp(o, update_preconditioner=False),
    }
    try:
        import daqp  # noqa: F401

        makers["daqp"] = lambda o: daqp_solver(o, warm=True)
        makers["daqp-cold"] = lambda o: daqp_solver(o, warm=False)
    except ImportError:
        pass
    try:
        import piqp  # noqa: F401

        makers["piqp"] = piqp_solver
    except ImportError:
        pass
    for owner in ("mpc", "wbc"):
        seqs = {}
        for q in qps:
            if q["owner"] == owner:
                seqs.setdefault(q["walk"], []).append(q)
        refs = {w: [reference(q) for q in s] for w, s in seqs.items()}
        times = {name: [] for name in makers}
        errors = {name: [] for name in makers}
        fails = dict.fromkeys(makers, 0)
        for r in range(args.rounds):
            for name, make in makers.items():  # interleaved: every solver in every round
                for walk, seq in seqs.items():
                    solve = make(owner)
                    for q, x_ref in zip(seq, refs[walk], strict=True):
                        t0 = time.perf_counter()
                        x = solve(q)
                        times[name].append(1e3 * (time.perf_counter() - t0))
                        if r == 0:
                            if x is None:
                                fails[name] += 1
                            else:
                                errors[name].append(float(np.max(np.abs(x - x_ref))))
        n = sum(len(s) for s in seqs.values())
        print(f"\n{owner.upper()}: {n} QPs from {', '.join(seqs)}; {args.rounds} interleaved rounds")
        print("| solver | median ms | p99 ms | max abs(x - x_ref) median / max | failures |")
        print("|---|---|---|---|---|")
        for name in makers:
            t = np.array(times[name])
            e = np.array(errors[name]) if errors[name] else np.array([np.nan])
            print(f"| {name} | {np.median(t):.4f} | {np.percentile(t, 99):.4f} | "
                  f"{np.median(e):.1e} / {e.max():.1e} | {fails[name]} |")


if __name__ == "__main__":
    main()
