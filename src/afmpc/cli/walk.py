"""``afmpc walk``: simulate walking on flat ground or a stepping-stone course."""

from __future__ import annotations

import argparse
from pathlib import Path

from afmpc.cli._common import bounded_float, bounded_int
from afmpc.cli._runs import (
    add_controller_options,
    add_planner_options,
    add_settings_option,
    controller_config,
    out_dir,
    write_json,
)
from afmpc.cli._watch import add_watch_options, check_watch_options, write_rerun


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "walk",
        help="walk on flat ground or across stepping stones and report how it went",
        description=(
            "Simulates the biped in MuJoCo under adaptive-frequency MPC + WBC. Writes summary.json "
            "(success, reason, distance, average speed, steps, missed footholds, stones reached, MPC/WBC "
            "solve times, real-time factor, every touchdown), walk.png (velocity vs command, height and "
            "pitch, footholds over the stones, gait periods), velocity.png, the 1 kHz log (log.npz; "
            "'afmpc replay' shows it again), with --video walk.mp4 and with --rerun a Rerun recording; "
            "--viewer shows the run live. Exit status 0 when the run succeeds, 1 when the robot falls "
            "or misses the course, 2 on bad input."
        ),
    )
    where = p.add_mutually_exclusive_group()
    where.add_argument("--terrain", type=Path, metavar="FILE", help="course file (afmpc.terrain version 1)")
    where.add_argument("--flat", action="store_true", help="walk on flat ground (no stones)")
    where.add_argument("--seed", type=bounded_int(0, 2**31 - 1, "--seed"), metavar="S",
                       help="walk a random course generated with this seed (see 'afmpc terrain')")
    p.add_argument("--stones", type=bounded_int(1, 30, "--stones"), default=6, metavar="N",
                   help="stepping stones of the random course with --seed (default: 6)")
    p.add_argument("--mode", choices=("fixed", "manual", "optimized"), default=None,
                   help="gait periods: 'fixed' (same period every step), 'manual' (period = gap / speed, "
                        "picked step by step), 'optimized' (trajectory optimization, then tracking). "
                        "Default: optimized on a course, fixed on flat ground")
    p.add_argument("--speed", type=bounded_float(0.1, 2.5, "--speed"), default=1.5, metavar="M/S",
                   help="commanded forward speed in m/s (default: 1.5)")
    p.add_argument("--duration", type=bounded_float(0.1, 600.0, "--duration"), default=None, metavar="S",
                   help="simulated time limit in s (default: 10 on flat ground; on a course until the "
                        "robot crosses it or falls, at most 30)")
    p.add_argument("--fixed-dt", type=bounded_float(0.02, 0.05, "--fixed-dt"), default=None, metavar="S",
                   help="MPC sampling time of the fixed mode in s: a gait cycle is 10 dt (default: "
                        "0.225 m steps, dt = 0.225 / (5 speed) within [0.02, 0.05])")
    p.add_argument("--plan", type=Path, metavar="PLAN.npz",
                   help="optimized mode: track this plan (from 'afmpc plan') instead of solving one")
    add_controller_options(p)
    add_planner_options(p)
    add_settings_option(p)
    p.add_argument("--video", action="store_true", help="also render walk.mp4 (tracking camera, 30 fps)")
    add_watch_options(p, live=True)
    p.add_argument("-o", "--output", type=Path, default=Path("out/walk"), metavar="DIR",
                   help="output folder (default: out/walk)")
    p.set_defaults(run=run)
    return p


