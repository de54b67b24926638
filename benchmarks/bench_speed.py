"""Speed of the working tree against a base commit, measured interleaved in one run (issue 13).

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_speed.py [--base HEAD~1] [--rounds 3]
        [--courses 3] [--seed 8000] [--out out/bench]

The base commit's ``src`` is unpacked in a temporary folder (``git archive``); every round runs one
fresh process per tree, base then working tree, so both see the same machine load. Each process
walks 3 s of flat ground (fixed mode, 1.5 m/s) and the optimized mode on ``--courses`` 6-stone
courses from ``--seed`` (plans made in the process, not timed), timing per control tick: the
controller's ``step`` (the tick without physics), the WBC update, the MPC update (build + solve,
ticks that solved it) and its build alone (condensing: the QP's H, g, constraints), MuJoCo's step,
the state read, the fall check and the log; and the closed loop's real-time factor. Then a cold
``afmpc plan`` (a new interpreter, import included) on the first course. The table gives the
median over the rounds of each process's median (p99 for the p99 rows) and the ratio base / work
(> 1: the working tree is faster).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

# One process's measurements, printed as JSON on its last line; only APIs both trees have.
_MEASURE = r"""
import json, sys, time
import numpy as np
from afmpc import controller, mpc, sim
from afmpc.episode import WalkOptions, run_walk
from afmpc.terrain import generate_course
from afmpc.trajopt import TrajOptOptions, plan_trajectory
seed, n_courses = int(sys.argv[1]), int(sys.argv[2])
T = {}
def timed(cls, name, label):
    f = getattr(cls, name)
    def g(*a, **k):
        t0 = time.perf_counter(); r = f(*a, **k); T.setdefault(label, []).append(time.perf_counter() - t0)
        return r
    setattr(cls, name, g)
for cls, name in [(controller.LocomotionController, "step"), (sim.Simulator, "step"),
                  (sim.Simulator, "state"), (sim.Simulator, "fall_reason"), (sim.Logger, "log"),
                  (mpc.Mpc, "build")]:
    timed(cls, name, f"{cls.__name__}.{name}")
out = {}
def walk(label, terrain, options, plan=None):
    T.clear()
    _, ep = run_walk(terrain, options, plan=plan)
    log = ep.log
    ms = {k: 1e3 * np.array(v) for k, v in T.items()}
    mpc_ms = log["mpc_ms"][log["mpc_solved"] > 0]
    parts = {"tick (controller)": ms["LocomotionController.step"], "WBC update": log["wbc_ms"],
             "MPC update": mpc_ms, "MPC build": ms["Mpc.build"], "physics (mj_step)": ms["Simulator.step"],
             "state read": ms["Simulator.state"], "fall check": ms["Simulator.fall_reason"],
             "log": ms["Logger.log"]}
    for k, v in parts.items():
        out[f"{label} {k} median ms"] = float(np.median(v))
        out[f"{label} {k} p99 ms"] = float(np.percentile(v, 99))
    return ep.sim_s, ep.wall_s
s, w = walk("flat", None, WalkOptions(mode="fixed", speed_mps=1.5, duration_s=3.0))
out["flat real-time factor"] = s / w
sim_s = wall_s = 0.0
for i in range(n_courses):
    course = generate_course(seed + i, 6)
    plan = plan_trajectory(course, TrajOptOptions(speed_mps=1.5))
    s, w = walk("courses", course, WalkOptions(mode="optimized", speed_mps=1.5), plan)
    sim_s, wall_s = sim_s + s, wall_s + w
out["courses real-time factor"] = sim_s / wall_s
print(json.dumps(out))
"""


def export_tree(rev: str, dest: Path) -> Path:
    """The source of commit ``rev`` unpacked in ``dest``."""
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "src"], check=True, capture_output=True)
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive.stdout, check=True)
    return dest / "src"


def _env(src: Path) -> dict[str, str]:
    return dict(os.environ, PYTHONPATH=str(src), OPENBLAS_NUM_THREADS="1")


def measure(src: Path, seed: int, courses: int) -> dict[str, float]:
    res = subprocess.run([sys.executable, "-c", _MEASURE, str(seed), str(courses)], env=_env(src),
                         check=True, capture_output=True, text=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def cold_plan(src: Path, course: Path, out: Path) -> float:
    """Wall time [s] of ``afmpc plan COURSE`` in a new interpreter, import included."""
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", "import sys; from afmpc.cli import main; sys.exit(main())",
                    "plan", str(course), "-o", str(out)], env=_env(src), check=True, capture_output=True)
    return time.perf_counter() - t0


def table(runs: dict[str, list[dict[str, float]]], base: str) -> str:
    keys = list(runs["work"][0])
    lines = [f"| measure | base {base} | working tree | base / work |", "|---|---|---|---|"]
    for k in keys:
        b = float(np.median([r[k] for r in runs["base"]]))
        w = float(np.median([r[k] for r in runs["work"]]))
        # a rate is better higher, a time lower: the ratio says how many times faster the tree is
        ratio = w / b if "factor" in k else b / w
        lines.append(f"| {k} | {b:.4g} | {w:.4g} | {ratio:.2f}x |")
    return "\n".join(lines)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--base", default="HEAD~1", help="commit to compare with (default: the previous)")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--courses", type=int, default=3, help="optimized-mode courses per round")
    p.add_argument("--seed", type=int, default=8000)
    p.add_argument("--out", type=Path, default=None, help="folder for bench_speed.json / .md")
    args = p.parse_args()
    base_rev = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", args.base],
                              check=True, capture_output=True, text=True).stdout.strip()
    runs: dict[str, list[dict[str, float]]] = {"base": [], "work": []}
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        trees = {"base": export_tree(args.base, tmp), "work": ROOT / "src"}
        course = tmp / "course.json"
        make_course = ("import sys; from afmpc.terrain import generate_course as g; "
                       "g(int(sys.argv[1]), 6).save(sys.argv[2])")
        subprocess.run([sys.executable, "-c", make_course, str(args.seed), str(course)],
                       env=_env(trees["work"]), check=True)
        for r in range(args.rounds):
            for label, src in trees.items():  # interleaved: base, work, base, work ...
                m = measure(src, args.seed, args.courses)
                m["cold afmpc plan s"] = cold_plan(src, course, tmp / f"plan-{label}-{r}.npz")
                runs[label].append(m)
                print(f"round {r + 1}/{args.rounds} {label}: flat real-time factor "
                      f"{m['flat real-time factor']:.2f}", file=sys.stderr)
    text = (f"bench_speed.py, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, base {base_rev}, "
            f"{args.rounds} interleaved rounds, {args.courses} courses from seed {args.seed}\n\n"
            + table(runs, base_rev))
    print(text)
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "bench_speed.md").write_text(text + "\n")
        (args.out / "bench_speed.json").write_text(json.dumps({"base": base_rev, **runs}, indent=1))


if __name__ == "__main__":
    main()
