"""The Protocol 2.0 servo-bus backend on dynamixel-sdk (PortHandler + PacketHandler 2.0).

What this module works around, so callers do not have to:

* ``GroupSyncRead`` throws away every reply's error byte and stops at the first silent servo
  without saying which. :meth:`DynamixelSdkBus._sync_read` therefore sends the request with the
  packet handler's ``syncReadTx`` and reads each reply with ``readRx``, exactly as
  ``GroupSyncRead.txRxPacket`` does, but keeps each servo's result and error byte. (Hardware Error
  Status (70) is still read explicitly: the joint layer puts it in its indirect telemetry block.)
* Sync writes go through ``syncWriteTxOnly`` (what ``GroupSyncWrite.txPacket`` calls) with one flat
  parameter list: one broadcast packet, no reply, no per-cycle object building.
* The SDK returns values unsigned and ``COMM_SUCCESS`` with a non-zero error byte; the base class
  (:class:`drivers.bus.ServoBus`) signs values and checks the error byte.
* Nothing in the SDK is thread-safe; the base class holds one lock around every transaction.
* A missing reply costs the SDK's timeout, 2 × its fixed 16 ms ``LATENCY_TIMER`` + 2 ms + wire
  time, about 34 ms. Here each port sets that latency itself (``latency_ms``, by default the USB
  latency timer read from sysfs, else the SDK's 16 ms), per PortHandler, without patching the SDK:
  with a 1 ms latency timer (a U2D2 with the udev rule, or ``latency_ms=1`` on a pty) a dropped
  reply costs about 4 ms, so a 100 Hz loop survives a few per cent of lost replies.
* Status packets carry no sequence number, so a reply that arrives after its timeout looks like
  the answer to the next request of the same servo and length (the SDK takes the first packet
  with the right ID). After any failed transaction the port is *recovering*
  (:class:`LineRecovery`): the next transaction first waits for the line to stay quiet for a guard
  time (USB latency timer + Return Delay Time + the longest reply's wire time + the map's slack)
  and discards what arrived; every reply is checked against its request (ID, length, a known
  error number) and, while recovering, the line must stay quiet for the guard after it. A second
  status packet (a duplicate in a sync read, or bytes after the last reply) makes the try fail,
  and the base class retries it. Outside recovery the only cost is one ``in_waiting`` check.
* The SDK's PortHandler opens 9600 .. 4 000 000 bps only: 4.5 Mbps (MX baud code 7) is refused.
* The FTDI USB latency timer (sysfs) above 1 ms caps every cycle; :func:`check_latency_timer` warns.
"""

from __future__ import annotations

import logging
import os
import select
import time
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import serial
from dynamixel_sdk import COMM_RX_TIMEOUT, COMM_SUCCESS, PacketHandler, PortHandler
from dynamixel_sdk.port_handler import LATENCY_TIMER as SDK_LATENCY_MS

from drivers.bus import BROADCAST_ID, ServoBus, TryFailed
from drivers.errors import DriverInitError

__all__ = [
    "DEFAULT_ROBOT",
    "DynamixelSdkBus",
    "EmulatedDynamixelBus",
    "LineRecovery",
    "SDK_BAUD_RATES",
    "check_latency_timer",
    "usb_latency_timer_ms",
]

logger = logging.getLogger(__name__)

SDK_BAUD_RATES = (9600, 19200, 38400, 57600, 115200, 230400, 460800, 500000, 576000, 921600,
                  1000000, 1152000, 2000000, 2500000, 3000000, 3500000, 4000000)
SYSFS_USB_SERIAL = "/sys/bus/usb-serial/devices"
_READ_WAIT_S = 0.001        # longest idle wait inside one SDK read poll
_LATE_READ_GRACE = 10.0     # bytes waiting past the timeout are still read, up to this many timeouts
SETTLE_LIMIT_GUARDS = 20    # a line that is not quiet within this many guard times is babbling: the try fails
MAX_LATENCY_MS = 1000.0     # largest reply latency allowance a port accepts (lockstep emulators use it)
PORT_HINT = ("find the adapter's port with `ls /dev/serial/by-id/` or `python -m serial.tools.list_ports`, "
             "check that you may open it (group dialout), or start `silvia emulator` and use the port it prints")
