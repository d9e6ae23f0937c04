"""Exceptions of the driver layer, split by phase.

DriverError (SilviaError)
 +-- DriverInitError    bring-up failed: port cannot open, servos missing or wrong model/firmware
 |    +-- BringUpError  the list of every missing or wrong servo (``problems``)
 +-- CommError          no reply, bad CRC, garbled packet after the retries ran out
 |    +-- CommTimeout   (also a TimeoutError) no status packet within the timeout
 +-- ServoFaultError    a servo reports a hardware error (carries the error bits)
 +-- ServoLostError     a joint's servos stopped answering for longer than the loss window
 +-- ProtocolError      a packet that violates Protocol 2.0 framing (codec level)
 +-- ServoRejectedError a servo answered but refused the instruction (range, access, ...)
 +-- PairFightError     the two servos of a joint push against each other
 +-- BusClosedError     an operation on a bus that is not open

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
    "BringUpError",
    "BusClosedError",
    "PairFightError",
    "ProtocolError",
    "ServoRejectedError",
    "ServoFaultError",
    "ServoLostError",
]


class DriverError(SilviaError):
    """Root of every driver-layer error."""


class DriverInitError(DriverError):
    """The bus or its servos could not be brought up."""


class BringUpError(DriverInitError):
    """Bring-up refused; ``problems`` has one line per missing or wrong servo."""

    def __init__(self, message: str, *, problems: list[str], servo_ids: list[int]):
        self.problems = problems
        self.servo_ids = servo_ids
        super().__init__(message)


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


class ServoRejectedError(DriverError):
    """A servo answered with an error number (data range, access, ...): retrying will not help."""

    def __init__(self, message: str, *, servo_id: int, error_code: int, joint: str | None = None):
        self.servo_id = servo_id
        self.error_code = error_code
        self.joint = joint
        super().__init__(message)


class PairFightError(DriverError):
    """The two servos of a joint disagree in position or push with opposite currents."""

    def __init__(self, message: str, *, joint: str, servo_ids: tuple[int, int]):
        self.joint = joint
        self.servo_ids = servo_ids
        super().__init__(message)


class BusClosedError(DriverError):
    """The bus is not open (never opened, or closed already)."""
