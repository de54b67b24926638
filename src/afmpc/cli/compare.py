"""``afmpc compare``: the three walking modes on the same random courses (the paper's Fig. 6 study)."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from afmpc.cli._common import bounded_float, bounded_int, choice, comma_list
from afmpc.cli._runs import (
    add_controller_options,
    add_planner_options,
    add_settings_option,
    out_dir,
    write_json,
)
from afmpc.terrain import MIN_START_LENGTH_M
from afmpc.types import ENGINES, MODES

#: Row labels of the snapshot strip: the paper's cases 1-3, short enough for the row height.
MODE_LABELS = {
    "fixed": "fixed frequency",
    "manual": "adaptive, manual",
    "optimized": "adaptive + optimized",
}


_modes = comma_list(choice(MODES, "--modes"), "--modes", f"a comma-separated list of {', '.join(MODES)}")
_speeds = comma_list(bounded_float(0.1, 2.5, "--speeds"), "--speeds", "comma-separated speeds in m/s")
_platform_range = comma_list(
    bounded_float(MIN_START_LENGTH_M, 10.0, "--platform"), "--platform", "MIN,MAX in m", count=2, unique=False
)


def _platform(text: str) -> tuple[float, float]:
    lo, hi = _platform_range(text)
    if hi < lo:
        raise argparse.ArgumentTypeError(f"--platform needs MIN <= MAX, got {text!r}")
    return lo, hi


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "compare",
        help="walk fixed, manual and optimized gait periods over the same random courses",
        description=(
            "Runs each walking mode on the same random stepping-stone courses, in parallel worker "
            "processes or on a Ray cluster: course i is 'afmpc terrain --seed S+i' with a stone "
            "count drawn from "
            "[--stones-min, --stones-max] by a generator seeded with S. Writes OUTDIR/results.jsonl "
            "(one JSON record per course and mode, appended as each run finishes; running the "
            "command again on the same folder skips the runs already there, so an interrupted "
            "comparison resumes; a record is reused only if it was made by the same afmpc code and "
            "configuration, so after a change the runs are done again), comparison.md "
            "(the table it prints at the end), comparison.json (the same numbers) and comparison.png "
            "(success rate, stones reached, foothold errors). A robot that falls is a result, not "
            "an error: the exit status is 0 unless the input is bad (2)."
        ),
    )
    p.add_argument("--courses", type=bounded_int(1, 10000, "--courses"), default=10, metavar="N",
                   help="number of random courses (default: 10)")
    p.add_argument("--seed", type=bounded_int(0, 2**31 - 1, "--seed"), default=0, metavar="S",
                   help="seed of the first course and of the stone counts (default: 0)")
    p.add_argument("--stones-min", type=bounded_int(1, 30, "--stones-min"), default=6, metavar="N",
                   help="fewest stepping stones of a course (default: 6)")
    p.add_argument("--stones-max", type=bounded_int(1, 30, "--stones-max"), default=10, metavar="N",
                   help="most stepping stones of a course (default: 10)")
    p.add_argument("--speed", type=bounded_float(0.1, 2.5, "--speed"), default=1.5, metavar="M/S",
                   help="commanded forward speed in m/s (default: 1.5)")
    p.add_argument("--speeds", type=_speeds, default=None, metavar="LIST",
                   help="comma-separated speeds in m/s: every course at each (instead of --speed); one "
                        "table per speed and robustness.png (success rate against speed and start "
                        "platform length)")
    p.add_argument("--platform", type=_platform, default=None, metavar="MIN,MAX",
                   help="start platform length of each course in m, drawn uniformly in [MIN, MAX] per "
                        f"course (at least {MIN_START_LENGTH_M:g}; default: the generator's 1.6 m)")
    p.add_argument("--modes", type=_modes, default=MODES, metavar="LIST",
                   help="comma-separated modes to run: 'fixed' (the same 0.3 s gait cycle every step), "
                        "'manual' (period = gap / speed, step by step), 'optimized' (trajectory "
                        "optimization, then tracking) (default: fixed,manual,optimized)")
    p.add_argument("--duration", type=bounded_float(0.1, 600.0, "--duration"), default=None, metavar="S",
                   help="simulated time limit of each run in s (default: until the robot crosses the "
                        "course or falls, at most 30)")
    p.add_argument("--fixed-dt", type=bounded_float(0.02, 0.05, "--fixed-dt"), default=0.03, metavar="S",
                   help="MPC sampling time of the fixed mode in s: a gait cycle is 10 dt (default: 0.03)")
    add_controller_options(p)
    add_planner_options(p)
    add_settings_option(p)
    p.add_argument("--workers", type=bounded_int(1, 256, "--workers"), default=None, metavar="W",
                   help=f"worker processes running courses in parallel, or the CPUs of the local Ray "
                        f"instance with --engine ray (default: the number of CPUs, here {os.cpu_count()})")
    p.add_argument("--engine", choices=ENGINES, default="local",
                   help="where the runs execute: 'local' (worker processes on this machine) or 'ray' "
                        "(one Ray task per run; on a local Ray instance started for the sweep, or on the "
                        "cluster at --address). Same records, resume and progress bar (default: local)")
    p.add_argument("--address", default=None, metavar="ADDR",
                   help="with --engine ray: the Ray cluster to run on, e.g. 'ray://head:10001', "
                        "'head:6379' or 'auto' (its nodes need afmpc's dependencies installed; this "
                        "afmpc package is shipped to them). Default: start a local Ray instance")
    p.add_argument("--video", action="store_true",
                   help="also draw fig6_strip.png: motion snapshots of every mode on the first course, "
                        "one row per mode (the paper's Fig. 6); reruns that course here")
    p.add_argument("-o", "--output", type=Path, default=Path("out/compare"), metavar="DIR",
                   help="output folder (default: out/compare)")
    p.set_defaults(run=run)
    return p


def run(args: argparse.Namespace) -> int:
    from afmpc.engines import make_engine
    from afmpc.errors import ConfigError
    from afmpc.report import plot_robustness
    from afmpc.sweep import course_tasks, markdown_table, plot_comparison, run_sweep, summarize

    if args.stones_min > args.stones_max:
        raise ConfigError(f"--stones-max must be >= --stones-min = {args.stones_min}, got {args.stones_max}")
    workers = args.workers or os.cpu_count() or 1
    engine = make_engine(args.engine, workers, args.address)
    out = out_dir(args.output)
    speeds = args.speeds or (args.speed,)
    tasks = course_tasks(
        args.courses, args.seed, args.stones_min, args.stones_max, args.modes,
        speeds=speeds, platform_range_m=args.platform, duration_s=args.duration,
        fixed_dt_s=args.fixed_dt, controller=args.controller, mpc_inertia=args.mpc_inertia,
        step_qp=args.step_qp, step_to=args.step_to, settings=tuple(args.settings),
    )
    _check_settings(tasks)
    records = run_sweep(tasks, workers, out / "results.jsonl", engine=engine)
    platform = ""
    if args.platform is not None:
        platform = f", start platforms {args.platform[0]:g}-{args.platform[1]:g} m"
    steps = ""
    if "optimized" in args.modes:  # the option only acts on the optimized mode
        steps = ", optimized steps by the " + ("step QP" if args.step_qp else "rules (--no-step-qp)")
    settings = "".join(f", {name}={value}" for name, value in args.settings)
    text, by_speed = "", {}
    for v in speeds:
        at_v = [r for r in records if r["speed_cmd_mps"] == v]
        summary = summarize(at_v)
        by_speed[f"{v:g}"] = summary
        text += (f"{args.courses} random courses (seeds {args.seed}..{args.seed + args.courses - 1}, "
                 f"{args.stones_min}-{args.stones_max} stones{platform}) at {v:g} m/s, {args.controller}"
                 f"{steps}{settings}"
                 f"\n\n{markdown_table(summary)}\n")
    (out / "comparison.md").write_text(text, encoding="utf-8")
    report = {
        "courses": args.courses, "seed": args.seed, "platform_m": args.platform, "step_qp": args.step_qp,
        "settings": [list(kv) for kv in args.settings],
    }
    if args.speeds is None:
        report.update(speed_mps=args.speed, modes=by_speed[f"{args.speed:g}"])
    else:
        report["speeds"] = by_speed
    write_json(out / "comparison.json", report)
    plot_comparison(records, out / "comparison.png")
    wrote = ["results.jsonl", "comparison.md", "comparison.json", "comparison.png"]
    if args.speeds is not None or args.platform is not None:
        plot_robustness(records, out / "robustness.png")
        wrote.append("robustness.png")
    if args.video:
        _strip(tasks, out / "fig6_strip.png")
        wrote.append("fig6_strip.png")
    _report_failures(records)
    print(text, end="")
    print(f"wrote {out}/{', '.join(wrote)}")
    return 0


def _check_settings(tasks) -> None:
    """Apply the --set settings to the first task of each mode now, so a wrong name stops the
    sweep before it starts rather than failing every run; planner settings need the optimized mode."""
    from afmpc.errors import ConfigError
    from afmpc.settings import planner_settings, split_settings
    from afmpc.sweep import plan_options, walk_options

    modes = {t.mode for t in tasks}
    planner = planner_settings(split_settings(tasks[0].settings)) if tasks else []
    if planner and "optimized" not in modes:
        raise ConfigError(f"setting '{planner[0][0]}': only the optimized mode plans (--modes)")
    for mode in modes:
        task = next(t for t in tasks if t.mode == mode)
        walk_options(task)
        if mode == "optimized":
            plan_options(task)


def _report_failures(records: list[dict]) -> None:
    """Runs that never walked, so a sweep whose numbers are all '–' says why."""
    from afmpc.report import NOT_WALKED

    for r in records:
        if r.get("outcome") in NOT_WALKED:
            print(f"course {r['course']} (seed {r['seed']}) {r['mode']}: {r['reason']}")


def _strip(tasks, path: Path) -> None:
    """Fig. 6: snapshots of each mode's run on the first course, rerun in this process for the log."""
    from afmpc.scene import build_scene
    from afmpc.sweep import load_course, walk_course
    from afmpc.viz import snapshot_strip

    first = [t for t in tasks if t.course == 0]
    rows, times = {}, []
    for task in first:
        record, episode = walk_course(task, progress=True)
        if episode is None:
            print(f"fig6 strip: no {task.mode} row ({record['reason']})")
            continue
        verdict = "crossed" if record["success"] else "failed"
        rows[f"{MODE_LABELS[task.mode]}\n{verdict}"] = episode.log["qpos"]
        times.append(episode.log["t"])
    if rows:
        snapshot_strip(build_scene(load_course(first[0])), rows, path, times=times)
