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


def add_settings_option(
    p: argparse.ArgumentParser, planner_only: bool = False, controller_only: bool = False
) -> None:
    """``--set NAME=VALUE`` (repeatable): any field of the options by name (:mod:`afmpc.settings`)."""
    if controller_only:
        text = ("set a field of the controller's options by name, e.g. --set wbc.kp_pos=100,100,200 "
                "or --set limits.mu=0.4 (the MPC's and the WBC's) (repeatable; the names of "
                "afmpc.controller_config.ControllerConfig, as in afmpc walk --help)")
    elif planner_only:
        text = ("set a field of the planner's options by name, e.g. --set plan.w_speed=20, or its "
                "contact limits as limits.FIELD, e.g. --set limits.toe_m=0.07 (repeatable; the names "
                "of afmpc.trajopt.TrajOptOptions; --mu, --runup-steps, --goal-steps and --max-iter "
                "are set by their options)")
    else:
        text = ("set any field of the controller's, the run's or the planner's options by name "
                "(repeatable, applied in order): GROUP.FIELD=VALUE for the controller "
                "(afmpc.controller_config.ControllerConfig: mpc, wbc, swing, step_qp, step_timing, tracking, "
                "liftoff_hold, ...; e.g. --set swing.kd_foot=0,1,1 --set mpc.horizon=12), limits.FIELD "
                "for the contact limits the planner, the MPC and the WBC share (--set limits.mu=0.4), "
                "walk.FIELD for the run (afmpc.factory.WalkOptions, e.g. walk.swing_samples=5), "
                "plan.FIELD for the planner (afmpc.trajopt.TrajOptOptions, e.g. plan.w_speed=20). Numbers, "
                "true/false, none, or comma-separated numbers for a tuple; an unknown name or a value "
                "out of range is refused with the reason. The settings are written to the run's "
                "records")
    p.add_argument("--set", dest="settings", action="append", type=_setting, default=[],
                   metavar="NAME=VALUE", help=text)


def _setting(text: str):
    from afmpc.settings import parse_setting

    try:
        return parse_setting(text)
    except AfmpcError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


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
