"""Table I of the paper: solve time of the adaptive-frequency trajectory optimization.

For 4, 5, 6 and 7 stepping stones, plans 30 random courses each (``generate_course(seed, n)``, seeds
0..29, paper ranges) at 1.5 m/s with the default :class:`afmpc.trajopt.TrajOptOptions`, in this one
process, and reports per case the mean / median / max IPOPT solve time, the iterations, how many
converged, and the one-off NLP build time (one NLP per gait layout, reused for the 30 courses).

    .venv/bin/python benchmarks/bench_trajopt.py [--seeds 30] [--stones 4 5 6 7] [--out out]

Writes ``OUT/bench_trajopt.json`` (every course) and ``OUT/bench_trajopt.png`` (solve time per case
against the paper's means) and prints a Markdown table.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
from pathlib import Path

import numpy as np

from afmpc.errors import AfmpcError
from afmpc.terrain import generate_course
from afmpc.trajopt import TrajOptOptions, build_problem, gait_layout, plan_trajectory

#: Table I, AMD Ryzen 5 5600X, CasADi + IPOPT from MATLAB R2021b: mean solve time [s].
PAPER_MEAN_S = {4: 6.72, 5: 7.93, 6: 10.15, 7: 12.23}


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def run_case(n_stones: int, seeds: int, options: TrajOptOptions) -> dict:
    layout = gait_layout(generate_course(0, n_stones).nominal(), options)
    t0 = time.perf_counter()
    problem = build_problem(layout, options)
    build_s = time.perf_counter() - t0
    courses = []
    for seed in range(seeds):
        terrain = generate_course(seed, n_stones)
        t0 = time.perf_counter()
        try:
            plan = plan_trajectory(terrain, options)
        except AfmpcError as exc:
            courses.append({"seed": seed, "converged": False, "error": str(exc),
                            "wall_s": time.perf_counter() - t0})
            continue
        r = plan.report
        courses.append({
            "seed": seed,
            "converged": r.success,
            "status": r.status,
            "iterations": r.iterations,
            "solve_s": r.solve_time_s,
            "wall_s": time.perf_counter() - t0,  # + nominal map, checks, guess, Plan
            "max_violation": r.max_violation,
            "steps": plan.n_steps,
            "intervals": plan.n_intervals,
            "step_period_range_s": [float(plan.step_periods.min()), float(plan.step_periods.max())],
        })
    ok = [c for c in courses if c["converged"]]
    solve = [c["solve_s"] for c in ok]
    return {
        "stones": n_stones,
        "steps": layout.n_steps,
        "intervals": layout.n_intervals,
        "variables": problem.index.size,
        "constraints": problem.n_constraints,
        "build_s": build_s,
        "converged": len(ok),
        "courses": len(courses),
        "mean_s": statistics.fmean(solve) if solve else float("nan"),
        "median_s": statistics.median(solve) if solve else float("nan"),
        "max_s": max(solve) if solve else float("nan"),
        "mean_wall_s": statistics.fmean(c["wall_s"] for c in ok) if ok else float("nan"),
        "mean_iterations": statistics.fmean(c["iterations"] for c in ok) if ok else float("nan"),
        "max_iterations": max((c["iterations"] for c in ok), default=-1),
        "worst_violation": max((c["max_violation"] for c in ok), default=float("nan")),
        "paper_mean_s": PAPER_MEAN_S.get(n_stones),
        "per_course": courses,
    }


def plot(cases: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5), constrained_layout=True)
    stones = [c["stones"] for c in cases]
    data = [[r["solve_s"] for r in c["per_course"] if r["converged"]] for c in cases]
    ax.boxplot(data, positions=stones, widths=0.5)
    ax.plot(stones, [c["mean_s"] for c in cases], "o-", color="tab:blue", label="afmpc mean")
    paper = [PAPER_MEAN_S.get(s, np.nan) for s in stones]
    ax.plot(stones, paper, "s--", color="tab:red", label="paper Table I mean (Ryzen 5 5600X)")
    ax.set_yscale("log")
    ax.set_xlabel("stepping stones")
    ax.set_ylabel("IPOPT solve time [s]")
    ax.set_title("Adaptive-frequency trajectory optimization, 30 random courses per case")
    ax.legend()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=30, help="courses per case (default 30)")
    parser.add_argument("--stones", type=int, nargs="+", default=[4, 5, 6, 7])
    parser.add_argument("--speed", type=float, default=1.5, help="m/s (default 1.5)")
    parser.add_argument("--out", type=Path, default=Path("out"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    options = TrajOptOptions(speed_mps=args.speed)
    cases = []
    for n in args.stones:
        case = run_case(n, args.seeds, options)
        cases.append(case)
        print(f"{n} stones: {case['converged']}/{case['courses']} converged, mean "
              f"{case['mean_s']:.3f} s, median {case['median_s']:.3f} s, max {case['max_s']:.3f} s",
              flush=True)
    meta = {"cpu": cpu_model(), "python": platform.python_version(), "speed_mps": args.speed,
            "seeds": args.seeds, "date": time.strftime("%Y-%m-%d %H:%M:%S %Z")}
    (args.out / "bench_trajopt.json").write_text(json.dumps({"meta": meta, "cases": cases}, indent=1))
    plot(cases, args.out / "bench_trajopt.png")

    print(f"\nmachine: {meta['cpu']}, {meta['date']}\n")
    print("| stones | steps / intervals | variables / constraints | converged | mean [s] | "
          "median [s] | max [s] | mean iterations (max) | NLP build [s] | paper mean [s] |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for c in cases:
        paper = f"{c['paper_mean_s']:.2f}" if c["paper_mean_s"] else "-"
        print(f"| {c['stones']} | {c['steps']} / {c['intervals']} | {c['variables']} / "
              f"{c['constraints']} | {c['converged']}/{c['courses']} | {c['mean_s']:.3f} | "
              f"{c['median_s']:.3f} | {c['max_s']:.3f} | {c['mean_iterations']:.1f} "
              f"({c['max_iterations']}) | {c['build_s']:.2f} | {paper} |")
    # growth: solve time per interval, which is flat when the time grows linearly with N
    per_interval = [c["mean_s"] / c["intervals"] * 1e3 for c in cases]
    print("\nmean solve time per interval [ms]: "
          + ", ".join(f"{c['stones']}: {p:.2f}" for c, p in zip(cases, per_interval, strict=True)))
    print(f"wrote {args.out / 'bench_trajopt.json'} and {args.out / 'bench_trajopt.png'}")
    return 0 if all(c["converged"] == c["courses"] for c in cases) else 1


if __name__ == "__main__":
    raise SystemExit(main())
