"""Helpers shared by the commands that run simulations: output folders, JSON, controller options."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import TYPE_CHECKING

from afmpc.cli._common import bounded_float, comma_list
from afmpc.errors import AfmpcError
from afmpc.types import CONTROLLERS

if TYPE_CHECKING:
    from afmpc.controller import ControllerConfig


def add_planner_options(p: argparse.ArgumentParser) -> None:
    """The footstep selection's choices a command exposes (optimized mode)."""
    p.add_argument("--step-to", action=argparse.BooleanOptionalAction, default=True,
                   help="let the planner put both feet on a stepping stone, the second beside the "
                        "first, where a gap would take a step longer than about 0.34 s at the speed "
                        "(two steps of half its period); --no-step-to: one step a stone "
                        "(default: step-to)")


def add_controller_options(p: argparse.ArgumentParser, default: str = "mpc+wbc") -> None:
    p.add_argument("--controller", choices=CONTROLLERS, default=default,
                   help=f"'mpc+wbc': MPC forces mapped to torques by the whole-body QP (the paper's); "
                        f"'mpc': tau = -J^T u, the authors' earlier MPC-only controller (default: {default})")
    p.add_argument("--mpc-inertia", type=_inertia, default=None, metavar="IXX,IYY,IZZ",
                   help="body inertia of the MPC's rigid body in kg m^2 "
                        "(default: the authors' 0.5413,0.52,0.0691, which lumps in the legs)")
    p.add_argument("--step-qp", action=argparse.BooleanOptionalAction, default=True,
                   help="optimized mode: size each step's remaining time and move its foothold by one "
                        "small QP per MPC sample (linear-inverted-pendulum DCM step adaptation, the "
                        "stone's extent as bounds); --no-step-qp: the older step-timing clips and "
                        "foothold slacks instead (default: the QP)")


_inertia = comma_list(
    bounded_float(0.001, 10.0, "--mpc-inertia"), "--mpc-inertia", "three values in kg m^2",
    count=3, unique=False,
)


def controller_config(args: argparse.Namespace, controller: str | None = None) -> ControllerConfig:
    """The controller options of a command's arguments (``controller`` overrides --controller)."""
    from afmpc.factory import controller_config as make_controller_config

    return make_controller_config(controller or args.controller, args.mpc_inertia, args.step_qp)


def out_dir(path: Path) -> Path:
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise AfmpcError(f"cannot create output folder {str(path)!r} ({exc.strerror})") from exc
    return path


def write_json(path: Path, data) -> Path:
    from afmpc.sweep import jsonable

    path.write_text(json.dumps(jsonable(data), indent=2) + "\n")
    return path