DEFAULT_ROBOT = "silvia"
"""The robot the emulated backend serves by default (a name for silvia.robot.resolve_robot_path)."""


def check_baud(baud: int) -> int:
    """The baud rate if the Python SDK can open it; DriverInitError saying what to use otherwise."""
    if baud == 4_500_000:
        raise DriverInitError(
            "4.5 Mbps (MX baud code 7) cannot be opened by the Python dynamixel-sdk: its PortHandler "
            "accepts only standard rates up to 4 000 000 bps; set the servos to 4 Mbps (code 6) or lower")
    if baud not in SDK_BAUD_RATES:
        raise DriverInitError(f"baud rate {baud} is not one the dynamixel-sdk can open; "
                              f"choose one of {list(SDK_BAUD_RATES)}")
    return baud


def usb_latency_timer_ms(port: str, *, sysfs_root: str | os.PathLike[str] = SYSFS_USB_SERIAL) -> int | None:
    """The FTDI latency timer [ms] of a USB serial port, or None (a pty, not a USB-serial device)."""
    tty = Path(os.path.realpath(port)).name
    knob = Path(sysfs_root) / tty / "latency_timer"
    try:
        return int(knob.read_text().strip())
    except (OSError, ValueError):
        return None


def check_latency_timer(port: str, *, sysfs_root: str | os.PathLike[str] = SYSFS_USB_SERIAL) -> int | None:
    """Warn when the USB latency timer is above 1 ms (it adds up to that much to every reply)."""
    ms = usb_latency_timer_ms(port, sysfs_root=sysfs_root)
    if ms is None:
        logger.debug("no USB latency timer for %s (not a USB serial device); not checked", port)
    elif ms > 1:
        tty = Path(os.path.realpath(port)).name
        logger.warning(
            "USB latency timer of %s is %d ms: every status packet may wait that long in the adapter, "
            "capping the control loop near 1/(%d ms); set it to 1 with "
            "`echo 1 | sudo tee %s/%s/latency_timer` or the udev rule "
            "ACTION==\"add\", SUBSYSTEM==\"usb-serial\", DRIVER==\"ftdi_sio\", ATTR{latency_timer}=\"1\"",
            port, ms, ms, SYSFS_USB_SERIAL, tty)
    return ms


