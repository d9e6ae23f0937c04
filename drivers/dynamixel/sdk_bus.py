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
* The SDK's PortHandler opens 9600 .. 4 000 000 bps only: 4.5 Mbps (MX baud code 7) is refused.
* The FTDI USB latency timer (sysfs) above 1 ms caps every cycle; :func:`check_latency_timer` warns.
"""

from __future__ import annotations

import logging
import os
import select
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import serial
from dynamixel_sdk import COMM_RX_TIMEOUT, COMM_SUCCESS, PacketHandler, PortHandler
from dynamixel_sdk.port_handler import LATENCY_TIMER as SDK_LATENCY_MS

from drivers.bus import ServoBus, TryFailed
from drivers.errors import DriverInitError

__all__ = [
    "DEFAULT_ROBOT",
    "DynamixelSdkBus",
    "EmulatedDynamixelBus",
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
INST_PING, INST_READ = 0x01, 0x02


def _check_status_length(rx: list[int], params: int) -> None:
    got = (rx[_LEN_L] | (rx[_LEN_H] << 8)) - 4
    if got != params:
        raise TryFailed(f"status packet of id {rx[_ID]} carries {got} parameter bytes, expected {params} "
                        "(a late reply to an earlier request?)")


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

    # -- hooks ------------------------------------------------------------------------------
    def _fail(self, result: int) -> TryFailed:
        return TryFailed(_sdk_text(self._ph, result), timeout=result == COMM_RX_TIMEOUT)

    def _transact(self, tx: list[int], params: int) -> tuple[list[int], int]:
        """One request and its status packet, checked to carry ``params`` parameter bytes.

        The SDK takes the first status packet with the right ID, whatever its length: a late reply
        to an earlier request (say the empty status of a write) would be parsed as this reply,
        with CRC bytes as data. The length check turns that into a failed try instead.
        """
        rx, result, error = self._ph.txRxPacket(self._port, tx)
        if result != COMM_SUCCESS:
            raise self._fail(result)
        _check_status_length(rx, params)
        return rx, int(error)

    def _ping(self, servo_id: int) -> tuple[tuple[int, int | None], int]:
        tx = [0] * 10
        tx[_ID], tx[_LEN_L], tx[_INST] = servo_id, 3, INST_PING
        rx, error = self._transact(tx, 3)
        return (rx[_P0 + 1] | (rx[_P0 + 2] << 8), rx[_P0 + 3]), error

    def _broadcast_ping(self) -> dict[int, tuple[int, int]]:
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
        if ack:
            result, error = self._ph.writeTxRx(self._port, servo_id, address, len(data), list(data))
        else:
            result, error = self._ph.writeTxOnly(self._port, servo_id, address, len(data), list(data)), 0
        if result != COMM_SUCCESS:
            raise self._fail(result)
        return int(error)

    def _sync_write(self, address: int, size: int, data: Mapping[int, bytes]) -> None:
        param: list[int] = []
        for sid, d in data.items():
            param.append(sid)
            param.extend(d)
        result = self._ph.syncWriteTxOnly(self._port, address, size, param, len(param))
        if result != COMM_SUCCESS:
            raise self._fail(result)

    def _sync_read(self, address: int, length: int, ids: Sequence[int]
                   ) -> tuple[dict[int, bytes], dict[int, int], tuple[int, TryFailed] | None]:
        ids = list(ids)
        result = self._ph.syncReadTx(self._port, address, length, ids, len(ids), False)
        if result != COMM_SUCCESS:
            self._port.is_using = False
            raise self._fail(result)
        got: dict[int, bytes] = {}
        errors: dict[int, int] = {}
        order = {sid: k for k, sid in enumerate(ids)}
        first_missing: tuple[int, TryFailed] | None = None
        k = 0
        while k < len(ids):
            # Replies come in list order. A reply from a LATER servo proves the expected one's
            # reply is lost: keep the later reply and go on, instead of discarding it (as the
            # SDK's readRx does) and waiting out the whole timeout for the lost one.
            rx, result = self._ph.rxPacket(self._port, False)
            if result != COMM_SUCCESS:
                self._port.is_using = False
                return got, errors, first_missing or (ids[k], self._fail(result))
            pos = order.get(rx[_ID])
            if pos is None or pos < k:
                continue                                # a stray or late packet: not for this read
            if pos > k and first_missing is None:
                first_missing = (ids[k], TryFailed(f"no status packet (id {rx[_ID]}, later in the read, answered)",
                                                   timeout=True))
            try:
                _check_status_length(rx, length)
            except TryFailed as e:
                self._port.is_using = False
                return got, errors, first_missing or (rx[_ID], e)
            sid = ids[pos]
            got[sid] = bytes(rx[_P0 + 1:_P0 + 1 + length])
            if rx[_P0]:
                errors[sid] = int(rx[_P0])
            k = pos + 1
        return got, errors, first_missing

    def _reboot(self, servo_id: int) -> int:
        result, error = self._ph.reboot(self._port, servo_id)
        if result != COMM_SUCCESS:
            raise self._fail(result)
        return int(error)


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
