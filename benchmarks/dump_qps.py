"""Record the MPC's and the WBC's real QPs from walks, in solve order, for solver comparisons.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/dump_qps.py --out out/qps.npz [--seed 3]

Walks 3 s of flat ground (fixed mode, 1.5 m/s) and the optimized mode on the 6-stone course of
``--seed``; every ``QpSolver.solve`` call is kept (key, H, g, A, b, C, lo, hi) with the solver
instance it went to (``mpc`` or ``wbc``) and the walk it came from.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import pickle
from pathlib import Path

import numpy as np

from afmpc import qp as qp_module
from afmpc.episode import WalkOptions, run_walk
from afmpc.terrain import generate_course
from afmpc.trajopt import TrajOptOptions, plan_trajectory


def record(walks: dict[str, tuple]) -> list[dict]:
    """Run the walks with QpSolver.solve wrapped; returns the QPs in solve order."""
    qps: list[dict] = []
    solve = qp_module.QpSolver.solve
    current = {"walk": ""}

    def recording(self, key, H, g, A, b, C, lo, hi, *, same_cost=False, stacked=None):
        owner = "wbc" if isinstance(key, tuple) else "mpc"
        data = {k: None if a is None else np.array(a, float) for k, a in
                zip(("H", "g", "A", "b", "C", "lo", "hi"), (H, g, A, b, C, lo, hi), strict=True)}
        qps.append({"walk": current["walk"], "owner": owner, "key": key, "same_cost": same_cost, **data})
        return solve(self, key, H, g, A, b, C, lo, hi, same_cost=same_cost, stacked=stacked)

    qp_module.QpSolver.solve = recording
    try:
        for name, (terrain, options, plan) in walks.items():
            current["walk"] = name
            run_walk(terrain, options, plan=plan)
    finally:
        qp_module.QpSolver.solve = solve
    return qps


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, default=Path("out/qps.pkl"))
    p.add_argument("--seed", type=int, default=3)
    args = p.parse_args()
    course = generate_course(args.seed, 6)
    plan = plan_trajectory(course, TrajOptOptions(speed_mps=1.5))
    qps = record(
        {
            "flat": (None, WalkOptions(mode="fixed", speed_mps=1.5, duration_s=3.0), None),
            f"optimized:{args.seed}": (course, WalkOptions(mode="optimized", speed_mps=1.5), plan),
        }
    )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with open(args.out, "wb") as f:
        pickle.dump(qps, f)
    n_mpc = sum(q["owner"] == "mpc" for q in qps)
    print(f"{len(qps)} QPs ({n_mpc} MPC, {len(qps) - n_mpc} WBC) -> {args.out}")


if __name__ == "__main__":
    main()