class _PortHandler(PortHandler):
    """The SDK's PortHandler with two host-cost fixes; the SDK's packet logic is untouched.

    * ``writePort``: pyserial's blocking ``write`` does ``os.write`` and then ``select()`` s until
      the tty reports writable again, which on a pty costs a context switch (~0.5 ms) per packet.
      The fd is already non-blocking, so a complete ``os.write`` is done; only a partial write
      falls back to pyserial's blocking path for the rest.
    * ``readPort``: the SDK polls it in a tight loop until bytes or its timeout arrive, burning a
      core. When nothing has arrived, this waits in ``select()`` for at most ``_READ_WAIT_S``
      (it wakes as soon as a byte arrives), so the core is free for other work (the emulator,
      on a 2-core machine: +10..15 % of the wire limit at 4 Mbps). The SDK's timeouts are
      unchanged: it still checks them between polls.
    """

    latency_ms: float = float(SDK_LATENCY_MS)
    """Latency allowance per direction in the reply timeout (the SDK uses its global 16 ms)."""

    def setPacketTimeout(self, packet_length: int) -> None:  # noqa: N802 - the SDK's name
        """The SDK's formula with this port's latency instead of the global LATENCY_TIMER."""
        self.packet_start_time = self.getCurrentTime()
        self.packet_timeout = (self.tx_time_per_byte * packet_length) + (self.latency_ms * 2.0) + 2.0

    def isPacketTimeout(self) -> bool:  # noqa: N802 - the SDK's name
        """The SDK's test, but not while reply bytes wait unread in the input buffer.

        The SDK reads, finds the reply incomplete, THEN tests the clock. A host that deschedules
        this thread between the two (a loaded machine: measured up to 0.2 s at load 13 on 2 cores)
        would declare a timeout with the reply already in the buffer, and that late reply would
        then be read as the answer to the next request. While bytes are waiting the SDK reads them
        first; bounded (``_LATE_READ_GRACE``), so a port that streams garbage still times out.
        """
        if self.getTimeSinceStart() <= self.packet_timeout:
            return False
        if self.getTimeSinceStart() <= self.packet_timeout * _LATE_READ_GRACE:
            try:
                if self.ser.in_waiting:
                    return False
            except (OSError, serial.SerialException):
                pass
        self.packet_timeout = 0
        return True

    def readPort(self, length: int) -> bytes:  # noqa: N802 - the SDK's name
        data = self.ser.read(length)          # non-blocking (timeout=0)
        if not data:
            select.select([self.ser.fileno()], [], [], _READ_WAIT_S)
            data = self.ser.read(length)
        return data

    def writePort(self, packet: Any) -> int:  # noqa: N802 - the SDK's name
        data = bytes(packet)
        try:
            n = os.write(self.ser.fileno(), data)
        except BlockingIOError:
            n = 0
        if n == len(data):
            return n
        return n + int(self.ser.write(data[n:]))


_ID, _LEN_L, _LEN_H, _INST, _P0 = 4, 5, 6, 7, 8      # Protocol 2.0 packet offsets (P0 = error in a status)
INST_PING, INST_READ, INST_WRITE, INST_REBOOT = 0x01, 0x02, 0x03, 0x08
STATUS_OVERHEAD = 11        # header 4, id, length 2, instruction 0x55, error, CRC 2: bytes around the parameters
_MAX_ERROR_NUMBER = 7       # Protocol 2.0 error numbers 1..7 (Access Error); bit 7 is the alert flag
_HEADER = bytes((0xFF, 0xFF, 0xFD, 0x00))


def _check_status(rx: list[int], params: int) -> None:
    """The status packet answers a request for ``params`` parameter bytes with a known error number
    (the SDK has checked header, ID and instruction 0x55 and the CRC)."""
    got = (rx[_LEN_L] | (rx[_LEN_H] << 8)) - 4
    if got != params:
        raise TryFailed(f"status packet of id {rx[_ID]} carries {got} parameter bytes, expected {params} "
                        "(a late reply to an earlier request?)")
    if rx[_P0] & 0x7F > _MAX_ERROR_NUMBER:
        raise TryFailed(f"status packet of id {rx[_ID]} has error byte 0x{rx[_P0]:02x}, not a Protocol 2.0 "
                        "error number (a garbled or foreign packet)")


def _status_ids(data: bytes) -> list[int]:
    """The IDs of the status packet headers in ``data`` (for naming who sent unexpected bytes)."""
    out, k = [], data.find(_HEADER)
    while 0 <= k and k + 7 < len(data):
        if data[k + 7] == 0x55:
            out.append(data[k + 4])
        k = data.find(_HEADER, k + 4)
    return out


@dataclass
class LineRecovery:
    """What the port did about late replies (counters for the life of the connection)."""

    failed_transactions: int = 0     # transactions that put the port into recovery
    settles: int = 0                 # quiet-guard waits before a transaction
    discarded_bytes: int = 0         # bytes that arrived during those waits (late replies, garbage)
    second_replies: int = 0          # tries failed because a second status packet followed the answer


def _second_reply_text(servo_id: int, extra: list[int]) -> str:
    who = ", ".join("unknown bytes" if i < 0 else f"id {i}" for i in extra)
    return (f"a second status packet ({who}) came after the answer to id {servo_id}: one of them is a "
            "late reply to an earlier request; discarded, the line is guarded and the request sent again "
            "(if this repeats, two servos may share one ID: check with `silvia scan`)")


