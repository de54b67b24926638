"""Options shared by the commands that show or record a run: --rerun, --viewer, --slowmo."""

from __future__ import annotations

import argparse
from pathlib import Path

from afmpc.cli._common import bounded_float


def add_watch_options(p: argparse.ArgumentParser, live: bool) -> None:
    """--rerun FILE, --viewer and --slowmo K; ``live``: the viewer shows the simulation as it runs."""
    p.add_argument("--rerun", type=Path, metavar="FILE.rrd",
                   help="also write a Rerun recording: robot bodies posed over time, stones, CoM and its "
                        "reference, planned and actual footholds, contact forces as arrows, and the plots "
                        "(velocity, height, pitch, MPC dt, solve times) on one timeline 'sim_time'; open "
                        "it with 'rerun FILE.rrd'")
    what = ("the simulation as it runs, in real time; the window closes when the run ends" if live
            else "the logged run, in real time; close the window to exit")
    p.add_argument("--viewer", action="store_true",
                   help=f"open MuJoCo's interactive viewer (camera tracking the trunk) and show {what} "
                        f"(needs a display, e.g. 'xvfb-run')")
    p.add_argument("--slowmo", type=bounded_float(0.1, 100.0, "--slowmo"), default=None, metavar="K",
                   help="with --viewer: play K times slower than real time (default: 1)")


def check_watch_options(args: argparse.Namespace) -> None:
    """One-line errors for options that need others, and for a viewer without a display, before
    anything runs."""
    from afmpc.errors import ConfigError
    from afmpc.viewer import require_display

    if args.slowmo is not None and not args.viewer:
        raise ConfigError("--slowmo needs --viewer")
    if args.rerun is not None:  # a walk must not simulate for a file it cannot write
        try:
            args.rerun.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ConfigError(f"--rerun: cannot create folder {str(args.rerun.parent)!r} "
                              f"({exc.strerror})") from None
    if args.viewer:
        require_display()


def write_rerun(log, terrain, plan, path: Path) -> str:
    """Write the Rerun recording; returns a one-line report of what it holds."""
    from afmpc.factory import flat_terrain
    from afmpc.recording import recording_contents, write_recording

    write_recording(log, terrain if terrain is not None else flat_terrain(), path, plan=plan)
    contents = recording_contents(path)
    frames = max(c["temporal"] for e, c in contents.items() if e.startswith("world/robot/"))
    return f"wrote {path}: {len(contents)} entities, {frames} frames of the robot"
