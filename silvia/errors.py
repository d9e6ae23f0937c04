"""Exceptions of the silvia package.

SilviaError
 +-- ConfigError      a robot, scenario, servo-map or plan file is wrong (names file and field)
 +-- KinematicsError  a point is out of reach or a joint outside its limits
"""

from __future__ import annotations


class SilviaError(Exception):
    """Root of every error raised by the silvia package."""


class ConfigError(SilviaError, ValueError):
    """A data file or value is invalid. The message names the file and the field."""

    def __init__(self, message: str, *, source: str | None = None, field: str | None = None):
        self.source = source
        self.field = field
        where = ": ".join(p for p in (source, field) if p)
        super().__init__(f"{where}: {message}" if where else message)


class KinematicsError(SilviaError):
    """Inverse kinematics failed: the target is outside the leg's workspace or joint limits."""