def _sdk_text(ph: Any, result: int) -> str:
    return f"{ph.getTxRxResult(result)} (SDK result {result})"


class DynamixelSdkBus(ServoBus):
    """A real (or pty) Protocol 2.0 bus through dynamixel-sdk, e.g. a U2D2 on /dev/ttyUSB0."""

    backend_name = "dynamixel"

    def __init__(self, port: str, baud: int = 1_000_000, *, num_retry: int = 2,
                 servo_names: Mapping[int, str] | None = None, status_return_level: int = 2,
                 sysfs_root: str | os.PathLike[str] = SYSFS_USB_SERIAL, latency_ms: float | None = None) -> None:
        super().__init__(num_retry=num_retry, servo_names=servo_names, status_return_level=status_return_level)
        if latency_ms is not None and not 0 < latency_ms <= MAX_LATENCY_MS:
            raise ValueError(f"latency_ms must be in (0, {MAX_LATENCY_MS:g}] ms, got {latency_ms}")
        self.latency_ms = latency_ms
        self.port_name = port
        self.baud = check_baud(int(baud))
        self.latency_timer_ms: int | None = None
        self._sysfs_root = sysfs_root
        self._port: Any = None
        self._ph: Any = PacketHandler(2.0)
        self.recovery = LineRecovery()
        self._recovering = False       # a transaction failed: guard the next ones (see the module doc)
        self._settle_due = False       # the next transaction waits for a quiet line first
        self._guard_s = 0.0

    def describe_port(self) -> str:
        return f"{self.port_name or '?'} at {self.baud} bps"

    def _open(self) -> None:
        if not self.port_name:
            raise DriverInitError(f"no serial port given; {PORT_HINT}")
        port = _PortHandler(self.port_name)
        try:
            ok = port.setBaudRate(self.baud)      # opens the device (PortHandler.openPort does the same)
        except (serial.SerialException, OSError, ValueError) as e:
            raise DriverInitError(f"cannot open serial port {self.port_name!r}: {e}; {PORT_HINT}") from e
        if not ok:
            raise DriverInitError(f"dynamixel-sdk refused to open {self.port_name!r} at {self.baud} bps; {PORT_HINT}")
        try:
            port.ser.set_low_latency_mode(True)   # ASYNC_LOW_LATENCY (1 ms on ftdi_sio); a pty refuses it
        except (ValueError, OSError, AttributeError) as e:
            logger.debug("low-latency mode not available on %s: %s", self.port_name, e)
        self._port = port
        self._recovering = self._settle_due = False
        self._guard_s = 0.0
        self.latency_timer_ms = check_latency_timer(self.port_name, sysfs_root=self._sysfs_root)
        if self.latency_ms is not None:
            port.latency_ms = float(self.latency_ms)
        elif self.latency_timer_ms is not None:
            port.latency_ms = float(max(1, self.latency_timer_ms))
        logger.debug("%s: reply timeout latency %.1f ms per direction", self.port_name, port.latency_ms)

    @property
    def reply_latency_ms(self) -> float | None:
        """The latency allowance the open port uses in its reply timeouts [ms] (None when closed)."""
        return None if self._port is None else float(self._port.latency_ms)

    def _close(self) -> None:
        port, self._port = self._port, None
        if port is not None and port.is_open:
            port.closePort()

    # -- late replies -----------------------------------------------------------------------
    def guard_time_s(self, reply_bytes: int) -> float:
        """How long the line must stay quiet before no reply of ``reply_bytes`` can still come [s].

        The adapter's USB latency timer (the tail of a reply waits that long in the chip; 0 on a
        port without one, such as a pty), the servos' Return Delay Time, the packet's wire time at
        this baud rate, and the servo map's slack (:class:`drivers.bus.ReplyTiming`).
        """
        t = self.reply_timing
        usb_s = (self.latency_timer_ms or 0) * 1e-3
        return usb_s + t.return_delay_s + reply_bytes * 10.0 / self.baud + t.guard_slack_s

    @property
    def recovering(self) -> bool:
        """True after a failed transaction, until a reply has been received with a quiet line after it."""
        return self._recovering

    def _failed(self, reply_bytes: int) -> None:
        if not self._recovering:
            logger.debug("%s: transaction failed; guarding the next ones against a late reply", self.describe_port())
        self._recovering = self._settle_due = True
        self._guard_s = max(self._guard_s, self.guard_time_s(reply_bytes))
        self.recovery.failed_transactions += 1

    def _settle(self) -> None:
        """Wait until the line has been quiet for the guard time; discard what arrived."""
        self._settle_due = False
        ser, guard = self._port.ser, self._guard_s
        fd = ser.fileno()
        limit = time.monotonic() + SETTLE_LIMIT_GUARDS * guard
        dropped = 0
        self.recovery.settles += 1
        while select.select([fd], [], [], guard)[0]:
            data = ser.read(4096)
            dropped += len(data)
            if time.monotonic() > limit:
                self.recovery.discarded_bytes += dropped
                self._settle_due = True
                raise TryFailed(f"the line did not stay quiet for {guard * 1e3:.1f} ms within "
                                f"{SETTLE_LIMIT_GUARDS * guard * 1e3:.0f} ms ({dropped} bytes): a servo or the "
                                "adapter keeps sending; check for two servos with one ID and the baud rate")
        if dropped:
            logger.debug("%s: %d late bytes discarded before the next request", self.describe_port(), dropped)
        self.recovery.discarded_bytes += dropped

    def _quiet_after(self) -> list[int]:
        """After the answer: the IDs of any further status packets ([-1] for other bytes), else []."""
        ser = self._port.ser
        if self._recovering:
            more = bool(select.select([ser.fileno()], [], [], self._guard_s)[0])
        else:
            try:
                more = ser.in_waiting > 0
            except (OSError, serial.SerialException):
                more = False
        if not more:
            if self._recovering:
                logger.debug("%s: line quiet again after a reply", self.describe_port())
            self._recovering = False
            self._guard_s = 0.0
            return []
        self.recovery.second_replies += 1
        return _status_ids(bytes(ser.read(4096))) or [-1]

    @contextmanager
    def _exchange(self, servo_id: int, reply_bytes: int, *, reply: bool = True) -> Iterator[None]:
        """One transaction: settle first if due; after the answer (``reply``), the line must be
        quiet; any failed try puts the port into recovery."""
        try:
            if self._settle_due:
                self._settle()
            yield
            if reply:
                extra = self._quiet_after()
                if extra:
                    raise TryFailed(_second_reply_text(servo_id, extra))
        except TryFailed:
            self._failed(reply_bytes)
            raise

    # -- hooks ------------------------------------------------------------------------------
    def _fail(self, result: int) -> TryFailed:
        return TryFailed(_sdk_text(self._ph, result), timeout=result == COMM_RX_TIMEOUT)

    def _transact(self, tx: list[int], params: int) -> tuple[list[int], int]:
        """One request and its status packet, checked to carry ``params`` parameter bytes.

        The SDK takes the first status packet with the right ID, whatever its length: a late reply
        to an earlier request (say the empty status of a write) would be parsed as this reply,
        with CRC bytes as data. The length check turns that into a failed try instead.
        """
        with self._exchange(tx[_ID], STATUS_OVERHEAD + params):
            rx, result, error = self._ph.txRxPacket(self._port, tx)
            if result != COMM_SUCCESS:
                raise self._fail(result)
            _check_status(rx, params)
        return rx, int(error)

    def _ping(self, servo_id: int) -> tuple[tuple[int, int | None], int]:
        tx = [0] * 10
        tx[_ID], tx[_LEN_L], tx[_INST] = servo_id, 3, INST_PING
        rx, error = self._transact(tx, 3)
        return (rx[_P0 + 1] | (rx[_P0 + 2] << 8), rx[_P0 + 3]), error

    def _broadcast_ping(self) -> dict[int, tuple[int, int]]:
        if self._settle_due:
            self._settle()
        found, result = self._ph.broadcastPing(self._port)
        if result not in (COMM_SUCCESS, COMM_RX_TIMEOUT):
            logger.warning("broadcast ping on %s: %s; %d servos parsed before it",
                           self.describe_port(), _sdk_text(self._ph, result), len(found))
        return {int(sid): (int(v[0]), int(v[1])) for sid, v in found.items()}

    def _read(self, servo_id: int, address: int, length: int) -> tuple[bytes, int]:
        tx = [0] * 14                                   # as the SDK's readTxRx builds it
        tx[_ID], tx[_LEN_L], tx[_INST] = servo_id, 7, INST_READ
        tx[_P0:_P0 + 4] = [address & 0xFF, address >> 8, length & 0xFF, length >> 8]
        rx, error = self._transact(tx, length)
        return bytes(rx[_P0 + 1:_P0 + 1 + length]), error

    def _write(self, servo_id: int, address: int, data: bytes, *, ack: bool) -> int:
        if ack:                                         # as the SDK's writeTxRx builds it, reply checked
            n = len(data)
            tx = [0] * (n + 12)
            tx[_ID], tx[_LEN_L], tx[_LEN_H], tx[_INST] = servo_id, (n + 5) & 0xFF, (n + 5) >> 8, INST_WRITE
            tx[_P0:_P0 + 2 + n] = [address & 0xFF, address >> 8, *data]
            return self._transact(tx, 0)[1]
        with self._exchange(servo_id, STATUS_OVERHEAD, reply=False):
            result = self._ph.writeTxOnly(self._port, servo_id, address, len(data), list(data))
            if result != COMM_SUCCESS:
                raise self._fail(result)
        return 0

    def _sync_write(self, address: int, size: int, data: Mapping[int, bytes]) -> None:
        param: list[int] = []
        for sid, d in data.items():
            param.append(sid)
            param.extend(d)
        with self._exchange(BROADCAST_ID, STATUS_OVERHEAD, reply=False):
            result = self._ph.syncWriteTxOnly(self._port, address, size, param, len(param))
            if result != COMM_SUCCESS:
                raise self._fail(result)

    def _sync_read(self, address: int, length: int, ids: Sequence[int]
                   ) -> tuple[dict[int, bytes], dict[int, int], tuple[int, TryFailed] | None]:
        ids = list(ids)
        reply_bytes = STATUS_OVERHEAD + length
        with self._exchange(ids[0], reply_bytes, reply=False):     # settles first; a send failure counts
            result = self._ph.syncReadTx(self._port, address, length, ids, len(ids), False)
            if result != COMM_SUCCESS:
                self._port.is_using = False
                raise self._fail(result)
        got, errors, failure, suspect, done = self._sync_read_replies(length, ids)
        if done:                                        # every servo answered or was passed over
            extra = self._quiet_after()
            if extra:
                # a second status packet after the last answer: one of the answers may be a late
                # reply to an earlier read; none of this read's blocks can be trusted
                sid = suspect if suspect is not None else next((i for i in extra if i in got), ids[0])
                got, errors, failure = {}, {}, (sid, TryFailed(_second_reply_text(sid, extra)))
        if failure is not None:
            self._failed(reply_bytes)
        return got, errors, failure

    def _sync_read_replies(self, length: int, ids: list[int]
                           ) -> tuple[dict[int, bytes], dict[int, int], tuple[int, TryFailed] | None, int | None, bool]:
        """Read the status packets of one SYNC_READ: (blocks, error bytes, first failure, first
        servo whose reply came before its turn, whether the read got to its end)."""
        got: dict[int, bytes] = {}
        errors: dict[int, int] = {}
        order = {sid: k for k, sid in enumerate(ids)}
        first_missing: tuple[int, TryFailed] | None = None
        suspect: int | None = None
        k = 0
        while k < len(ids):
            # Replies come in list order. A reply from a LATER servo proves the expected one's
            # reply is lost: keep the later reply and go on, instead of discarding it (as the
            # SDK's readRx does) and waiting out the whole timeout for the lost one. (If it is
            # itself a late reply to an earlier read, the answers that follow it show that.)
            rx, result = self._ph.rxPacket(self._port, False)
            if result != COMM_SUCCESS:
                self._port.is_using = False
                return got, errors, first_missing or (ids[k], self._fail(result)), suspect, False
            pos = order.get(rx[_ID])
            if pos is None:
                continue                                # a packet of a servo not in this read
            if pos < k:                                 # a second packet of a servo already passed
                self._port.is_using = False
                self.recovery.second_replies += 1
                return {}, {}, (rx[_ID], TryFailed(_second_reply_text(rx[_ID], [rx[_ID]]))), suspect, False
            if pos > k and first_missing is None:
                suspect = rx[_ID]
                first_missing = (ids[k], TryFailed(f"no status packet (id {rx[_ID]}, later in the read, answered)",
                                                   timeout=True))
            try:
                _check_status(rx, length)
            except TryFailed as e:
                self._port.is_using = False
                return got, errors, first_missing or (rx[_ID], e), suspect, False
            sid = ids[pos]
            got[sid] = bytes(rx[_P0 + 1:_P0 + 1 + length])
            if rx[_P0]:
                errors[sid] = int(rx[_P0])
            k = pos + 1
        return got, errors, first_missing, suspect, True

    def _reboot(self, servo_id: int) -> int:
        tx = [0] * 10                                   # as the SDK's reboot builds it, reply checked
        tx[_ID], tx[_LEN_L], tx[_INST] = servo_id, 3, INST_REBOOT
        return self._transact(tx, 0)[1]


