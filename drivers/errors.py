"""Exceptions of the driver layer, split by phase.

DriverError (SilviaError)
 +-- DriverInitError    bring-up failed: port cannot open, servos missing or wrong model/firmware
 +-- CommError          no reply, bad CRC, garbled packet after the retries ran out
 |    +-- CommTimeout   (also a TimeoutError) no status packet within the timeout
 +-- ServoFaultError    a servo reports a hardware error (carries the error bits)
 +-- ServoLostError     a joint's servos stopped answering for longer than the loss window
 +-- ProtocolError      a packet that violates Protocol 2.0 framing (codec level)

Argument validation raises ValueError; configuration files raise silvia.errors.ConfigError.
Every message says which servo (id, and joint name where known), expected versus found, and what to
do next.
"""

from __future__ import annotations

from silvia.errors import SilviaError

__all__ = [
    "CommError",
    "CommTimeout",
    "DriverError",
    "DriverInitError",
    "ProtocolError",
    "ServoFaultError",
    "ServoLostError",
]


class DriverError(SilviaError):
    """Root of every driver-layer error."""


class DriverInitError(DriverError):
    """The bus or its servos could not be brought up."""


class CommError(DriverError):
    """A transaction failed after its retries (no reply, bad CRC, wrong packet)."""

    def __init__(self, message: str, *, servo_id: int | None = None, tries: int | None = None):
        self.servo_id = servo_id
        self.tries = tries
        super().__init__(message)


class CommTimeout(CommError, TimeoutError):
    """No status packet arrived in time."""


class ServoFaultError(DriverError):
    """A servo reports hardware-error bits (overheating, overload, voltage, ...)."""

    def __init__(self, message: str, *, servo_id: int, error_bits: int, joint: str | None = None):
        self.servo_id = servo_id
        self.error_bits = error_bits
        self.joint = joint
        super().__init__(message)


class ServoLostError(DriverError):
    """A joint's servos have not answered for longer than the configured loss window."""

    def __init__(self, message: str, *, servo_id: int, joint: str | None = None):
        self.servo_id = servo_id
        self.joint = joint
        super().__init__(message)


class ProtocolError(DriverError):
    """Bytes that do not form a valid Protocol 2.0 packet."""
