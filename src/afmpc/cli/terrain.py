"""``afmpc terrain``: write a random stepping-stone course (or its nominal map) to a terrain file."""

from __future__ import annotations

import os

# The CLI imports this command module first, so setting the offscreen GL backend here puts it in
# place before any command imports mujoco (MUJOCO_GL is read only by the first `import mujoco`).
os.environ.setdefault("MUJOCO_GL", "egl")

import argparse
from pathlib import Path

from afmpc.cli._common import bounded_float, bounded_int, choice, comma_list
from afmpc.errors import ConfigError, TerrainError
from afmpc.terrain import (
    MAX_TILT_RAD,
    MIN_START_LENGTH_M,
    SHAPES,
    START_FOOT_OFFSET_M,
    CourseParams,
    Stone,
    Terrain,
    generate_course,
)

DEFAULT_OUTPUT = "course.json"
MAX_STONES = 50
MAX_SEED = 2**32 - 1
MAX_LENGTH_M = 2.0
MAX_PLATFORM_M = 10.0  # a longer run-up than any speed needs
"""Upper bound of the distance and size options: far beyond the paper's courses, but finite."""

_DEFAULTS = CourseParams()

#: CourseParams fields set by an option, so that their errors can name the option.
_OPTION_OF_FIELD = {
    "distance_min_m": "--gap-min",
    "distance_max_m": "--gap-max",
    "height_perturbation_m": "--height",
    "size_x_min_m": "--size-min",
    "size_x_max_m": "--size-max",
    "tilt_max_rad": "--tilt-max",
}


_shapes = comma_list(choice(SHAPES, "--shapes"), "--shapes", f"a comma-separated list of {', '.join(SHAPES)}")


def add_parser(subparsers) -> argparse.ArgumentParser:
    d = _DEFAULTS
    p = subparsers.add_parser(
        "terrain",
        help="generate a random stepping-stone course file",
        description=(
            "Generate a random stepping-stone course (paper section IV): a start platform, N "
            "stepping stones with random centre distance, size, height and top shape (flat, tilted "
            "or rounded), and a goal platform. The same seed and options always give the same file. "
            "Prints one line per stone and writes the terrain file (afmpc.terrain version 1)."
        ),
    )
    p.add_argument("--seed", type=bounded_int(0, MAX_SEED, "--seed"), default=0,
                   help=f"random seed, 0..{MAX_SEED} (default: 0)")
    p.add_argument("--stones", type=bounded_int(1, MAX_STONES, "--stones"), default=6, metavar="N",
                   help=f"number of stepping stones between the platforms, 1..{MAX_STONES} (default: 6)")
    p.add_argument("-o", "--output", type=Path, default=Path(DEFAULT_OUTPUT), metavar="COURSE.json",
                   help=f"where to write the terrain file (default: {DEFAULT_OUTPUT})")
    p.add_argument("--nominal", action="store_true",
                   help="write the nominal map the planner sees instead: same stone centres, every "
                        "stepping stone flat, at platform height and of uniform size")
    p.add_argument("--gap-min", type=bounded_float(0.01, MAX_LENGTH_M, "--gap-min"),
                   default=d.distance_min_m, metavar="M",
                   help=f"smallest centre-to-centre distance of consecutive stones in m "
                        f"(default: {d.distance_min_m:g})")
    p.add_argument("--gap-max", type=bounded_float(0.01, MAX_LENGTH_M, "--gap-max"),
                   default=d.distance_max_m, metavar="M",
                   help=f"largest centre-to-centre distance in m (default: {d.distance_max_m:g})")
    p.add_argument("--height", type=bounded_float(0.0, 0.5, "--height"),
                   default=d.height_perturbation_m, metavar="M",
                   help=f"stone tops are uniform in platform height ± this, in m "
                        f"(default: {d.height_perturbation_m:g})")
    p.add_argument("--size-min", type=bounded_float(0.01, MAX_LENGTH_M, "--size-min"),
                   default=d.size_x_min_m, metavar="M",
                   help=f"smallest stone length along the walking direction in m "
                        f"(default: {d.size_x_min_m:g})")
    p.add_argument("--size-max", type=bounded_float(0.01, MAX_LENGTH_M, "--size-max"),
                   default=d.size_x_max_m, metavar="M",
                   help=f"largest stone length along the walking direction in m "
                        f"(default: {d.size_x_max_m:g})")
    p.add_argument("--shapes", type=_shapes, default=d.shapes, metavar="LIST",
                   help=f"comma-separated top shapes to draw from: {', '.join(SHAPES)} "
                        f"(default: all)")
    p.add_argument("--platform", type=bounded_float(MIN_START_LENGTH_M, MAX_PLATFORM_M, "--platform"),
                   default=d.start_length_m, metavar="M",
                   help=f"start platform length in m; the feet start {START_FOOT_OFFSET_M:g} m from its rear "
                        f"edge, so the run-up to the first stone is about M - {START_FOOT_OFFSET_M:g} m "
                        f"(at least {MIN_START_LENGTH_M:g}; default: {d.start_length_m:g})")
    p.add_argument("--tilt-max", type=bounded_float(0.0, MAX_TILT_RAD, "--tilt-max"),
                   default=d.tilt_max_rad, metavar="RAD",
                   help=f"tilted stones draw pitch and roll in ± this, in rad, at most {MAX_TILT_RAD:g} "
                        f"(default: {d.tilt_max_rad:g})")
    p.set_defaults(run=run)
    return p


