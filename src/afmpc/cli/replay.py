"""``afmpc replay``: show, film or record a logged walk (``log.npz``) without simulating it again."""

from __future__ import annotations

import argparse
from pathlib import Path

from afmpc.cli._watch import add_watch_options, check_watch_options, write_rerun
from afmpc.errors import ConfigError


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "replay",
        help="replay a logged walk in the viewer, as a video or as a Rerun recording",
        description=(
            "Replays the 1 kHz log of a walk (the log.npz 'afmpc walk' writes) through MuJoCo's "
            "kinematics, without simulating again: in the interactive viewer (--viewer), as an MP4 "
            "(--video) or as a Rerun recording (--rerun); any combination, at least one. The course "
            "is the course.json next to the log (a walk on flat ground writes none: then flat "
            "ground), the plan the plan.npz next to it, unless --terrain / --flat / --plan say "
            "otherwise."
        ),
    )
    p.add_argument("log", type=Path, metavar="LOG.npz", help="the log of a walk ('afmpc walk' -> log.npz)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--terrain", type=Path, metavar="FILE",
                       help="the course the run was on (default: course.json next to the log)")
    where.add_argument("--flat", action="store_true", help="the run was on flat ground")
    p.add_argument("--plan", type=Path, metavar="PLAN.npz",
                   help="the plan the run tracked, for its footholds in the Rerun recording "
                        "(default: plan.npz next to the log, if there is one)")
    p.add_argument("--video", type=Path, metavar="FILE.mp4",
                   help="render the run as an MP4 (tracking camera, 30 fps)")
    add_watch_options(p, live=False)
    p.set_defaults(run=run)
    return p


def load_log(path: Path) -> dict:
    """The arrays of a walk's log file, or a one-line error."""
    import zipfile

    import numpy as np

    try:
        with np.load(path) as f:
            log = {k: f[k] for k in f.files}
    except FileNotFoundError:
        raise ConfigError(f"log {str(path)!r} does not exist") from None
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise ConfigError(f"cannot read log {str(path)!r} as a .npz file ({exc})") from None
    for key in ("t", "qpos"):
        if key not in log or len(log[key]) == 0:
            raise ConfigError(f"log {str(path)!r} has no '{key}' channel: is it a walk's log.npz?")
    return log


def run(args: argparse.Namespace) -> int:
    from afmpc.factory import flat_terrain
    from afmpc.plan import Plan
    from afmpc.scene import build_scene
    from afmpc.terrain import Terrain

    if not (args.viewer or args.video or args.rerun):
        raise ConfigError("nothing to do: give --viewer, --video FILE.mp4 and/or --rerun FILE.rrd")
    check_watch_options(args)
    log = load_log(args.log)
    beside = args.log.parent / "course.json"
    if args.flat:
        terrain = None
    elif args.terrain is not None:
        terrain = Terrain.load(args.terrain)
    else:
        terrain = Terrain.load(beside) if beside.exists() else None
    plan_path = args.plan if args.plan is not None else args.log.parent / "plan.npz"
    plan = Plan.load(plan_path) if args.plan is not None or plan_path.exists() else None
    model = build_scene(terrain if terrain is not None else flat_terrain())
    if args.rerun:
        print(write_rerun(log, terrain, plan, args.rerun))
    if args.video:
        from afmpc.viz import write_video

        write_video(model, log["qpos"], log["t"], args.video, progress=True)
        print(f"wrote {args.video}")
    if args.viewer:
        from afmpc.viewer import replay

        shown = replay(model, log["qpos"], log["t"], slowmo=args.slowmo or 1.0)
        print("replayed the whole run" if shown else "viewer closed before the end of the run")
    return 0
