"""Run a small sweep from Python, then read its results file back and summarize it.

    python examples/sweep_from_python.py [--out out/examples/sweep] [--courses N] [--duration S]
        [--engine local|ray]

The sweep resumes: run it twice and the second run only reads results.jsonl.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import afmpc


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out/examples/sweep"))
    parser.add_argument("--courses", type=int, default=2)
    parser.add_argument("--duration", type=float, default=None, help="simulated time limit per run [s]")
    parser.add_argument("--engine", choices=("local", "ray"), default="local")
    args = parser.parse_args()

    tasks = afmpc.course_tasks(args.courses, seed=100, stones_min=3, stones_max=5,
                               modes=("fixed", "optimized"), duration_s=args.duration)
    engine = afmpc.RayEngine(num_cpus=2) if args.engine == "ray" else afmpc.LocalPool(workers=2)
    results = args.out / "results.jsonl"
    records = afmpc.run_sweep(tasks, workers=2, results_path=results, progress=False, engine=engine)
    for r in records:
        print(f"course {r['course']} {r['mode']:9s} {r['reason']:24s} "
              f"stones {r['stones_reached']}/{r['stepping_stones']}")

    # The results file is plain JSON lines: read it back (by task key) and reduce it per mode.
    stored = afmpc.read_results(results)
    assert all(t.key in stored for t in tasks)
    print(afmpc.markdown_table(afmpc.summarize(stored.values())), end="")


if __name__ == "__main__":
    main()
