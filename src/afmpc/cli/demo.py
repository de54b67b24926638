"""``afmpc demo``: what ``make demo`` runs, the paper's approach on the built-in course."""

from __future__ import annotations

import argparse
from pathlib import Path

from afmpc.cli import walk

DEMO_SPEED_MPS = 1.5  # the paper's walking speed over the stepping stones


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "demo",
        help="the optimized walk over the built-in stepping-stone course at 1.5 m/s, with plots and video",
        description=(
            "Plans the built-in course (six stepping stones of all three shapes, see 'afmpc terrain') "
            f"and walks it at {DEMO_SPEED_MPS:g} m/s with adaptive-frequency MPC + WBC tracking the plan: "
            "'afmpc walk --mode optimized --video' on the default course. Writes summary.json, walk.png, "
            "velocity.png, plan.npz, plan.png, walk.mp4, log.npz and course.json. Exit status 0 once "
            "the results are written, whether or not the robot crossed (the last line and "
            "summary.json say which); 2 on bad input. 'afmpc walk' itself exits 1 on a failed run."
        ),
    )
    p.add_argument("-o", "--output", type=Path, default=Path("out"), metavar="DIR",
                   help="output folder (default: out)")
    p.set_defaults(run=run)
    return p


def walk_args(output: Path) -> argparse.Namespace:
    """The demo as ``afmpc walk`` arguments, parsed by the walk command's own parser (its defaults)."""
    parser = argparse.ArgumentParser(prog="afmpc")
    walk.add_parser(parser.add_subparsers(dest="command"))
    return parser.parse_args(
        ["walk", "--mode", "optimized", "--speed", str(DEMO_SPEED_MPS), "--video", "-o", str(output)]
    )


def run(args: argparse.Namespace) -> int:
    from afmpc.plan import Plan, plot_plan

    status = walk.run(walk_args(args.output))
    out = args.output
    plot_plan(Plan.load(out / "plan.npz"), out / "plan.png")
    files = ("summary.json", "walk.png", "velocity.png", "plan.npz", "plan.png", "walk.mp4", "log.npz",
             "course.json")
    print(f"demo: wrote to {out}/")
    for name in files:
        print(f"  {out / name}")
    verdict = "the robot crossed the course" if status == 0 else "the robot did NOT cross the course"
    print(f"demo: {verdict} (see {out / 'summary.json'})")
    # A demo that ran to the end is not an error for 'make demo', whatever the robot did.
    return 0
