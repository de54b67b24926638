"""``afmpc height``: double-stance CoM height tracking, MPC-only vs MPC+WBC (paper Fig. 5)."""

from __future__ import annotations

import argparse
from pathlib import Path

from afmpc.cli._common import bounded_float
from afmpc.cli._runs import (
    add_controller_options,
    add_settings_option,
    controller_config,
    out_dir,
    write_json,
)


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "height",
        help="track a sinusoidal CoM height command standing on both feet (Fig. 5)",
        description=(
            "The robot stands on flat ground and tracks z(t) = z0 + A sin(2 pi f t). Writes a plot of "
            "commanded vs actual height, summary.json (RMS and max height error, whether it fell, MPC "
            "and WBC solve times) and the 1 kHz log. --compare runs MPC-only and MPC+WBC and draws both."
        ),
    )
    add_controller_options(p)
    add_settings_option(p, controller_only=True)
    p.add_argument("--compare", action="store_true", help="run both controllers and plot them together")
    p.add_argument("--duration", type=bounded_float(0.5, 120.0, "--duration"), default=6.0, metavar="S",
                   help="simulated time in s (default: 6)")
    p.add_argument("--amplitude", type=bounded_float(0.0, 0.12, "--amplitude"), default=0.05, metavar="M",
                   help="height command amplitude in m (default: 0.05)")
    p.add_argument("--frequency", type=bounded_float(0.05, 5.0, "--frequency"), default=2.0, metavar="HZ",
                   help="height command frequency in Hz (default: 2)")
    p.add_argument("--mpc-dt", type=bounded_float(0.02, 0.05, "--mpc-dt"), default=0.04, metavar="S",
                   help="MPC sampling time in s; the MPC runs at 1/dt Hz (default: 0.04, 25 Hz)")
    p.add_argument("-o", "--output", type=Path, default=Path("out/height"), metavar="DIR",
                   help="output folder (default: out/height)")
    p.set_defaults(run=run)
    return p


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from afmpc.episode import HeightOptions, run_height
    from afmpc.settings import apply_controller_settings, only, split_settings
    from afmpc.viz import plot_height

    groups = only(split_settings(args.settings), "controller", "height")
    out = out_dir(args.output)
    controllers = ["mpc", "mpc+wbc"] if args.compare else [args.controller]
    summaries, logs = {}, {}
    for name in controllers:
        opts = HeightOptions(
            amplitude_m=args.amplitude,
            frequency_hz=args.frequency,
            duration_s=args.duration,
            mpc_dt_s=args.mpc_dt,
            controller=apply_controller_settings(controller_config(args, name), groups["controller"]),
        )
        result, ep = run_height(opts, progress=True)
        summary = result.to_dict()
        summary["settings"] = [list(kv) for kv in args.settings]
        summaries[name] = summary
        logs[{"mpc": "MPC only", "mpc+wbc": "MPC+WBC"}[name]] = ep.log
        tag = name.replace("+", "_")
        np.savez_compressed(out / f"log_{tag}.npz", **ep.log)
        fell = "upright"
        if summary["fell"]:
            fell = f"FELL at {summary['duration_s']:.2f} s ({summary['reason']})"
        print(
            f"{name:8s} rms {_mm(summary['rms_height_error_m'])}, max "
            f"{_mm(summary['max_height_error_m'])}, {fell}; "
            f"MPC {_ms(summary['mpc_solve_ms']['median'])}, "
            f"WBC {_ms(summary['wbc_solve_ms']['median'])} (median), real-time factor "
            f"{summary['real_time_factor']:.2f}"
        )
    name = "height_compare" if args.compare else f"height_{args.controller.replace('+', '_')}"
    png = plot_height(
        logs, out / f"{name}.png",
        title=f"CoM height command {1e2 * args.amplitude:g} cm at {args.frequency:g} Hz, MPC at "
              f"{1 / args.mpc_dt:g} Hz",
    )
    data = summaries if args.compare else summaries[controllers[0]]
    write_json(out / "summary.json", data)
    print(f"wrote {png} and {out / 'summary.json'}")
    return 0


def _ms(value: float) -> str:
    return f"{value:.3f} ms" if value == value else "n/a"


def _mm(value: float) -> str:
    return f"{1e3 * value:.1f} mm" if value == value else "n/a"
