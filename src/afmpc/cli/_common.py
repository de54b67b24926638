"""Argument types shared by the subcommands: each rejects an out-of-range value in one line."""

from __future__ import annotations

import argparse
import math


def bounded_float(lo: float, hi: float, name: str = "value"):
    """argparse type: a finite float in [lo, hi]."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None
        if not math.isfinite(value) or not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"{name} must be in [{lo:g}, {hi:g}], got {text}")
        return value

    return parse


def bounded_int(lo: int, hi: int, name: str = "value"):
    """argparse type: an integer in [lo, hi]."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be an integer, got {text!r}") from None
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"{name} must be in [{lo}, {hi}], got {text}")
        return value

    return parse
