"""The servo-bus interface and the backend registry (modelled on python-can's ``BusABC``/``Bus``).

:class:`ServoBus` is the one small typed interface every backend implements. The base class does
everything that does not depend on the transport: the open/closed lifecycle, one lock (nothing in
dynamixel-sdk is thread-safe), retries, per-servo error counters, value encoding (signed two's
complement, range checks) and the error messages. A backend implements a few private hooks
(``_open``, ``_close``, ``_ping``, ``_broadcast_ping``, ``_read``, ``_write``, ``_sync_write``,
``_sync_read``, ``_reboot``) and reports a failed try by raising :class:`TryFailed`.

Two kinds of write, on purpose:

* **acknowledged writes** (:meth:`ServoBus.write`, :meth:`ServoBus.set_torque`,
  :meth:`ServoBus.reboot`) wait for the servo's status packet, check its error byte and are
  retried; they are for configuration and anything safety-relevant;
* **fire-and-forget sync writes** (:meth:`ServoBus.sync_write`) put many servos' values in ONE
  broadcast packet that no servo answers; they are for the control loop, where the next cycle's
  telemetry is the acknowledgement.

Backends are chosen by name, as ``can.Bus(interface=...)`` does, and imported only when used::

    bus = open_bus("dynamixel", port="/dev/ttyUSB0", baud=1_000_000)
    bus = open_bus("emulator", robot="silvia/robots/silvia.yaml")   # in-process BusEmulator

Nothing here ever turns torque off by itself: not in :meth:`close`, not on an error, not in
``__del__``. Torque off is :meth:`ServoBus.set_torque` with ``False``, called explicitly.
"""

from __future__ import annotations

import importlib
import logging
import threading
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from types import MappingProxyType, TracebackType
from typing import Any, TypeVar

from drivers.dynamixel.tables import Access, Area, Reg
from drivers.errors import (
    BusClosedError,
    CommError,
    CommTimeout,
    DriverError,
    DriverInitError,
    ServoRejectedError,
)

__all__ = [
    "BACKENDS",
    "PingResult",
    "ReplyTiming",
    "ServoBus",
    "ServoCommStats",
    "SyncReadResult",
    "TryFailed",
    "bus_class",
    "bus_from_config",
    "decode_value",
    "encode_value",
    "open_bus",
    "status_error_text",
]

logger = logging.getLogger(__name__)

BROADCAST_ID = 0xFE
ALERT_BIT = 0x80
STATUS_ERRORS = {
    1: "Result Fail",
    2: "Instruction Error",
    3: "CRC Error",
    4: "Data Range Error",
    5: "Data Length Error",
    6: "Data Limit Error",
    7: "Access Error",
}
ERRNUM_CRC = 3
ERRNUM_ACCESS = 7

BACKENDS: Mapping[str, tuple[str, str]] = MappingProxyType({
    "dynamixel": ("drivers.dynamixel.sdk_bus", "DynamixelSdkBus"),
    "emulator": ("drivers.dynamixel.sdk_bus", "EmulatedDynamixelBus"),
})
"""Backend name -> (module, class). The module is imported only when the backend is picked."""

_B = TypeVar("_B", bound="ServoBus")
_T = TypeVar("_T")


class TryFailed(Exception):
    """Raised by a backend hook for one failed try (no reply, bad CRC, port busy).

    ``timeout`` is True when nothing arrived in time; the base turns the last one into
    :class:`~drivers.errors.CommTimeout` or :class:`~drivers.errors.CommError`.
    """

    def __init__(self, text: str, *, timeout: bool = False):
        self.text = text
        self.timeout = timeout
        super().__init__(text)


@dataclass(frozen=True)
class ReplyTiming:
    """What bounds how late a status packet can still arrive: the quiet guard after a failure.

    ``return_delay_s``: the servos' Return Delay Time. Until the joint layer has enforced the
    servo map's value it is the register's largest, 254 x 2 µs. ``guard_slack_s``: the servo map's
    ``monitor.quiet_guard_slack_s`` (firmware turnaround, the reader's scheduling).
    """

    return_delay_s: float = 508e-6
    guard_slack_s: float = 0.002


