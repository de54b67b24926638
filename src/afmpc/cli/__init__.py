"""The ``afmpc`` command line: one module per subcommand, each with ``add_parser`` and ``run``.

Every afmpc error is caught here and printed as one line (``afmpc <command>: error: ...``) with exit
status 2, so a bad file or option never shows a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

# The controllers multiply small matrices; BLAS threads only add synchronization, and parallel sweeps
# use the cores with processes. Offscreen rendering needs EGL on headless machines. Both must be set
# before numpy / mujoco load.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

from afmpc import __version__
from afmpc.errors import AfmpcError

#: Subcommand modules, in the order ``--help`` lists them.
COMMANDS = ("terrain", "render", "plan", "height", "walk", "replay", "compare", "diff", "demo")


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error (no usage block): ``afmpc walk: error: --speed must be ...``."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="afmpc",
        description=(
            "Adaptive-frequency MPC for a 10-joint biped walking over uneven stepping stones: "
            "course generation, kino-dynamic planning, MPC + whole-body control in MuJoCo."
        ),
    )
    parser.add_argument("--version", action="version", version=f"afmpc {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True, parser_class=_Parser)
    for name in COMMANDS:
        try:
            module = importlib.import_module(f"afmpc.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"afmpc.cli.{name}":
                raise
            continue  # command not built yet
        module.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.run(args) or 0)
    except AfmpcError as exc:
        print(f"afmpc {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"afmpc {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
