"""Flat-ground walking at several speeds (issue targets: average speed within 5 % of the command).

For each speed, walks 10 s on flat ground in the fixed mode (0.03 s sampling time) under MPC + WBC
and reports success, distance, the average forward CoM speed after the speed-up ramp (0.2 s
settle + 1 s ramp + 0.5 s), its error against the command, the MPC / WBC update times and the
real-time factor, each run in its own process one after the other.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_walking.py [--speeds 0.5 1.0 1.5]
        [--duration 10] [--dt S] [--out out]

Writes ``OUT/bench_walking.json`` and prints a Markdown table.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def _walk(speed: float, duration: float, dt: float | None) -> dict:
    from afmpc.episode import WalkOptions, run_walk

    result, _ = run_walk(None, WalkOptions(mode="fixed", speed_mps=speed, duration_s=duration,
                                               fixed_dt_s=dt))
    summary = result.to_dict()
    summary.pop("touchdowns")
    return summary


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--speeds", type=float, nargs="+", default=[0.5, 1.0, 1.5, 2.0, 2.5],
                   help="commands [m/s]")
    p.add_argument("--duration", type=float, default=10.0, help="simulated time per run [s]")
    p.add_argument("--dt", type=float, default=None,
                   help="MPC sampling time [s] (default: the fixed mode's, 0.225 m steps at the speed)")
    p.add_argument("--out", type=Path, default=Path("out"), help="output folder")
    args = p.parse_args()
    rows = []
    for speed in args.speeds:
        with ProcessPoolExecutor(1) as ex:  # a fresh process per run: no shared warm state
            rows.append(ex.submit(_walk, speed, args.duration, args.dt).result())
    args.out.mkdir(parents=True, exist_ok=True)
    meta = {"date": time.strftime("%Y-%m-%d %H:%M:%S %Z"), "machine": platform.machine()}
    (args.out / "bench_walking.json").write_text(json.dumps({"meta": meta, "runs": rows}, indent=2))
    print("| command [m/s] | success | distance [m] | avg speed [m/s] | error | MPC median / p99 [ms] "
          "| WBC median / p99 [ms] | real-time factor |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        err = (r["avg_speed_mps"] - r["speed_cmd_mps"]) / r["speed_cmd_mps"]
        print(f"| {r['speed_cmd_mps']:.1f} | {r['success']} | {r['distance_m']:.2f} "
              f"| {r['avg_speed_mps']:.3f} | {100 * err:+.1f} % "
              f"| {r['mpc_solve_ms']['median']:.2f} / {r['mpc_solve_ms']['p99']:.2f} "
              f"| {r['wbc_solve_ms']['median']:.3f} / {r['wbc_solve_ms']['p99']:.3f} "
              f"| {r['real_time_factor']:.2f} |")


if __name__ == "__main__":
    main()
