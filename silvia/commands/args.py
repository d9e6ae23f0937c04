"""Argument types shared by the subcommands: each rejects a bad value with a message naming the flag.

argparse turns an ``ArgumentTypeError`` into "silvia CMD: error: argument --x: ..." and exit 2, so
a wrong flag never reaches a solver or a servo.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from pathlib import Path

from silvia.errors import ConfigError
from silvia.yamlio import cannot_write_into

__all__ = ["check_output_file", "check_output_folder", "count", "nonnegative_float", "positive_float"]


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


def check_output_folder(folder: Path, flag: str) -> None:
    """An output folder must exist and take a new file (ConfigError, exit 2, naming the flag): asked
    before any bring-up or motion, so a run's log or recording is never lost at its end."""
    if not folder.is_dir():
        raise ConfigError(f"folder {folder} does not exist; create it first", field=flag)
    if (e := cannot_write_into(folder)) is not None:
        raise ConfigError(f"cannot write into folder {folder} ({e.strerror}); choose another {flag} path or fix "
                          "its permissions", field=flag)


def check_output_file(path: Path, flag: str) -> None:
    """An output file's folder must exist and be writable, and the path must not be a folder."""
    if path.is_dir():
        raise ConfigError(f"{path} is a folder; give a file name inside it", field=flag)
    check_output_folder(path.parent if str(path.parent) else Path("."), flag)
