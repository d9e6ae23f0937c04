"""The emulated Protocol 2.0 bus: servos behind a pseudo-terminal that dynamixel-sdk opens as a U2D2.

Transport: ``os.openpty()``, the slave put in raw mode and kept open by the emulator (else the
master read fails with EIO once a client closes the port); a reader thread ``select()``s on the
master, decodes requests with :class:`~drivers.dynamixel.protocol.PacketDecoder` and writes the
status packets back at once, in ID order (list order for SYNC_READ / BULK_READ).

Clock: simulated time :attr:`BusEmulator.sim_time_s` advances only through :meth:`advance` (tests:
deterministic) and, when ``realtime=True`` (the default), also through a background thread that
steps the physics by the wall-clock time elapsed, every ``clock_period_s``, while started.

Like the real bus, only the servo with a request's id answers: an id 0xFE (broadcast) or an
absent id inside a SYNC_READ / BULK_READ / SYNC_WRITE / BULK_WRITE list addresses nobody, and a
servo listed twice in a read list answers once (at its first entry). The serve loop never
blocks: a client that does not read its replies loses them (as bytes sent on a wire nobody
listens to; ``stats.dropped_reply_bytes``), and a frame that stays incomplete for
``frame_timeout_s`` is dropped, so the decoder resynchronises after garbage as the firmware does.

Late replies (:meth:`FaultInjector.delay_replies`): a late status packet, and the replies queued
behind it in the same read, are held by the serve thread and written either when their simulated
delay has passed or, at the latest, just before the replies to the next request, in the same
write (a late reply never overtakes a later one; the host has already flushed its input then).

Wire timing (``baud`` set): a request occupies the wire for ``len*10/baud`` seconds from when it
arrives (or from when the previous traffic ends), then each reply follows its servo's Return
Delay Time (2 us/count) and takes ``len*10/baud``; each reply is written when its last byte would
have arrived. The pty itself ignores the baud rate.
"""

from __future__ import annotations

import errno
import logging
import os
import select
import struct
import threading
import time
import tty
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass

from drivers.dynamixel.protocol import (
    ALERT_BIT,
    BROADCAST_ID,
    BadPacket,
    MAX_ID,
    ErrorNumber,
    Instruction,
    Packet,
    PacketDecoder,
    encode_status,
)
from drivers.dynamixel.tables import BAUD_CODES, HW_ERROR_NAMES, Reg
from drivers.emulator.faults import FaultInjector, FaultPlan
from drivers.emulator.params import ServoParams
from drivers.emulator.physics import Shaft
from drivers.emulator.servo import EmulatedServo

__all__ = ["BAUD_TO_CODE", "LOCKSTEP_REPLY_LATENCY_MS", "BusEmulator", "BusStats"]

logger = logging.getLogger(__name__)

_READS = (Instruction.READ, Instruction.SYNC_READ, Instruction.BULK_READ,
          Instruction.FAST_SYNC_READ, Instruction.FAST_BULK_READ)
#: Reply latency allowance [ms per direction] for a client of a LOCKSTEP emulator (see
#: :attr:`BusEmulator.reply_latency_ms`): its timeouts are then about 2 s.
LOCKSTEP_REPLY_LATENCY_MS = 1000.0
#: bit/s -> Baud Rate(8) code.
BAUD_TO_CODE = {bps: code for code, bps in BAUD_CODES.items()}


@dataclass
class BusStats:
    """Counters of one emulator run (read them under no lock; they are plain ints)."""

    requests: int = 0
    replies: int = 0
    crc_errors: int = 0
    garbage_bytes: int = 0
    bytes_in: int = 0
    bytes_out: int = 0
    dropped_reply_bytes: int = 0     # replies the client did not read in time (pty buffer full)
    stale_frames: int = 0            # incomplete frames dropped after frame_timeout_s
    clock_errors: int = 0            # exceptions caught in the clock thread (logged)


class _LateReply(bytes):
    """A status packet the fault injector made late (``delay_s``: None = until the next request)."""

    delay_s: float | None = None