class EmulatedDynamixelBus(DynamixelSdkBus):
    """The same SDK backend connected to an in-process :class:`drivers.emulator.BusEmulator`.

    The emulator is started on open and stopped on close when this bus created it; pass
    ``emulator=`` to share one you manage yourself. ``wire_baud`` turns on the emulator's wire
    timing (replies take bytes·10/baud); None answers as fast as the host allows.
    """

    backend_name = "emulator"

    def __init__(self, robot: str | os.PathLike[str] = DEFAULT_ROBOT, *, wire_baud: int | None = None,
                 faults: Any = None, emulator: Any = None, num_retry: int = 2,
                 servo_names: Mapping[int, str] | None = None, status_return_level: int = 2,
                 latency_ms: float | None = None) -> None:
        super().__init__(port="", baud=wire_baud or 1_000_000, num_retry=num_retry, servo_names=servo_names,
                         status_return_level=status_return_level, latency_ms=latency_ms)
        self.robot = str(robot)
        self.wire_baud = wire_baud
        self.faults = faults
        self.emulator: Any = emulator
        self._owns_emulator = emulator is None

    def describe_port(self) -> str:
        return f"emulator {self.port_name or '(not started)'}"

    def _open(self) -> None:
        if self._owns_emulator:
            from drivers.emulator import emulator_for_robot   # lazy: only this backend needs it
            self.emulator = emulator_for_robot(self.robot, baud=self.wire_baud, faults=self.faults)
            self.port_name = self.emulator.start()
        else:
            self.port_name = self.emulator.port if getattr(self.emulator, "port", None) else self.emulator.start()
        try:
            super()._open()
        except BaseException:
            if self._owns_emulator:
                self.emulator.stop()
            raise

    def _close(self) -> None:
        try:
            super()._close()
        finally:
            if self._owns_emulator and self.emulator is not None:
                self.emulator.stop()
