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


def choice(choices: tuple[str, ...], name: str) -> Callable[[str], str]:
    """argparse item type: one of ``choices``."""

    def parse(text: str) -> str:
        if text not in choices:
            raise argparse.ArgumentTypeError(f"{name} takes {', '.join(choices)}, got {text!r}")
        return text

    return parse


def comma_list(
    item: Callable[[str], object], name: str, what: str, count: int | None = None, unique: bool = True
) -> Callable[[str], tuple]:
    """argparse type: comma-separated values, each parsed by ``item`` (which names the bad one);
    ``count`` values exactly (None: at least one), repeats dropped in order when ``unique``. ``what``
    says what the list holds, for the error of an empty or miscounted list."""

    def parse(text: str) -> tuple:
        parts = [p.strip() for p in text.split(",")]
        parts = parts if count is not None else [p for p in parts if p]
        if not parts or (count is not None and len(parts) != count):
            raise argparse.ArgumentTypeError(f"{name} takes {what}, got {text!r}")
        values = tuple(item(p) for p in parts)
        return tuple(dict.fromkeys(values)) if unique else values

    return parse
