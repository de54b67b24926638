"""Argument types shared by the subcommands: each rejects an out-of-range value in one line."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable


def _bounded(cast: Callable[[str], float], what: str, lo: float, hi: float, name: str, fmt: str):
    def parse(text: str):
        try:
            value = cast(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be {what}, got {text!r}") from None
        if not math.isfinite(value) or not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"{name} must be in [{lo:{fmt}}, {hi:{fmt}}], got {text}")
        return value

    return parse


def bounded_float(lo: float, hi: float, name: str = "value") -> Callable[[str], float]:
    """argparse type: a finite float in [lo, hi]."""
    return _bounded(float, "a number", lo, hi, name, "g")


def bounded_int(lo: int, hi: int, name: str = "value") -> Callable[[str], int]:
    """argparse type: an integer in [lo, hi]."""
    return _bounded(int, "an integer", lo, hi, name, "d")
