"""``afmpc render COURSE.json``: an offscreen image of the robot standing at the start of a course."""

from __future__ import annotations

import os

# MUJOCO_GL is read only by the first `import mujoco` of the process: set it before any afmpc import.
os.environ.setdefault("MUJOCO_GL", "egl")

import argparse
from pathlib import Path

from afmpc.cli._common import bounded_int

DEFAULT_OUTPUT = "scene.png"
CAMERAS = ("side", "track")
DEFAULT_SIZE_PX = (1280, 720)
MIN_SIZE_PX = 16
MAX_SIZE_PX = 4096
"""Largest image side: well within what an EGL offscreen framebuffer allows."""


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "render",
        help="render the robot standing on a course to a PNG",
        description=(
            "Render a course with the robot standing on its start platform (MuJoCo, offscreen), "
            "legs shown, and write a PNG. The 'side' camera is fixed and frames the whole course "
            "from the start feet to the goal platform; 'track' follows the robot from its right."
        ),
    )
    p.add_argument("course", metavar="COURSE.json", type=Path,
                   help="terrain file (afmpc.terrain version 1), e.g. from 'afmpc terrain'")
    p.add_argument("-o", "--output", type=Path, default=Path(DEFAULT_OUTPUT), metavar="PNG",
                   help=f"where to write the image (default: {DEFAULT_OUTPUT})")
    p.add_argument("--camera", choices=CAMERAS, default="side",
                   help="'side': fixed, whole course; 'track': follows the robot (default: side)")
    p.add_argument("--width", type=bounded_int(MIN_SIZE_PX, MAX_SIZE_PX, "--width"),
                   default=DEFAULT_SIZE_PX[0], metavar="PX",
                   help=f"image width in pixels, {MIN_SIZE_PX}..{MAX_SIZE_PX} "
                        f"(default: {DEFAULT_SIZE_PX[0]})")
    p.add_argument("--height", type=bounded_int(MIN_SIZE_PX, MAX_SIZE_PX, "--height"),
                   default=DEFAULT_SIZE_PX[1], metavar="PX",
                   help=f"image height in pixels, {MIN_SIZE_PX}..{MAX_SIZE_PX} "
                        f"(default: {DEFAULT_SIZE_PX[1]})")
    p.set_defaults(run=run)
    return p


def run(args: argparse.Namespace) -> int:
    # imported here so that 'afmpc --help' loads neither MuJoCo nor matplotlib
    from afmpc import viz
    from afmpc.terrain import Terrain

    terrain = Terrain.load(args.course)  # an unreadable file is a TerrainError already
    path = viz.render_png(terrain, args.output, camera=args.camera, width=args.width,
                          height=args.height)
    print(f"wrote {path} ({args.width}x{args.height}, camera {args.camera}, "
          f"{len(terrain.stepping_stones)} stepping stones)")
    return 0
