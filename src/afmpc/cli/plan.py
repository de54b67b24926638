"""``afmpc plan COURSE.json``: the offline adaptive-frequency trajectory optimization of a course."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from afmpc.cli._common import bounded_float, bounded_int
from afmpc.cli._runs import add_planner_options, add_settings_option

DEFAULT_OUTPUT = "plan.npz"


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "plan",
        help="optimize CoM trajectory, footholds and gait periods for a course",
        description=(
            "Kino-dynamic adaptive-frequency trajectory optimization (paper section III-B) of a "
            "stepping-stone course, solved with CasADi + IPOPT on the course's nominal map (stone "
            "centres only). Writes the plan (.npz) that the MPC and whole-body controller track, "
            "and prints the solve time, IPOPT status, step periods and worst constraint violation. "
            "Where a C compiler is installed, the first plan of an option set compiles the NLP's "
            "derivative blocks into ~/.cache/afmpc (a few seconds, once; AFMPC_CACHE_DIR moves it, "
            "CC picks the compiler, --set plan.compiled_derivatives=false keeps CasADi's virtual "
            "machine): the same plan, solved faster."
        ),
    )
    p.add_argument("course", metavar="COURSE.json", type=Path,
                   help="terrain file (afmpc.terrain version 1), e.g. from 'afmpc terrain'")
    p.add_argument("--speed", type=bounded_float(0.1, 3.0, "--speed"), default=1.5,
                   metavar="M/S", help="commanded forward speed in m/s (default: 1.5)")
    p.add_argument("--mu", type=bounded_float(0.05, 2.0, "--mu"), default=None,
                   help="friction coefficient of the contact model: its friction pyramid, shared with "
                        "the MPC and the WBC (default: afmpc.contact.ContactLimits' 0.7, inside the "
                        "simulated contact's friction cone of 1.0)")
    p.add_argument("--runup-steps", type=bounded_int(1, 30, "--runup-steps"), default=None,
                   metavar="N",
                   help="touchdowns on the start platform before the first stone "
                        "(default: automatic from the run-up length, 0.25 m per step)")
    p.add_argument("--goal-steps", type=bounded_int(1, 10, "--goal-steps"), default=4,
                   metavar="N", help="touchdowns on the goal platform (default: 4)")
    p.add_argument("--max-iter", type=bounded_int(1, 10000, "--max-iter"), default=500,
                   metavar="N", help="IPOPT iteration limit (default: 500)")
    add_planner_options(p)
    add_settings_option(p, planner_only=True)
    p.add_argument("-o", "--output", type=Path, default=Path(DEFAULT_OUTPUT), metavar="PLAN.npz",
                   help=f"where to write the plan (default: {DEFAULT_OUTPUT})")
    p.add_argument("--plot", nargs="?", const="", default=None, metavar="PNG",
                   help="also save a figure of the plan (default path: the output with .png)")
    p.set_defaults(run=run)
    return p


def run(args: argparse.Namespace) -> int:
    # imported here so that 'afmpc --help' does not load CasADi
    from afmpc.contact import ContactLimits
    from afmpc.plan import PlanFileError, plot_plan
    from afmpc.settings import apply_settings, only, split_settings
    from afmpc.terrain import Terrain
    from afmpc.trajopt import TrajOptOptions, plan_trajectory

    terrain = Terrain.load(args.course)
    options = TrajOptOptions(
        speed_mps=args.speed,
        limits=ContactLimits() if args.mu is None else ContactLimits(mu=args.mu),
        runup_steps=args.runup_steps,
        goal_steps=args.goal_steps,
        max_iter=args.max_iter,
        step_to=args.step_to,
    )
    own = {"limits.mu": "--mu", "plan.runup_steps": "--runup-steps", "plan.goal_steps": "--goal-steps",
           "plan.max_iter": "--max-iter"}
    groups = only(split_settings(args.settings, own), "plan", "plan")
    plan = plan_trajectory(terrain, apply_settings(options, groups["plan"], "plan."))
    try:
        plan.save(args.output)
    except OSError as exc:
        raise PlanFileError(f"cannot write {str(args.output)!r} ({exc.strerror})") from exc
    r = plan.report
    periods = " ".join(f"{T:.3f}" for T in plan.step_periods)
    print(f"course: {args.course} ({len(terrain.stepping_stones)} stones), speed {args.speed:g} m/s")
    print(f"ipopt: {r.status} in {r.iterations} iterations")
    print(f"solve time: {r.solve_time_s:.3f} s (NLP build {r.build_time_s:.3f} s; {r.derivatives})")
    print(f"step periods [s]: {periods}")
    print(f"knots per step: {' '.join(str(int(n)) for n in plan.step_knots)}")
    double = plan.step_knots - plan.step_swing_knots
    if double.any():
        print(f"double-support knots per step: {' '.join(str(int(n)) for n in double)}")
    print(f"footholds' stones: {' '.join(str(int(i)) for i in plan.step_stone)}")
    where = {0: "by the first stone", -1: "nowhere (the course is too short)"}
    print(f"speed at the first stone {r.first_stone_speed_mps:.3f} m/s; the command is reached "
          f"{where.get(r.full_speed_stone, f'at stone {r.full_speed_stone}')}")
    print(f"worst constraint violation: {r.max_violation:.2e}")
    print(f"duration {plan.duration:.3f} s, mean speed "
          f"{(plan.x[-1, 3] - plan.x[0, 3]) / plan.duration:.3f} m/s, "
          f"{plan.n_steps} steps, {plan.n_intervals} intervals")
    print(f"wrote {args.output}")
    if args.plot is not None:
        png = Path(args.plot) if args.plot else args.output.with_suffix(".png")
        try:
            plot_plan(plan, png)
        except OSError as exc:
            raise PlanFileError(f"cannot write {str(png)!r} ({exc.strerror})") from exc
        print(f"wrote {png}")
    return 0 if np.isfinite(r.max_violation) else 1
