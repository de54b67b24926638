"""What a sweep engine costs: start-up and per-task overhead of the local process pool and of Ray.

Runs the same short tasks (fixed mode, ``--duration`` simulated seconds each, so a run is mostly
overhead) on each engine with ``--workers`` workers and reports
the sweep's wall time, the time to the first finished record (start-up: workers spawned, afmpc
and MuJoCo imported, Ray started) and the per-task overhead

    (wall - first) * workers / (tasks - 1) - median run time,

the time a task costs beyond its own run once the engine is up.

    .venv/bin/python benchmarks/bench_engines.py [--tasks 12] [--workers 2] [--duration 0.1] [--out out]

Writes ``OUT/bench_engines.json`` and prints a Markdown table.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
from contextlib import closing
from pathlib import Path

from afmpc.engines import LocalPool, RayEngine
from afmpc.sweep import CourseTask, run_course


def measure(engine, tasks: list[CourseTask], workers: int) -> dict:
    t0 = time.perf_counter()
    finished = []
    with closing(engine.map_unordered(run_course, tasks)) as results:
        for _, record in results:
            finished.append((time.perf_counter() - t0, record["wall_s"]))
    wall = time.perf_counter() - t0
    first = finished[0][0]
    run_s = statistics.median(w for _, w in finished)
    per_task = (wall - first) * workers / (len(tasks) - 1) - run_s
    return {"engine": engine.name, "tasks": len(tasks), "workers": workers, "wall_s": wall,
            "first_result_s": first, "median_run_s": run_s, "overhead_per_task_s": per_task}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--tasks", type=int, default=12)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--duration", type=float, default=0.1, help="simulated time per task [s]")
    p.add_argument("--out", type=Path, default=Path("out"))
    args = p.parse_args()
    tasks = [CourseTask(mode="fixed", seed=i, n_stones=3, duration_s=args.duration, course=i)
             for i in range(args.tasks)]
    rows = []
    for engine in (LocalPool(args.workers), RayEngine(num_cpus=args.workers)):
        rows.append(measure(engine, tasks, args.workers))
    args.out.mkdir(parents=True, exist_ok=True)
    meta = {"machine": platform.processor() or platform.machine(), "date": time.strftime("%Y-%m-%d %H:%M")}
    (args.out / "bench_engines.json").write_text(json.dumps({**meta, "rows": rows}, indent=2))
    print("| engine | tasks | workers | wall | first record | median run | overhead per task |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['engine']} | {r['tasks']} | {r['workers']} | {r['wall_s']:.1f} s | "
              f"{r['first_result_s']:.1f} s | {r['median_run_s']:.2f} s | {r['overhead_per_task_s']:.2f} s |")


if __name__ == "__main__":
    main()
