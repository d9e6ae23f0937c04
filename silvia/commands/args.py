"""Argument types shared by the subcommands: each rejects a bad value with a message naming the flag.

argparse turns an ``ArgumentTypeError`` into "silvia CMD: error: argument --x: ..." and exit 2, so
a wrong flag never reaches a solver or a servo.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable

__all__ = ["count", "nonnegative_float", "positive_float"]


def _number(name: str, text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None
    return x


def positive_float(name: str) -> Callable[[str], float]:
    """A finite number > 0 (a rate, a safety factor, a length)."""
    def parse(text: str) -> float:
        x = _number(name, text)
        if not math.isfinite(x) or x <= 0:
            raise argparse.ArgumentTypeError(f"{name} must be a finite number > 0, got {text!r}")
        return x
    return parse


def nonnegative_float(name: str) -> Callable[[str], float]:
    """A finite number >= 0 (a margin limit, where 0 switches the check off)."""
    def parse(text: str) -> float:
        x = _number(name, text)
        if not math.isfinite(x) or x < 0:
            raise argparse.ArgumentTypeError(f"{name} must be a finite number >= 0, got {text!r}")
        return x
    return parse


def count(name: str, lo: int = 1, hi: int | None = None) -> Callable[[str], int]:
    """A whole number in [lo, hi] (hi None: no upper bound)."""
    def parse(text: str) -> int:
        try:
            x = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a whole number, got {text!r}") from None
        if x < lo or (hi is not None and x > hi):
            bound = f"between {lo} and {hi}" if hi is not None else f">= {lo}"
            raise argparse.ArgumentTypeError(f"{name} must be {bound}, got {x}")
        return x
    return parse