def course_params(args: argparse.Namespace) -> CourseParams:
    """CourseParams from the options; a rounded stone's radius range grows to fit --size-max."""
    radius_min_m = max(_DEFAULTS.radius_min_m, 0.5 * args.size_max)
    return CourseParams(
        distance_min_m=args.gap_min,
        distance_max_m=args.gap_max,
        height_perturbation_m=args.height,
        size_x_min_m=args.size_min,
        size_x_max_m=args.size_max,
        shapes=args.shapes,
        tilt_max_rad=args.tilt_max,
        radius_min_m=radius_min_m,
        radius_max_m=max(_DEFAULTS.radius_max_m, radius_min_m),
        start_length_m=args.platform,
    )


def _shape_detail(stone: Stone) -> str:
    if stone.shape == "tilted":
        return f"pitch {stone.pitch:+.3f} roll {stone.roll:+.3f} rad"
    if stone.shape == "rounded" and stone.radius is not None:
        return f"radius {stone.radius:.3f} m"
    return ""


def stone_table(terrain: Terrain) -> list[str]:
    """One line per stone: index (or platform), centre x, top, size_x [m], shape and its parameters."""
    last = len(terrain.stones) - 1
    lines = [f"{'stone':>5}  {'x [m]':>7}  {'top [m]':>7}  {'size_x [m]':>10}  shape"]
    for i, s in enumerate(terrain.stones):
        name = "start" if i == 0 else "goal" if i == last else str(i)
        lines.append(f"{name:>5}  {s.x:7.3f}  {s.top:+7.3f}  {s.size_x:10.3f}  "
                     f"{s.shape:<7} {_shape_detail(s)}".rstrip())
    return lines


def run(args: argparse.Namespace) -> int:
    for low, high in (("gap_min", "gap_max"), ("size_min", "size_max")):
        if getattr(args, high) < getattr(args, low):
            raise ConfigError(f"--{high.replace('_', '-')} must be >= --{low.replace('_', '-')} "
                              f"= {getattr(args, low):g} (got {getattr(args, high):g})")
    try:
        params = course_params(args)
    except ConfigError as exc:
        message = str(exc).removeprefix("CourseParams: ")
        for name, option in _OPTION_OF_FIELD.items():
            message = message.replace(f"'{name}'", option).replace(name, option)
        raise ConfigError(message) from exc
    terrain = generate_course(args.seed, args.stones, params)
    if args.nominal:
        terrain = terrain.nominal()
    try:
        terrain.save(args.output)
    except OSError as exc:
        raise TerrainError(f"cannot write {str(args.output)!r} ({exc.strerror or exc})") from exc
    for line in stone_table(terrain):
        print(line)
    kind = "nominal map" if args.nominal else "course"
    length_m = terrain.goal.x_min - terrain.start.x_max
    print(f"wrote {args.output}: {kind}, seed {args.seed}, {len(terrain.stepping_stones)} stepping "
          f"stones over {length_m:.2f} m")
    return 0
