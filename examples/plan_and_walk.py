"""Build a stepping-stone course in code, plan it, walk it in simulation and plot the run.

    python examples/plan_and_walk.py [--out out/examples/plan_and_walk] [--duration S]

Writes course.json, walk.png and summary.json to --out; prints the plan and the outcome.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import afmpc


def build_course() -> afmpc.Terrain:
    """A start platform, four 7 cm stones 0.22-0.27 m apart (one tilted, one rounded), a goal."""
    stones = [afmpc.Stone(x=0.6, top=0.0, size_x=1.6, size_y=1.0, shape="flat")]  # feet at x = 0
    x = 1.4 + 0.035 + 0.15  # the platform's front edge, half a stone, the first gap
    for i, top in enumerate((0.02, -0.01, 0.03, 0.0)):
        if i == 1:
            stones.append(afmpc.Stone(x=x, top=top, size_x=0.07, size_y=0.6, shape="tilted", pitch=0.08))
        elif i == 2:
            stones.append(afmpc.Stone(x=x, top=top, size_x=0.07, size_y=0.6, shape="rounded", radius=0.12))
        else:
            stones.append(afmpc.Stone(x=x, top=top, size_x=0.07, size_y=0.6, shape="flat"))
        x += 0.22 + 0.05 * (i % 2)
    stones.append(afmpc.Stone(x=x + 0.6, top=0.0, size_x=1.2, size_y=1.0, shape="flat"))
    return afmpc.Terrain(tuple(stones))  # checked here: overlapping or impossible stones raise


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out/examples/plan_and_walk"))
    parser.add_argument("--duration", type=float, default=None, help="simulated time limit [s]")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)

    course = build_course()
    course.save(args.out / "course.json")
    plan = afmpc.plan_trajectory(course, afmpc.TrajOptOptions(speed_mps=1.2))
    periods = plan.step_periods
    print(f"plan: {plan.report.status} in {plan.report.solve_time_s:.2f} s, "
          f"{len(periods)} steps of {periods.min():.3f}-{periods.max():.3f} s")

    options = afmpc.WalkOptions(mode="optimized", speed_mps=1.2, duration_s=args.duration)
    result, episode = afmpc.run_walk(course, options, plan=plan)
    summary = result.to_dict()
    afmpc.plot_walk(episode.log, course, args.out / "walk.png",
                    planned={"t": plan.t, "vx": plan.x[:, 9], "footholds": plan.footholds()})
    keep = ("success", "reason", "distance_m", "steps", "stones_reached", "stepping_stones")
    (args.out / "summary.json").write_text(json.dumps({k: summary[k] for k in keep}, indent=2))
    print(f"walk: {summary['reason']} after {summary['distance_m']:.2f} m, stones reached "
          f"{summary['stones_reached']}/{summary['stepping_stones']}; wrote {args.out}")


if __name__ == "__main__":
    main()