def run(args: argparse.Namespace) -> int:
    from contextlib import nullcontext

    import numpy as np

    from afmpc.episode import WalkOptions, run_walk
    from afmpc.errors import ConfigError
    from afmpc.settings import apply_walk_settings, planner_settings, split_settings
    from afmpc.terrain import Terrain, default_course, generate_course

    check_watch_options(args)
    if args.flat:
        terrain, label = None, "flat ground"
    elif args.terrain is not None:
        terrain, label = Terrain.load(args.terrain), str(args.terrain)
    elif args.seed is not None:
        terrain, label = generate_course(args.seed, args.stones), f"random course seed {args.seed}"
    else:
        terrain, label = default_course(), "built-in default course"
    mode = args.mode or ("fixed" if terrain is None else "optimized")
    duration = args.duration if args.duration is not None else (10.0 if terrain is None else None)
    options = apply_walk_settings(
        WalkOptions(
            mode=mode, speed_mps=args.speed, duration_s=duration, fixed_dt_s=args.fixed_dt,
            controller=controller_config(args),
        ),
        args.settings,
    )
    groups = split_settings(args.settings)
    planner = planner_settings(groups)
    if planner and (mode != "optimized" or args.plan is not None):
        why = f"the {mode} mode makes no plan"
        if args.plan is not None:
            why = f"the plan is read from {args.plan}"
        raise ConfigError(f"setting '{planner[0][0]}': {why}")
    out = out_dir(args.output)
    plan = None
    if mode == "optimized":
        plan = _get_plan(args, terrain, out, groups["plan"])
    if args.viewer:
        from afmpc.viewer import live_simulation

        watch = live_simulation(args.slowmo or 1.0)
    else:
        watch = nullcontext()
    with watch as on_step:
        result, ep = run_walk(terrain, options, progress=True, plan=plan, on_step=on_step)
    result.course = label
    summary = result.to_dict()
    summary["settings"] = [list(kv) for kv in args.settings]
    np.savez_compressed(out / "log.npz", **ep.log)
    if terrain is not None:
        terrain.save(out / "course.json")
    write_json(out / "summary.json", summary)
    _plots(ep.log, terrain, plan, out)
    if args.video:
        _video(ep.log, terrain, out)
    _report(summary, label, out)
    if args.rerun:
        print("  " + write_rerun(ep.log, terrain, plan, args.rerun))
    return 0 if summary["success"] else 1


def _get_plan(args, terrain, out: Path, settings: list):
    """The plan to track: --plan's file, or one solved with the planner's ``settings``."""
    from afmpc.plan import Plan
    from afmpc.settings import apply_settings
    from afmpc.trajopt import TrajOptOptions, plan_trajectory

    if args.plan is not None:
        return Plan.load(args.plan)
    options = TrajOptOptions(speed_mps=args.speed, step_to=args.step_to)
    plan = plan_trajectory(terrain, apply_settings(options, settings, "plan."))
    plan.save(out / "plan.npz")
    r = plan.report
    periods = " ".join(f"{T:.3f}" for T in plan.step_periods)
    print(f"plan: {r.status} in {r.solve_time_s:.2f} s ({r.iterations} iterations)")
    print(f"step periods [s]: {periods}")
    return plan


def _planned(plan) -> dict | None:
    if plan is None:
        return None
    return {"t": plan.t, "vx": plan.x[:, 9], "footholds": plan.footholds()}


def _plots(log, terrain, plan, out: Path) -> None:
    from afmpc.viz import plot_velocity, plot_walk

    plot_walk(log, terrain, out / "walk.png", planned=_planned(plan))
    plot_velocity(log, out / "velocity.png", planned=_planned(plan))


def _video(log, terrain, out: Path) -> None:
    from afmpc.factory import flat_terrain
    from afmpc.scene import build_scene
    from afmpc.viz import write_video

    model = build_scene(terrain if terrain is not None else flat_terrain())
    write_video(model, log["qpos"], log["t"], out / "walk.mp4", progress=True)


def _report(summary: dict, label: str, out: Path) -> None:
    verdict = "SUCCESS" if summary["success"] else f"FAILED: {summary['reason']}"
    avg = summary["avg_speed_mps"]
    avg_txt = f"{avg:.2f} m/s" if avg == avg else "n/a"
    print(
        f"{summary['mode']} walk on {label}: {verdict}\n"
        f"  distance {summary['distance_m']:.2f} m in {summary['duration_s']:.2f} s, "
        f"average speed {avg_txt}, "
        f"{summary['steps']} steps, {summary['missed_footholds']} missed footholds, stones reached "
        f"{summary['stones_reached']}/{summary['stepping_stones']}\n"
        f"  MPC {summary['mpc_solve_ms']['median']:.2f} ms (p99 {summary['mpc_solve_ms']['p99']:.2f}), "
        f"WBC {summary['wbc_solve_ms']['median']:.3f} ms (p99 {summary['wbc_solve_ms']['p99']:.3f}), "
        f"real-time factor {summary['real_time_factor']:.2f}\n"
        f"  wrote {out}/summary.json, walk.png, velocity.png, log.npz"
    )
    if "foothold_error_median_m" in summary:
        err = summary["foothold_error_median_m"]
        txt = f"{1e3 * err:.1f} mm" if err == err else "n/a"
        print(f"  planned vs actual footholds on the stones: median |error| {txt}")
