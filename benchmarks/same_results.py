"""Check that two source trees walk bit-identically: the 1 kHz log (log.npz) and summary.json of
the same runs, made in separate processes with each tree on PYTHONPATH, are compared array by array
(timings excluded: the measured ``mpc_ms``/``wbc_ms`` columns and the summary's solve times and
real-time factor).

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/same_results.py --base HEAD~1 \
        [--runs flat,optimized:3,fixed:3]

Runs: ``flat`` (fixed mode, 1.5 m/s, 3 s of flat ground), ``optimized:SEED`` (optimized mode on the
6-stone course of SEED, one plan made once with the base tree and tracked by both), ``fixed:SEED``
and ``manual:SEED``. Exit status 1 when any array differs.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
TIMING_LOG = {"mpc_ms", "wbc_ms"}
TIMING_SUMMARY = {"mpc_solve_ms", "wbc_solve_ms", "real_time_factor"}

# One run, in a fresh interpreter of whichever tree is on PYTHONPATH.
_RUN = r"""
import json, sys
import numpy as np
from afmpc.episode import WalkOptions, run_walk
from afmpc.terrain import generate_course
kind, out, plan_file = sys.argv[1], sys.argv[2], sys.argv[3]
name, _, seed = kind.partition(":")
plan = None
if name == "flat":
    terrain, opts = None, WalkOptions(mode="fixed", speed_mps=1.5, duration_s=3.0)
else:
    terrain, opts = generate_course(int(seed), 6), WalkOptions(mode=name, speed_mps=1.5)
    if name == "optimized":
        from afmpc.plan import Plan
        plan = Plan.load(plan_file)
summary, ep = run_walk(terrain, opts, plan=plan)
np.savez(out + "/log.npz", **ep.log)
json.dump(summary.to_dict(), open(out + "/summary.json", "w"), default=str)
print(f"{kind}: {summary.reason}, real-time factor {ep.real_time_factor:.2f}")
"""

_PLAN = r"""
import sys
from afmpc.terrain import generate_course
from afmpc.trajopt import TrajOptOptions, plan_trajectory
plan_trajectory(generate_course(int(sys.argv[1]), 6), TrajOptOptions(speed_mps=1.5)).save(sys.argv[2])
"""


def export_tree(rev: str, dest: Path) -> Path:
    """The source of commit ``rev`` unpacked in ``dest`` (no git worktree: nothing to clean up)."""
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "src"], check=True, capture_output=True)
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive.stdout, check=True)
    return dest / "src"


def python_in(src: Path, code: str, *args: str) -> None:
    env = dict(os.environ, PYTHONPATH=str(src), OPENBLAS_NUM_THREADS="1")
    subprocess.run([sys.executable, "-c", code, *args], check=True, env=env)


def differences(a: Path, b: Path) -> list[str]:
    """What differs between the two runs' outputs (empty: bit-identical)."""
    out = []
    la, lb = np.load(a / "log.npz"), np.load(b / "log.npz")
    if set(la.files) != set(lb.files):
        out.append(f"log channels differ: {sorted(set(la.files) ^ set(lb.files))}")
    for k in sorted(set(la.files) & set(lb.files) - TIMING_LOG):
        x, y = la[k], lb[k]
        if x.shape != y.shape or x.dtype != y.dtype:
            out.append(f"log {k}: shape/dtype {x.shape} {x.dtype} vs {y.shape} {y.dtype}")
        elif x.tobytes() != y.tobytes():
            n = int(np.sum(x != y))
            first = int(np.flatnonzero((x != y).reshape(len(x), -1).any(axis=1))[0])
            out.append(f"log {k}: {n} entries differ, first at tick {first}")
    sa, sb = (json.loads((p / "summary.json").read_text()) for p in (a, b))
    for k in sorted(set(sa) | set(sb)):
        # as JSON text: NaN (a run that never left the platform has no speed) equals itself
        if k not in TIMING_SUMMARY and json.dumps(sa.get(k)) != json.dumps(sb.get(k)):
            out.append(f"summary {k}: {sa.get(k)!r:.80} vs {sb.get(k)!r:.80}")
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--base", default="HEAD~1", help="commit to compare the working tree with")
    p.add_argument("--runs", default="flat,optimized:3,fixed:3")
    p.add_argument("--work-src", type=Path, default=ROOT / "src", help="tree to check (default: ./src)")
    args = p.parse_args()
    failed = False
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        base_src = export_tree(args.base, tmp)
        for kind in args.runs.split(","):
            name, _, seed = kind.partition(":")
            plan_file = tmp / f"plan{seed}.npz"
            if name == "optimized" and not plan_file.exists():
                python_in(base_src, _PLAN, seed, str(plan_file))
            dirs = []
            for label, src in (("base", base_src), ("work", args.work_src)):
                d = tmp / f"{label}-{kind.replace(':', '-')}"
                d.mkdir()
                python_in(src, _RUN, kind, str(d), str(plan_file))
                dirs.append(d)
            diff = differences(*dirs)
            failed |= bool(diff)
            print(f"{kind}: " + ("bit-identical" if not diff else "DIFFERS\n  " + "\n  ".join(diff)))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
