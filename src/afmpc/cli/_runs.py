"""Helpers shared by the commands that run simulations: output folders, JSON, controller options."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from afmpc.controller import CONTROLLERS, ControllerConfig
from afmpc.dynamics import SrbParams
from afmpc.errors import AfmpcError
from afmpc.mpc import MpcConfig


def add_controller_options(p: argparse.ArgumentParser, default: str = "mpc+wbc") -> None:
    p.add_argument("--controller", choices=CONTROLLERS, default=default,
                   help=f"'mpc+wbc': MPC forces mapped to torques by the whole-body QP (the paper's); "
                        f"'mpc': tau = -J^T u, the authors' earlier MPC-only controller (default: {default})")
    p.add_argument("--mpc-inertia", type=_inertia, default=None, metavar="IXX,IYY,IZZ",
                   help="body inertia of the MPC's rigid body in kg m^2 "
                        "(default: the authors' 0.5413,0.52,0.0691, which lumps in the legs)")


def _inertia(text: str) -> tuple[float, float, float]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--mpc-inertia needs three numbers, got {text!r}") from None
    if len(values) != 3 or not all(math.isfinite(v) and 0.001 <= v <= 10.0 for v in values):
        raise argparse.ArgumentTypeError(
            f"--mpc-inertia needs three values in [0.001, 10] kg m^2, got {text}"
        )
    return values  # type: ignore[return-value]


def controller_config(args: argparse.Namespace, controller: str | None = None) -> ControllerConfig:
    mpc = MpcConfig()
    if args.mpc_inertia is not None:
        mpc = MpcConfig(srb=SrbParams(inertia_body=np.diag(args.mpc_inertia)))
    return ControllerConfig(controller=controller or args.controller, mpc=mpc)


def out_dir(path: Path) -> Path:
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise AfmpcError(f"cannot create output folder {str(path)!r} ({exc.strerror})") from exc
    return path


def _clean(value):
    """JSON-safe: NaN/inf become null, numpy scalars and arrays become Python values."""
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    if isinstance(value, np.ndarray):
        return _clean(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_json(path: Path, data) -> Path:
    path.write_text(json.dumps(_clean(data), indent=2) + "\n")
    return path