class BusEmulator:
    """A Protocol 2.0 bus of emulated MX-106(2.0) servos.

    ``couplings`` lists groups of servo ids that drive one shaft (a paired joint); servos whose
    :attr:`ServoParams.shaft` names match are coupled too, and the shaft takes that name.
    ``baud``: wire timing in bit/s (None: answer as fast as the host can); it also sets every
    servo's Baud Rate(8) code unless ``baud_code`` is given.
    """

    def __init__(self, servos: Sequence[ServoParams], *, baud: int | None = None,
                 faults: FaultPlan | None = None, couplings: Iterable[Sequence[int]] = (),
                 realtime: bool = True, clock_period_s: float = 0.01, max_step_s: float = 0.02,
                 baud_code: int | None = None, frame_timeout_s: float = 0.01, write_timeout_s: float = 0.05):
        if not servos:
            raise ValueError("an emulated bus needs at least one servo")
        ids = [p.id for p in servos]
        dup = sorted({i for i in ids if ids.count(i) > 1})
        if dup:
            raise ValueError(f"servo ids {dup} appear more than once")
        if baud is not None and baud <= 0:
            raise ValueError(f"baud must be > 0 bit/s, got {baud}")
        if baud_code is None:
            baud_code = BAUD_TO_CODE.get(baud, 3) if baud is not None else 3
        self.baud = baud
        self.realtime = realtime
        self.clock_period_s = clock_period_s
        self.max_step_s = max_step_s
        self._lock = threading.RLock()
        self._servos: dict[int, EmulatedServo] = {}  # by the id they were created with
        for p in servos:
            self._servos[p.id] = EmulatedServo(p, baud_code=baud_code)
        self._shafts: dict[str, Shaft] = {}
        self._shaft_of: dict[int, Shaft] = {}
        self._build_shafts(servos, couplings)
        self._by_bus_id: dict[int, list[EmulatedServo]] = {}
        self._rebuild_ids()
        self.sim_time_s = 0.0
        self.stats = BusStats()
        self.faults = FaultInjector(self._lock, self.servo, lambda: list(self._servos),
                                    lambda: self.sim_time_s, seed=faults.seed if faults else 0)
        if faults is not None:
            self.faults.apply_plan(faults)
        if not frame_timeout_s > 0 or not write_timeout_s > 0:
            raise ValueError(f"frame_timeout_s and write_timeout_s must be > 0, got {frame_timeout_s}, "
                             f"{write_timeout_s}")
        self.frame_timeout_s = frame_timeout_s
        self.write_timeout_s = write_timeout_s
        self._decoder = PacketDecoder(frame_timeout_s=frame_timeout_s)
        self._master: int | None = None
        self._slave: int | None = None
        self._wake_r: int | None = None
        self._wake_w: int | None = None
        self._threads: list[threading.Thread] = []
        self._stop = threading.Event()
        self._bus_free = 0.0
        self._held: list[tuple[bytes, float]] = []      # late replies not yet written (serve thread only)
        self._held_due: float | None = None             # simulated time they go out (None: next request)
        self._step_hooks: list[Callable[[float], None]] = []
        self.port: str | None = None

    # -- construction helpers ----------------------------------------------------------------
    def _build_shafts(self, params: Sequence[ServoParams], couplings: Iterable[Sequence[int]]) -> None:
        groups: dict[str, list[int]] = {}
        for p in params:
            if p.shaft is not None:
                groups.setdefault(p.shaft, []).append(p.id)
        for grp in couplings:
            grp = list(grp)
            unknown = [i for i in grp if i not in self._servos]
            if unknown:
                raise ValueError(f"coupling {grp} names servo ids {unknown} that are not on the bus")
            groups.setdefault("+".join(str(i) for i in grp), []).extend(grp)
        for p in params:
            if not any(p.id in g for g in groups.values()):
                groups[f"servo{p.id}"] = [p.id]
        for name, members in groups.items():
            members = list(dict.fromkeys(members))
            taken = [i for i in members if i in self._shaft_of]
            if taken:
                raise ValueError(f"servo(s) {taken} are coupled to two shafts ({name} and "
                                 f"{self._shaft_of[taken[0]].name})")
            servos = [self._servos[i] for i in members]
            shaft = Shaft(name, servos, angle_rad=servos[0].params.initial_shaft_angle_rad)
            shaft.refresh(0.0)
            for s in servos:
                s.snap_turns()
            shaft.refresh(0.0)
            for s in servos:
                s.poke(Reg.GOAL_POSITION, s.read(Reg.PRESENT_POSITION))
            self._shafts[name] = shaft
            for i in members:
                self._shaft_of[i] = shaft

    def _rebuild_ids(self) -> None:
        by: dict[int, list[EmulatedServo]] = {}
        for s in sorted(self._servos.values(), key=lambda s: s.id):
            by.setdefault(s.id, []).append(s)
        self._by_bus_id = by

    # -- public API ----------------------------------------------------------------------------
    def servo(self, servo_id: int) -> EmulatedServo:
        """The emulated servo created with ``servo_id`` (its table may since carry another ID)."""
        try:
            return self._servos[servo_id]
        except KeyError:
            raise ValueError(f"no emulated servo with id {servo_id}; ids on this bus: "
                             f"{sorted(self._servos)}") from None

    @property
    def servo_ids(self) -> list[int]:
        return sorted(self._servos)

    @property
    def shafts(self) -> Mapping[str, Shaft]:
        return self._shafts

    def shaft(self, key: str | int) -> Shaft:
        """A shaft by name (joint name for :func:`emulator_for_robot`) or by one of its servo ids."""
        if isinstance(key, int):
            self.servo(key)
            return self._shaft_of[key]
        try:
            return self._shafts[key]
        except KeyError:
            raise ValueError(f"no shaft named {key!r}; shafts: {sorted(self._shafts)}") from None

    def set_external_torque(self, target: str | int | Iterable[int], torque_nm: float) -> None:
        """Apply a load [N·m] to the shaft(s) of a joint name, a servo id or several servo ids,
        in the shaft (joint) frame. Replaces any previous load on those shafts."""
        if isinstance(target, (str, int)):
            shafts = [self.shaft(target)]
        else:
            shafts = list({id(sh): sh for sh in (self.shaft(i) for i in target)}.values())
        with self._lock:
            for sh in shafts:
                sh.external_torque_nm = float(torque_nm)

    def add_step_hook(self, fn: Callable[[float], None]) -> None:
        """Call ``fn(dt_s)`` in every physics step, with the bus lock held, after the faults due
        have fired and the clock has moved, and BEFORE the shafts step. What holds a joint from
        outside (the robot body, :mod:`silvia.sim`) sets its shafts there
        (:meth:`Shaft.clamp`), so the servos publish position, current and heat at that state in
        the same step. Hooks run in the order they were added; an exception stops the step."""
        with self._lock:
            self._step_hooks.append(fn)

    def remove_step_hook(self, fn: Callable[[float], None]) -> None:
        with self._lock:
            self._step_hooks.remove(fn)

    @property
    def lock(self) -> threading.RLock:
        """The bus lock (hold it to read several servos or shafts as one consistent snapshot)."""
        return self._lock

    def advance(self, dt_s: float) -> None:
        """Step the physics by ``dt_s`` seconds of simulated time (in steps of at most max_step_s)."""
        if dt_s < 0:
            raise ValueError(f"dt_s must be >= 0, got {dt_s}")
        with self._lock:
            self._step(dt_s)

    def _step(self, dt_s: float) -> None:
        remaining = dt_s
        while remaining > 1e-12:
            h = min(self.max_step_s, remaining)
            self.faults.fire_due(self.sim_time_s)
            self.sim_time_s += h
            for hook in self._step_hooks:
                hook(h)
            for sh in self._shafts.values():
                sh.step(h, self.sim_time_s)
                if sh.tripped:
                    for sid, bits in sh.tripped:
                        names = [n for b, n in HW_ERROR_NAMES.items() if bits & b]
                        logger.warning("emulated servo %s tripped %s at t=%.3f s", sid, names, self.sim_time_s)
                    sh.tripped.clear()
            remaining -= h
        self.faults.fire_due(self.sim_time_s)

    def handle_bytes(self, data: bytes) -> bytes:
        """Decode ``data`` as if it arrived on the wire and return every reply byte (no pty, no
        wire timing, and no lateness: a late reply is returned at once): for tests and fuzzing of
        the frame handler. Keeps its own decoder state."""
        decoder = self.__dict__.setdefault("_direct_decoder", PacketDecoder())
        out = bytearray()
        for item in decoder.feed(data):
            with self._lock:
                out += b"".join(r for r, _ in self._dispatch(item))
        return bytes(out)

    def start(self) -> str:
        """Open the pty and start serving; returns the port path for ``PortHandler(port)``."""
        if self._master is not None:
            raise RuntimeError("emulator already started")
        master, slave = os.openpty()
        tty.setraw(slave)
        os.set_blocking(master, False)
        self._master, self._slave = master, slave
        self._wake_r, self._wake_w = os.pipe()
        self.port = os.ttyname(slave)
        self._stop.clear()
        t = threading.Thread(target=self._serve, name=f"dxl-emu-{self.port}", daemon=True)
        self._threads = [t]
        if self.realtime:
            self._threads.append(threading.Thread(target=self._clock, name="dxl-emu-clock", daemon=True))
        for th in self._threads:
            th.start()
        logger.info("emulated bus with %d servos on %s (baud %s)", len(self._servos), self.port, self.baud)
        return self.port

    def stop(self) -> None:
        """Stop serving and close the pty. Safe to call twice."""
        if self._master is None:
            return
        self._stop.set()
        assert self._wake_w is not None
        os.write(self._wake_w, b"x")
        for th in self._threads:
            th.join(timeout=2.0)
        for fd in (self._master, self._slave, self._wake_r, self._wake_w):
            if fd is not None:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self._master = self._slave = self._wake_r = self._wake_w = None
        self._threads = []
        self._held = []

    @property
    def running(self) -> bool:
        return self._master is not None

    @property
    def reply_latency_ms(self) -> float | None:
        """The ``latency_ms`` a client's DynamixelSdkBus should use on this emulator's port.

        Lockstep (``realtime=False``): simulated time does not move while a reply is late, so a
        reply timeout measures only the host: the serve thread of an in-process emulator can be
        starved for 0.2 s on a loaded machine (measured at load 13 on 2 cores), and the SDK's
        34 ms timeout then fails a healthy servo. Lockstep clients wait up to about 2 s
        (:data:`LOCKSTEP_REPLY_LATENCY_MS`); a servo that never answers (a silence fault) costs
        that much per try. Realtime: None, the port's own latency (the loop's timing is real).
        """
        return None if self.realtime else LOCKSTEP_REPLY_LATENCY_MS

    def __enter__(self) -> "BusEmulator":
        if not self.running:
            self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # -- threads ---------------------------------------------------------------------------------
    def _clock(self) -> None:
        last = time.monotonic()
        while not self._stop.wait(self.clock_period_s):
            now = time.monotonic()
            try:
                self._catch_up(now - last)
            except Exception:  # noqa: BLE001 - a frozen clock would serve frozen values: log, go on
                self.stats.clock_errors += 1
                logger.exception("emulated bus %s: physics step failed at t=%.3f s", self.port, self.sim_time_s)
            last = now

    def _catch_up(self, dt_s: float) -> None:
        """Step ``dt_s`` of wall time in steps of at most ``max_step_s``, taking the bus lock for
        ONE step at a time and yielding between them. On a loaded host a step (with the robot body
        behind it) takes longer and the clock falls behind; holding the lock for the whole catch-up
        kept the serve thread from answering for that long (measured: daemon bring-up pings lost
        after 6 tries on 17 of 36 servos at load 17). The same steps as one ``_step(dt_s)``."""
        remaining = dt_s
        while remaining > 1e-12 and not self._stop.is_set():
            h = min(self.max_step_s, remaining)
            with self._lock:
                self._step(h)
            remaining -= h
            if remaining > 1e-12:
                time.sleep(0)   # let a waiting serve thread take the lock (and the GIL) between steps

    def _serve(self) -> None:
        master, wake = self._master, self._wake_r
        assert master is not None and wake is not None
        while not self._stop.is_set():
            if self._held and self._held_due is not None and self.sim_time_s >= self._held_due:
                held, self._held = self._held, []
                self._transmit(held, time.perf_counter(), 0)
            wait = 0.5 if not self._held or self._held_due is None else min(0.5, self.clock_period_s / 4)
            try:
                ready, _, _ = select.select([master, wake], [], [], wait)
            except OSError:
                return
            if wake in ready:
                return
            if master not in ready:
                continue
            try:
                chunk = os.read(master, 4096)
            except BlockingIOError:
                continue
            except OSError as e:
                if e.errno == errno.EIO:
                    time.sleep(0.01)
                    continue
                logger.error("emulated bus %s: reading the pty failed: %s", self.port, e)
                return
            t_in = time.perf_counter()
            self.stats.bytes_in += len(chunk)
            for item in self._decoder.feed(chunk, now=time.monotonic()):
                try:
                    with self._lock:
                        replies = self._dispatch(item)
                except Exception:  # a bug must not silently kill the bus: log it, go on serving
                    logger.exception("emulated bus %s: request %r failed", self.port, item)
                    continue
                wire = item.wire_length if isinstance(item, Packet) else len(item.data)
                self._transmit(self._route_late(replies), t_in, wire)
            self.stats.crc_errors = self._decoder.crc_errors
            self.stats.garbage_bytes = self._decoder.garbage_bytes
            self.stats.stale_frames = self._decoder.stale_frames

    def _route_late(self, replies: list[tuple[bytes, float]]) -> list[tuple[bytes, float]]:
        """What goes out now for one request: the held late replies first (FIFO), then this
        request's replies up to the first late one; that one and the rest are held."""
        out, self._held = self._held, []
        late = next((k for k, (pkt, _) in enumerate(replies) if isinstance(pkt, _LateReply)), None)
        if late is None:
            return out + replies
        delay = replies[late][0].delay_s  # type: ignore[attr-defined]
        self._held = [(bytes(p), r) for p, r in replies[late:]]
        self._held_due = None if delay is None else self.sim_time_s + delay
        logger.debug("emulated bus %s: %d replies held late (%s)", self.port, len(self._held),
                     "until the next request" if delay is None else f"{delay:g} s")
        return out + replies[:late]

    def _transmit(self, replies: list[tuple[bytes, float]], t_in: float, request_len: int) -> None:
        if self.baud is None:
            if replies:
                self._write(b"".join(r for r, _ in replies))
            return
        t_byte = 10.0 / self.baud
        t = max(t_in, self._bus_free) + request_len * t_byte
        pending = bytearray()
        for pkt, rdt in replies:
            t += rdt + len(pkt) * t_byte
            wait = t - time.perf_counter()
            if wait > 2e-4:
                if pending:
                    self._write(bytes(pending))
                    pending.clear()
                time.sleep(wait)
            pending += pkt
        if pending:
            wait = t - time.perf_counter()
            if wait > 0:
                time.sleep(wait)
            self._write(bytes(pending))
        self._bus_free = t

    def _write(self, data: bytes) -> None:
        master = self._master
        if master is None:
            return
        view = memoryview(data)
        deadline = time.monotonic() + self.write_timeout_s
        while view:
            try:
                n = os.write(master, view)
            except BlockingIOError:
                # The client is not reading (pty buffer full). A servo transmits anyway and the
                # bytes are lost; waiting for ever would stop the serve loop reading requests.
                left = deadline - time.monotonic()
                if self._stop.is_set() or left <= 0:
                    self.stats.dropped_reply_bytes += len(view)
                    logger.debug("emulated bus %s: client not reading, %d reply bytes dropped", self.port, len(view))
                    return
                select.select([], [master], [], min(left, 0.01))
                continue
            except OSError:
                return
            self.stats.bytes_out += n
            view = view[n:]

    # -- protocol --------------------------------------------------------------------------------
    def _answers(self, s: EmulatedServo, instruction: int) -> bool:
        """Status Return Level: 0 PING only, 1 also reads, 2 everything."""
        if instruction == Instruction.PING:
            return True
        level = s.status_return_level
        return level >= 2 or (level == 1 and instruction in _READS)

    def _reply(self, s: EmulatedServo, error: int, params: bytes = b"", *,
               reply_id: int | None = None) -> list[tuple[bytes, float]]:
        if s.hardware_error:
            error |= ALERT_BIT
        pkt = encode_status(s.id if reply_id is None else reply_id, error, params)
        pkt = self.faults.filter_reply(s.params.id, pkt)
        if pkt is None:
            return []
        late, delay = self.faults.late_delay(s.params.id)
        if late:
            pkt = _LateReply(pkt)
            pkt.delay_s = delay
        self.stats.replies += 1
        return [(pkt, s.return_delay_s)]

    def _listed(self, dxl_id: int) -> list[EmulatedServo]:
        """Servos with ``dxl_id`` as an entry of a SYNC/BULK list: 0xFE there addresses nobody."""
        if not 0 <= dxl_id <= MAX_ID:
            return []
        return self._targets(dxl_id)

    def _targets(self, dxl_id: int) -> list[EmulatedServo]:
        """Servos listening to ``dxl_id`` (silenced ones hear nothing)."""
        silenced = self.faults.silenced
        if dxl_id == BROADCAST_ID:
            servos = [s for lst in self._by_bus_id.values() for s in lst]
        else:
            servos = self._by_bus_id.get(dxl_id, [])
        return [s for s in servos if s.params.id not in silenced]

    def _dispatch(self, item: Packet | BadPacket) -> list[tuple[bytes, float]]:
        if isinstance(item, BadPacket):
            if item.kind == "crc" and item.id is not None and item.id != BROADCAST_ID:
                out: list[tuple[bytes, float]] = []
                for s in self._targets(item.id):
                    if item.instruction is not None and self._answers(s, item.instruction):
                        out += self._reply(s, ErrorNumber.CRC)
                return out
            return []
        pkt = item
        if pkt.instruction == Instruction.STATUS:
            return []
        self.stats.requests += 1
        if pkt.id == BROADCAST_ID:
            return self._broadcast(pkt)
        out = []
        for s in self._targets(pkt.id):
            out += self._unicast(s, pkt)
        return out

    def _unicast(self, s: EmulatedServo, pkt: Packet) -> list[tuple[bytes, float]]:
        inst, p = pkt.instruction, pkt.params
        answer = self._answers(s, inst)
        if inst == Instruction.PING:
            model = s.read(Reg.MODEL_NUMBER)
            return self._reply(s, 0, struct.pack("<HB", model, s.read(Reg.FIRMWARE_VERSION)))
        if inst == Instruction.READ:
            if len(p) != 4:
                return self._reply(s, ErrorNumber.DATA_LENGTH) if answer else []
            addr, length = struct.unpack("<HH", p)
            err, data = s.read_bytes(addr, length)
            return self._reply(s, err, data) if answer else []
        if inst == Instruction.WRITE:
            if len(p) < 3:
                return self._reply(s, ErrorNumber.DATA_LENGTH) if answer else []
            addr = p[0] | (p[1] << 8)
            old_id = s.id   # a write of the ID is acknowledged under the ID it was sent to
            err = s.write_bytes(addr, bytes(p[2:]))
            self._after_write(s)
            return self._reply(s, err, reply_id=old_id) if answer else []
        if inst == Instruction.REG_WRITE:
            if len(p) < 3:
                return self._reply(s, ErrorNumber.DATA_LENGTH) if answer else []
            addr = p[0] | (p[1] << 8)
            err, _ = s.stage_write(addr, bytes(p[2:]))
            if not err:
                s.registered = (addr, bytes(p[2:]))
                s.table[Reg.REGISTERED_INSTRUCTION.address] = 1
            return self._reply(s, err) if answer else []
        if inst == Instruction.ACTION:
            if s.registered is None:
                return self._reply(s, ErrorNumber.INSTRUCTION) if answer else []
            err = self._action(s)
            return self._reply(s, err) if answer else []
        if inst == Instruction.REBOOT:
            out = self._reply(s, 0) if answer else []
            self._reboot(s)
            return out
        if inst == Instruction.FACTORY_RESET:
            mode = p[0] if p else 0xFF
            if mode not in (0x01, 0x02, 0xFF):
                return self._reply(s, ErrorNumber.DATA_RANGE) if answer else []
            out = self._reply(s, 0) if answer else []
            s.factory_reset(mode)
            self._shaft_of[s.params.id].refresh(self.sim_time_s)
            self._rebuild_ids()
            return out
        if inst == Instruction.CLEAR:
            err = s.clear_multi_turn(bytes(p))
            return self._reply(s, err) if answer else []
        return self._reply(s, ErrorNumber.INSTRUCTION) if answer else []

    def _action(self, s: EmulatedServo) -> int:
        assert s.registered is not None
        addr, data = s.registered
        s.registered = None
        s.table[Reg.REGISTERED_INSTRUCTION.address] = 0
        err = s.write_bytes(addr, data)
        self._after_write(s)
        return err

    def _reboot(self, s: EmulatedServo) -> None:
        s.reboot()
        self._shaft_of[s.params.id].refresh(self.sim_time_s)
        s.poke(Reg.GOAL_POSITION, s.read(Reg.PRESENT_POSITION))
        logger.info("emulated servo %s rebooted", s.id)

    def _after_write(self, s: EmulatedServo) -> None:
        if s.id not in self._by_bus_id or s not in self._by_bus_id[s.id]:
            self._rebuild_ids()

    def _broadcast(self, pkt: Packet) -> list[tuple[bytes, float]]:
        inst, p = pkt.instruction, pkt.params
        if inst == Instruction.PING:
            out: list[tuple[bytes, float]] = []
            for s in self._targets(BROADCAST_ID):
                out += self._unicast(s, pkt)
            return out
        if inst == Instruction.SYNC_READ:
            if len(p) < 5:
                return []
            addr, length = struct.unpack("<HH", p[:4])
            out = []
            for dxl_id in dict.fromkeys(p[4:]):          # each servo answers once, at its first entry
                for s in self._listed(dxl_id):
                    if self._answers(s, inst):
                        err, data = s.read_bytes(addr, length)
                        out += self._reply(s, err, data)
            return out
        if inst == Instruction.SYNC_WRITE:
            blocks = _sync_write_blocks(p) or _sync_write_blocks(pkt.raw_params)
            if blocks is None:
                logger.debug("malformed SYNC_WRITE ignored (%d parameter bytes)", len(p))
                return []
            addr, items = blocks
            for dxl_id, data in items:
                for s in self._listed(dxl_id):
                    s.write_bytes(addr, data)
                    self._after_write(s)
            return []
        if inst == Instruction.BULK_READ:
            if len(p) % 5 or not p:
                return []
            out = []
            seen: set[int] = set()
            for k in range(0, len(p), 5):
                dxl_id, addr, length = struct.unpack("<BHH", p[k:k + 5])
                if dxl_id in seen:
                    continue
                seen.add(dxl_id)
                for s in self._listed(dxl_id):
                    if self._answers(s, inst):
                        err, data = s.read_bytes(addr, length)
                        out += self._reply(s, err, data)
            return out
        if inst == Instruction.BULK_WRITE:
            items = _bulk_write_blocks(p) or _bulk_write_blocks(pkt.raw_params)
            if items is None:
                logger.debug("malformed BULK_WRITE ignored (%d parameter bytes)", len(p))
                return []
            for dxl_id, addr, data in items:
                for s in self._listed(dxl_id):
                    s.write_bytes(addr, data)
                    self._after_write(s)
            return []
        if inst == Instruction.WRITE and len(p) >= 3:
            addr = p[0] | (p[1] << 8)
            for s in self._targets(BROADCAST_ID):
                s.write_bytes(addr, bytes(p[2:]))
                self._after_write(s)
            return []
        if inst == Instruction.REG_WRITE and len(p) >= 3:
            addr = p[0] | (p[1] << 8)
            for s in self._targets(BROADCAST_ID):
                if not s.stage_write(addr, bytes(p[2:]))[0]:
                    s.registered = (addr, bytes(p[2:]))
                    s.table[Reg.REGISTERED_INSTRUCTION.address] = 1
            return []
        if inst == Instruction.ACTION:
            for s in self._targets(BROADCAST_ID):
                if s.registered is not None:
                    self._action(s)
            return []
        if inst == Instruction.REBOOT:
            for s in self._targets(BROADCAST_ID):
                self._reboot(s)
            return []
        if inst == Instruction.CLEAR:
            for s in self._targets(BROADCAST_ID):
                s.clear_multi_turn(bytes(p))
            return []
        # FACTORY_RESET 0xFF by broadcast is ignored by MX(2.0) FW42+; FAST_* reads are not emulated.
        if inst == Instruction.FACTORY_RESET and p and p[0] in (0x01, 0x02):
            for s in self._targets(BROADCAST_ID):
                s.factory_reset(p[0])
                self._shaft_of[s.params.id].refresh(self.sim_time_s)
            self._rebuild_ids()
        return []


def _sync_write_blocks(p: bytes) -> tuple[int, list[tuple[int, bytes]]] | None:
    if len(p) < 4:
        return None
    addr, length = struct.unpack("<HH", p[:4])
    body = p[4:]
    if length == 0 or not body or len(body) % (length + 1):
        return None
    return addr, [(body[k], bytes(body[k + 1:k + 1 + length])) for k in range(0, len(body), length + 1)]


def _bulk_write_blocks(p: bytes) -> list[tuple[int, int, bytes]] | None:
    out = []
    k = 0
    while k < len(p):
        if k + 5 > len(p):
            return None
        dxl_id, addr, length = struct.unpack("<BHH", p[k:k + 5])
        if k + 5 + length > len(p):
            return None
        out.append((dxl_id, addr, bytes(p[k + 5:k + 5 + length])))
        k += 5 + length
    return out or None