@dataclass(frozen=True)
class PingResult:
    """A servo that answered a ping (a Protocol 2.0 ping reply carries model and firmware)."""

    servo_id: int
    model_number: int
    firmware_version: int | None = None


@dataclass(frozen=True)
class SyncReadResult:
    """One sync read: the block of every servo that answered and, per silent servo, why not."""

    data: Mapping[int, bytes]
    failed: Mapping[int, str]

    @property
    def ok(self) -> bool:
        return not self.failed


@dataclass
class ServoCommStats:
    """Per-servo communication counters, kept by the bus for the life of the connection."""

    ok: int = 0                    # transactions that got a good reply
    failures: int = 0              # failed tries (timeouts + corrupt + other)
    timeouts: int = 0              # tries with no status packet in time
    corrupt: int = 0               # tries with a bad CRC or garbled packet
    consecutive_failures: int = 0  # failed tries since the last good reply
    consecutive_timeouts: int = 0  # of those, tries with no reply at all (the rest were corrupted replies)
    alerts: int = 0                # replies with the alert bit (hardware error) set
    last_error: str | None = None
    last_ok_monotonic_s: float | None = None


def encode_value(value: int, size: int, *, signed: bool, name: str = "value") -> bytes:
    """Little-endian bytes of ``value`` for a ``size``-byte item; ValueError if it does not fit."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    lo, hi = (-(1 << (8 * size - 1)), (1 << (8 * size - 1)) - 1) if signed else (0, (1 << (8 * size)) - 1)
    if not lo <= value <= hi:
        raise ValueError(f"{name} = {value} does not fit a {'signed' if signed else 'unsigned'} "
                         f"{size}-byte item (range {lo}..{hi})")
    return value.to_bytes(size, "little", signed=signed)


def decode_value(data: bytes | Sequence[int], *, signed: bool) -> int:
    """Integer from little-endian bytes (two's complement when ``signed``)."""
    return int.from_bytes(bytes(data), "little", signed=signed)


def status_error_text(error: int) -> str:
    """Human text for a status packet's error byte, e.g. ``"Access Error (7) + alert"``."""
    parts = []
    num = error & 0x7F
    if num:
        parts.append(f"{STATUS_ERRORS.get(num, 'unknown error')} ({num})")
    if error & ALERT_BIT:
        parts.append("alert: hardware error, read Hardware Error Status (70)")
    return " + ".join(parts) or "no error"


class ServoBus(ABC):
    """A Protocol 2.0 servo bus: open/close, ping and scan, item read/write, sync write/read.

    ``num_retry`` is the number of extra tries after a failed one (``range(1 + num_retry)``);
    every public method also takes it as a keyword. ``servo_names`` maps an id to a name used
    in messages (the joint layer passes ``"LF_knee, servo 1 of 2"``).
    """

    backend_name: str = "abstract"
    _is_open: bool = False          # class default: a half-built bus never counts as open

    def __init__(self, *, num_retry: int = 2, servo_names: Mapping[int, str] | None = None,
                 status_return_level: int = 2) -> None:
        if num_retry < 0:
            raise ValueError(f"num_retry must be >= 0, got {num_retry}")
        self.num_retry = num_retry
        self.servo_names: dict[int, str] = dict(servo_names or {})
        self.status_return_level = status_return_level
        self._lock = threading.RLock()
        self._stats: dict[int, ServoCommStats] = {}
        self.reply_timing = ReplyTiming()

    # -- lifecycle --------------------------------------------------------------------------
    @property
    def is_open(self) -> bool:
        return self._is_open

    def open(self: _B) -> _B:
        """Open the transport. Opening an open bus is a no-op; returns the bus for chaining."""
        with self._lock:
            if not self._is_open:
                self._open()
                self._is_open = True
                logger.info("%s bus open: %s", self.backend_name, self.describe_port())
        return self

    def close(self) -> None:
        """Close the transport (twice is fine). Torque stays as it is: the robot holds."""
        with self._lock:
            if not self._is_open:
                return
            self._is_open = False
            try:
                self._close()
            finally:
                logger.info("%s bus closed: %s", self.backend_name, self.describe_port())

    def __enter__(self: _B) -> _B:
        return self.open()

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def __del__(self) -> None:
        if getattr(self, "_is_open", False):
            logger.warning("%s bus %s was not closed; closing the port now (torque unchanged)",
                           getattr(self, "backend_name", "?"), self.describe_port())
            try:
                self._is_open = False
                self._close()
            except Exception:  # noqa: BLE001 - best effort during garbage collection
                pass

    def describe_port(self) -> str:
        """Where the bus is connected (for logs and messages)."""
        return "?"

    def _check_open(self) -> None:
        if not self._is_open:
            raise BusClosedError(f"the {self.backend_name} bus {self.describe_port()} is not open; "
                                 "open it first (use it as a context manager or call open())")

    # -- counters and names -----------------------------------------------------------------
    def describe(self, servo_id: int) -> str:
        """``"id 7 (LM_hip_yaw, servo 1 of 2)"`` or ``"id 7"`` for messages."""
        name = self.servo_names.get(servo_id)
        return f"id {servo_id} ({name})" if name else f"id {servo_id}"

    def comm_stats(self) -> dict[int, ServoCommStats]:
        """A copy of every servo's counters."""
        with self._lock:
            return {sid: replace(s) for sid, s in self._stats.items()}

    def error_count(self, servo_id: int) -> int:
        """Failed tries with this servo since the bus was opened."""
        s = self._stats.get(servo_id)
        return s.failures if s else 0

    def _stat(self, servo_id: int) -> ServoCommStats:
        s = self._stats.get(servo_id)
        if s is None:
            s = self._stats[servo_id] = ServoCommStats()
        return s

    def _record_ok(self, servo_id: int, error_byte: int = 0) -> None:
        s = self._stat(servo_id)
        s.ok += 1
        s.consecutive_failures = 0
        s.consecutive_timeouts = 0
        s.last_ok_monotonic_s = time.monotonic()
        if error_byte & ALERT_BIT:
            if s.alerts == 0:
                logger.warning("servo %s reports a hardware error (alert bit in its status packet); "
                               "its Hardware Error Status (70) says which", self.describe(servo_id))
            s.alerts += 1

    def _record_failure(self, servo_id: int, e: TryFailed) -> None:
        s = self._stat(servo_id)
        s.failures += 1
        s.consecutive_failures += 1
        if e.timeout:
            s.timeouts += 1
            s.consecutive_timeouts += 1
        else:
            s.corrupt += 1
        s.last_error = e.text

    # -- the retry pattern ------------------------------------------------------------------
    def _with_retries(self, what: str, servo_id: int, attempt: Callable[[], tuple[_T, int]],
                      num_retry: int | None, *, reg: Reg | None = None) -> _T:
        """Run ``attempt`` up to ``1 + num_retry`` times; it returns (result, status error byte)."""
        n = self.num_retry if num_retry is None else num_retry
        tries = 1 + n
        last: TryFailed | None = None
        with self._lock:
            self._check_open()
            for k in range(tries):
                try:
                    result, error = attempt()
                    if error & 0x7F == ERRNUM_CRC:
                        raise TryFailed(f"the servo saw a corrupted request ({status_error_text(error)})")
                except TryFailed as e:
                    last = e
                    self._record_failure(servo_id, e)
                    logger.debug("%s %s: try %d of %d failed: %s", what, self.describe(servo_id), k + 1, tries, e.text)
                    continue
                self._record_ok(servo_id, error)      # it answered: the link is fine
                if error & 0x7F:
                    raise self._rejected(what, servo_id, error, reg)
                return result
        if last is None:  # pragma: no cover - range(1 + n) runs at least once
            raise CommError(f"{what} {self.describe(servo_id)}: no try was made", servo_id=servo_id)
        cls = CommTimeout if last.timeout else CommError
        raise cls(f"{what} {self.describe(servo_id)} failed after {tries} tries: {last.text}; "
                  f"check that servo's cable and power, or run `silvia scan` to see which servos answer",
                  servo_id=servo_id, tries=tries)

    def _rejected(self, what: str, servo_id: int, error: int, reg: Reg | None) -> ServoRejectedError:
        num = error & 0x7F
        hint = ""
        if num == ERRNUM_ACCESS and reg is not None and reg.area is Area.EEPROM:
            hint = (f"; {reg.name} is an EEPROM item, writable only while Torque Enable is 0: "
                    "put the robot down safely and disable torque explicitly first")
        elif num == ERRNUM_ACCESS:
            hint = "; the item is read-only or the address is undefined"
        elif num in (4, 6):
            hint = "; the value is outside the item's allowed range (see the control table / limits)"
        return ServoRejectedError(f"{what} {self.describe(servo_id)} refused by the servo: "
                                  f"{status_error_text(error)}{hint}", servo_id=servo_id, error_code=num)

    # -- public API -------------------------------------------------------------------------
    def ping(self, servo_id: int, *, num_retry: int | None = None) -> PingResult:
        """Ping one servo; CommTimeout if it does not answer."""
        _check_id(servo_id)
        model, firmware = self._with_retries("ping of", servo_id, lambda: self._ping(servo_id), num_retry)
        return PingResult(servo_id=servo_id, model_number=model, firmware_version=firmware)

    def broadcast_ping(self) -> dict[int, PingResult]:
        """Every servo on the bus, with model and firmware, in one broadcast ping.

        The SDK waits its whole reply window (~0.8 s at 1 Mbps) whatever answers.
        """
        with self._lock:
            self._check_open()
            found = self._broadcast_ping()
        for sid in found:
            self._record_ok(sid)
        return {sid: PingResult(sid, m, fw) for sid, (m, fw) in sorted(found.items())}

    def scan(self, ids: Iterable[int] | None = None, *, num_retry: int = 0) -> list[PingResult]:
        """Servos that answer: broadcast ping when ``ids`` is None, else one ping per id.

        Per-id pings cost one SDK timeout (~34 ms) per absent id, so pass a short range.
        """
        if ids is None:
            return list(self.broadcast_ping().values())
        out = []
        for sid in ids:
            try:
                p = self.ping(sid, num_retry=num_retry)
            except CommError:
                continue
            if p.firmware_version is None:
                p = replace(p, firmware_version=self.read(sid, Reg.FIRMWARE_VERSION, num_retry=num_retry))
            out.append(p)
        return out

    def read_raw(self, servo_id: int, address: int, length: int, *, num_retry: int | None = None) -> bytes:
        """Acknowledged READ of ``length`` bytes from ``address``."""
        _check_id(servo_id)
        return self._with_retries(f"read of {length} bytes at {address} from", servo_id,
                                  lambda: self._read(servo_id, address, length), num_retry)

    def read(self, servo_id: int, reg: Reg, *, num_retry: int | None = None) -> int:
        """Read one control-table item; signed items come back signed (raw units)."""
        _check_id(servo_id)
        data = self._with_retries(f"read of {reg.name} from", servo_id,
                                  lambda: self._read(servo_id, reg.address, reg.size), num_retry, reg=reg)
        if len(data) != reg.size:
            raise CommError(f"read of {reg.name} from {self.describe(servo_id)}: expected {reg.size} bytes, "
                            f"got {len(data)}", servo_id=servo_id)
        return decode_value(data, signed=reg.signed)

    def write_raw(self, servo_id: int, address: int, data: bytes, *, num_retry: int | None = None,
                  reg: Reg | None = None, ack: bool | None = None) -> None:
        """Acknowledged WRITE of raw bytes.

        ``ack=None`` follows :attr:`status_return_level` (below 2 the servos do not answer writes,
        so the write is sent without waiting); ``ack=False`` forces an unacknowledged write.
        """
        _check_id(servo_id)
        if ack is None:
            ack = self.status_return_level >= 2
        what = f"write of {reg.name if reg else f'{len(data)} bytes at {address}'} to"
        self._with_retries(what, servo_id, lambda: (None, self._write(servo_id, address, data, ack=ack)),
                           num_retry, reg=reg)

    def write(self, servo_id: int, reg: Reg, value: int, *, num_retry: int | None = None,
              ack: bool | None = None) -> None:
        """Acknowledged write of one item: waits for the status packet and checks its error byte.

        Refused writes (an EEPROM item while torque is on, a value out of range) raise
        :class:`~drivers.errors.ServoRejectedError` without retrying.
        """
        if reg.access is not Access.RW:
            raise ValueError(f"{reg.name} is read-only")
        data = encode_value(value, reg.size, signed=reg.signed, name=reg.name)
        self.write_raw(servo_id, reg.address, data, num_retry=num_retry, reg=reg, ack=ack)

    def sync_write_raw(self, address: int, size: int, data: Mapping[int, bytes]) -> None:
        """Fire-and-forget SYNC_WRITE: every servo's ``size`` bytes in ONE packet, no reply."""
        if not data:
            return
        for sid, d in data.items():
            _check_id(sid)
            if len(d) != size:
                raise ValueError(f"sync write to {self.describe(sid)}: {len(d)} bytes, expected {size}")
        with self._lock:
            self._check_open()
            try:
                self._sync_write(address, size, data)
            except TryFailed as e:
                raise CommError(f"sync write of {len(data)} servos at address {address} on "
                                f"{self.describe_port()} could not be sent: {e.text}; check the adapter") from e

    def sync_write(self, reg: Reg, values: Mapping[int, int]) -> None:
        """Fire-and-forget sync write of one item (e.g. Goal Position) for many servos, ONE packet."""
        if reg.access is not Access.RW:
            raise ValueError(f"{reg.name} is read-only")
        size, signed = reg.size, reg.signed
        payload = {}
        for sid, v in values.items():
            try:
                payload[sid] = encode_value(v, size, signed=signed)
            except ValueError as e:
                raise ValueError(f"{reg.name} of {self.describe(sid)}: {e}") from None
        self.sync_write_raw(reg.address, size, payload)

    def sync_read(self, address: int, length: int, ids: Sequence[int], *,
                  num_retry: int | None = None) -> SyncReadResult:
        """SYNC_READ of ``length`` bytes at ``address`` from every id, in ONE transaction if all answer.

        A servo that breaks the read (no reply, bad CRC) is retried up to ``num_retry`` more times
        with the servos not yet read; each silent servo costs one SDK timeout (~34 ms) per try.
        Servos that never answered are in ``failed``, never in ``data``.
        """
        n = self.num_retry if num_retry is None else num_retry
        for sid in ids:
            _check_id(sid)
        data: dict[int, bytes] = {}
        failed: dict[int, str] = {}
        tries: dict[int, int] = {}
        pending = list(dict.fromkeys(ids))
        with self._lock:
            self._check_open()
            tx_failures = 0
            while pending:
                try:
                    got, errors, failure = self._sync_read(address, length, pending)
                except TryFailed as e:          # the request itself could not be sent
                    tx_failures += 1
                    logger.debug("sync read at %d: request failed (try %d of %d): %s", address,
                                 tx_failures, 1 + n, e.text)
                    if tx_failures > n:
                        raise CommError(f"sync read request at address {address} on {self.describe_port()} "
                                        f"failed after {tx_failures} tries: {e.text}; check the adapter",
                                        tries=tx_failures) from e
                    continue
                for sid, block in got.items():
                    data[sid] = block
                    self._record_ok(sid, errors.get(sid, 0))
                if failure is None:
                    break
                bad_id, why = failure
                k = tries[bad_id] = tries.get(bad_id, 0) + 1
                self._record_failure(bad_id, why)
                logger.debug("sync read at %d: %s failed (try %d of %d): %s", address, self.describe(bad_id),
                             k, 1 + n, why.text)
                pending = [sid for sid in pending if sid not in got]
                if k > n:
                    failed[bad_id] = f"{why.text} ({k} tries)"
                    pending.remove(bad_id)
        return SyncReadResult(data=MappingProxyType(data), failed=MappingProxyType(failed))

    def set_torque(self, servo_ids: Iterable[int], enabled: bool, *, num_retry: int | None = None) -> None:
        """Acknowledged Torque Enable write to each servo. ``False`` is the ONLY way torque goes off."""
        ids = list(servo_ids)
        if not enabled:
            logger.warning("torque OFF requested explicitly for servo ids %s", ids)
        for sid in ids:
            self.write(sid, Reg.TORQUE_ENABLE, 1 if enabled else 0, num_retry=num_retry)

    def reboot(self, servo_id: int, *, num_retry: int | None = None) -> None:
        """REBOOT one servo (clears a firmware shutdown; torque comes back OFF, goal unchanged)."""
        _check_id(servo_id)
        logger.warning("rebooting %s", self.describe(servo_id))
        self._with_retries("reboot of", servo_id, lambda: (None, self._reboot(servo_id)), num_retry)

    # -- backend hooks ----------------------------------------------------------------------
    @abstractmethod
    def _open(self) -> None:
        """Open the transport or raise DriverInitError saying how to fix it."""

    @abstractmethod
    def _close(self) -> None:
        """Release the transport. Must not send anything to the servos."""

    @abstractmethod
    def _ping(self, servo_id: int) -> tuple[tuple[int, int | None], int]:
        """((model number, firmware version or None), status error byte), or raise TryFailed."""

    @abstractmethod
    def _broadcast_ping(self) -> dict[int, tuple[int, int]]:
        """{id: (model number, firmware version)} of every servo that answered."""

    @abstractmethod
    def _read(self, servo_id: int, address: int, length: int) -> tuple[bytes, int]:
        """(data, status error byte), or raise TryFailed."""

    @abstractmethod
    def _write(self, servo_id: int, address: int, data: bytes, *, ack: bool) -> int:
        """Status error byte (0 when ``ack`` is False and nothing is awaited), or raise TryFailed."""

    @abstractmethod
    def _sync_write(self, address: int, size: int, data: Mapping[int, bytes]) -> None:
        """Send one SYNC_WRITE packet; raise TryFailed if it could not be sent."""

    @abstractmethod
    def _sync_read(self, address: int, length: int, ids: Sequence[int]
                   ) -> tuple[dict[int, bytes], dict[int, int], tuple[int, TryFailed] | None]:
        """One SYNC_READ: (blocks read, their error bytes, (id that broke the read, why) or None).

        Servos are answered in ``ids`` order; the blocks of servos after the breaking one are lost.
        """

    @abstractmethod
    def _reboot(self, servo_id: int) -> int:
        """Status error byte of the REBOOT reply, or raise TryFailed."""


def _check_id(servo_id: int) -> None:
    if isinstance(servo_id, bool) or not isinstance(servo_id, int) or not 0 <= servo_id <= 252:
        raise ValueError(f"servo id must be an integer in 0..252, got {servo_id!r}")


def bus_class(backend: str) -> type[ServoBus]:
    """The ServoBus subclass registered under ``backend``, imported now."""
    try:
        module_name, class_name = BACKENDS[backend]
    except KeyError:
        raise DriverInitError(f"unknown servo-bus backend {backend!r}; choose one of {sorted(BACKENDS)}") from None
    try:
        module = importlib.import_module(module_name)
        cls = getattr(module, class_name)
    except (ImportError, AttributeError) as e:
        raise DriverInitError(f"servo-bus backend {backend!r} ({module_name}.{class_name}) cannot be loaded: {e}") from e
    if not (isinstance(cls, type) and issubclass(cls, ServoBus)):
        raise DriverInitError(f"{module_name}.{class_name} is not a ServoBus")
    return cls


def open_bus(backend: str = "dynamixel", **options: Any) -> ServoBus:
    """Build and open the bus of ``backend`` with the backend's keyword options."""
    cls = bus_class(backend)
    try:
        bus = cls(**options)
    except TypeError as e:
        raise DriverInitError(f"bad options for servo-bus backend {backend!r}: {e}") from e
    try:
        return bus.open()
    except DriverError:
        raise
    except Exception as e:  # translate third-party failures at the boundary
        raise DriverInitError(f"cannot open the {backend} bus: {e}") from e


def bus_from_config(config: Mapping[str, Any]) -> ServoBus:
    """``open_bus`` from a mapping such as ``{"backend": "dynamixel", "port": "/dev/ttyUSB0"}``."""
    options = dict(config)
    backend = options.pop("backend", "dynamixel")
    return open_bus(str(backend), **options)
