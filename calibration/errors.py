"""Errors of the calibration routines.

CalibrationError (SilviaError)
 +-- CalibrationAborted   a limit was passed: the routine held, then went back to the start posture (exit 3)
 +-- CalibrationRefused   the measurement ran but is not good enough to keep (exit 1), names joint and reason
"""

from __future__ import annotations

from silvia.errors import SilviaError
from silvia.exit_codes import EXIT_ABORTED, EXIT_BAD_INPUT, EXIT_NEGATIVE

__all__ = ["CalibrationAborted", "CalibrationError", "CalibrationRefused"]


class CalibrationError(SilviaError):
    """Root of the calibration routines' errors."""

    exit_code = EXIT_BAD_INPUT


class CalibrationAborted(CalibrationError):
    """A torque, temperature or servo-fault limit was passed; the robot holds its start posture."""

    exit_code = EXIT_ABORTED


class CalibrationRefused(CalibrationError):
    """Every measured joint was refused (the message lists each joint and why)."""

    exit_code = EXIT_NEGATIVE
