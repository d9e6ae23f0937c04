"""The CAN safety channel: operator e-stop and heartbeat, optional toe force sensors (python-can).

What must not depend on the servo bus travels on CAN. This module is the ONE place where the
message IDs and byte layouts are defined (docs/drivers.md repeats this table). All IDs are
standard 11-bit; a lower ID wins arbitration, so the e-stop has the lowest. Multi-byte fields are
little-endian.

======  ===============  =====================  ===  ==================================================
ID      name             from -> to             DLC  bytes
======  ===============  =====================  ===  ==================================================
0x001   ESTOP            operator -> robot      2    [0] command: 0xA5 STOP (latches), 0x5A RELEASE;
                                                     [1] sequence counter (uint8, wraps)
0x010   HEARTBEAT        operator -> robot      2    [0] counter (uint8, must change every frame);
                                                     [1] flags: bit0 e-stop button pressed
0x100   TOE_FORCE + k    toe sensor of leg k    8    [0:2] fx, [2:4] fy, [4:6] fz: int16, 0.01 N
        (k = 0..5 in                                 (±327.67 N), sensor frame; [6] counter (uint8);
        LF LM LR RF RM RR)                           [7] status: bit0 contact, bit1 sensor fault
======  ===============  =====================  ===  ==================================================

Receiving side (:class:`SafetyMonitor`, a ``can.Listener`` on a ``can.Notifier``): reports
events (:class:`SafetyEvent`) through a thread-safe queue and an optional callback, and a
:meth:`SafetyMonitor.state` snapshot, for the executor to act on (hold, not limp):

* E-stop is asserted by an ESTOP STOP frame or by the heartbeat's bit0, and latches until an
  ESTOP RELEASE frame arrives while the latest heartbeat's bit0 is clear.
* A malformed ESTOP frame (wrong length or command byte) is treated as STOP: fail safe.
* A heartbeat's e-stop flag is honoured in EVERY frame that carries byte 1 (also a frame of the
  wrong length or with a stale counter): a malformed heartbeat may still be a pressed button.
* A heartbeat counts as a sign of life only if its counter advances (by 1 .. ``MAX_COUNTER_SKIP``
  modulo 256): a frozen sender repeating one frame, or a replay of two frames alternately, is a
  lost operator. No fresh heartbeat for ``heartbeat_timeout_s`` -> HEARTBEAT_LOST; the next fresh
  one -> HEARTBEAT_OK.

Ordering and load: the receive thread (the Notifier's) only decodes and updates the state, so
:meth:`SafetyMonitor.state` shows an e-stop as soon as its frame is read, whatever is queued.
Events go to bounded queues (one for :meth:`SafetyMonitor.get_event`, one feeding ``on_event``
on its own dispatcher thread, so a slow callback never delays reception). Safety events (ESTOP,
ESTOP_RELEASED, HEARTBEAT_LOST, HEARTBEAT_OK) take a priority lane that is served first and
never drops an ESTOP; other events (MALFORMED, TOE_SENSOR_FAULT) share a bounded lane whose
oldest entry is dropped, and counted, when it is full. MALFORMED is logged at most once a second.

Sending side (:class:`OperatorStation`): the operator station's heartbeat via
``bus.send_periodic`` with a counter advanced by ``modifier_callback``, plus e-stop press/release.
"""

from __future__ import annotations

import enum
import logging
import math
import struct
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType, TracebackType

import can

__all__ = [
    "EventQueue",
    "MAX_COUNTER_SKIP",
    "ESTOP_ID",
    "ESTOP_RELEASE",
    "ESTOP_STOP",
    "HEARTBEAT_ID",
    "LEG_ORDER",
    "TOE_FORCE_BASE_ID",
    "EventKind",
    "OperatorStation",
    "SafetyEvent",
    "SafetyMonitor",
    "SafetyState",
    "ToeForce",
    "decode_toe_force",
    "encode_estop",
    "encode_heartbeat",
    "encode_toe_force",
]

logger = logging.getLogger(__name__)

ESTOP_ID = 0x001
HEARTBEAT_ID = 0x010
TOE_FORCE_BASE_ID = 0x100
LEG_ORDER: tuple[str, ...] = ("LF", "LM", "LR", "RF", "RM", "RR")
ESTOP_STOP = 0xA5
ESTOP_RELEASE = 0x5A
HB_FLAG_ESTOP = 0x01
TOE_CONTACT = 0x01
TOE_FAULT = 0x02
FORCE_UNIT_N = 0.01
MAX_COUNTER_SKIP = 16
"""A heartbeat is fresh when its counter advanced by 1..16 (mod 256): a few lost frames are fine."""
_TOE = struct.Struct("<hhhBB")


class EventKind(enum.Enum):
    ESTOP = "estop"                      # e-stop asserted (frame, heartbeat flag or malformed frame)
    ESTOP_RELEASED = "estop_released"
    HEARTBEAT_LOST = "heartbeat_lost"
    HEARTBEAT_OK = "heartbeat_ok"        # first heartbeat, or heartbeat back after a loss
    MALFORMED = "malformed"              # a frame with a known ID but a wrong layout
    TOE_SENSOR_FAULT = "toe_sensor_fault"


@dataclass(frozen=True)
class SafetyEvent:
    kind: EventKind
    time_s: float            # monitor clock (time.monotonic by default)
    detail: str


@dataclass(frozen=True)
class ToeForce:
    """One toe sensor frame, in SI: force [N] in the sensor frame."""

    leg: str
    force_n: tuple[float, float, float]
    contact: bool
    sensor_fault: bool
    counter: int
    time_s: float


_PRIORITY = frozenset({EventKind.ESTOP, EventKind.ESTOP_RELEASED, EventKind.HEARTBEAT_LOST, EventKind.HEARTBEAT_OK})


class EventQueue:
    """A bounded two-lane event queue: safety transitions first, in order; the rest after.

    ``put`` never blocks. The priority lane holds up to ``priority_capacity`` events; when full,
    its oldest non-ESTOP event is dropped (an ESTOP is never dropped). The other lane holds up to
    ``capacity``; when full its oldest event is dropped. ``dropped`` counts every drop.
    """

    def __init__(self, capacity: int = 256, priority_capacity: int = 1024) -> None:
        if capacity < 1 or priority_capacity < 1:
            raise ValueError("queue capacities must be >= 1")
        self.capacity = capacity
        self.priority_capacity = priority_capacity
        self._hi: deque[SafetyEvent] = deque()
        self._lo: deque[SafetyEvent] = deque()
        self._cv = threading.Condition()
        self.dropped = 0

    def put(self, event: SafetyEvent) -> None:
        with self._cv:
            if event.kind in _PRIORITY:
                if len(self._hi) >= self.priority_capacity:
                    for k, old in enumerate(self._hi):
                        if old.kind is not EventKind.ESTOP:
                            del self._hi[k]
                            self.dropped += 1
                            break
                self._hi.append(event)
            else:
                if len(self._lo) >= self.capacity:
                    self._lo.popleft()
                    self.dropped += 1
                self._lo.append(event)
            self._cv.notify()

    def get(self, timeout: float | None = None) -> SafetyEvent | None:
        """The next event (priority lane first), waiting up to ``timeout`` s; None if none came."""
        with self._cv:
            if not self._cv.wait_for(lambda: self._hi or self._lo, timeout):
                return None
            return self._hi.popleft() if self._hi else self._lo.popleft()

    def wake(self) -> None:
        """Wake a waiting ``get`` (used on stop)."""
        with self._cv:
            self._cv.notify_all()

    def __len__(self) -> int:
        with self._cv:
            return len(self._hi) + len(self._lo)


@dataclass(frozen=True)
class SafetyState:
    """A snapshot for the executor. ``safe_to_move`` is what it should gate motion on."""

    estop: bool
    heartbeat_ok: bool
    heartbeat_age_s: float | None     # None: no heartbeat yet
    heartbeats: int
    malformed_frames: int
    toe_forces: Mapping[str, ToeForce]
    stale_heartbeats: int = 0          # heartbeats whose counter did not advance (not signs of life)
    dropped_events: int = 0            # events dropped by the bounded queues (never an ESTOP)

    @property
    def safe_to_move(self) -> bool:
        return self.heartbeat_ok and not self.estop


# -- codec ----------------------------------------------------------------------------------------
def encode_estop(stop: bool, counter: int = 0) -> can.Message:
    return can.Message(arbitration_id=ESTOP_ID, is_extended_id=False,
                       data=bytes([ESTOP_STOP if stop else ESTOP_RELEASE, counter & 0xFF]))


def encode_heartbeat(counter: int, *, estop_pressed: bool = False) -> can.Message:
    return can.Message(arbitration_id=HEARTBEAT_ID, is_extended_id=False,
                       data=bytes([counter & 0xFF, HB_FLAG_ESTOP if estop_pressed else 0]))


def encode_toe_force(leg: str, force_n: Sequence[float], *, contact: bool, sensor_fault: bool = False,
                     counter: int = 0) -> can.Message:
    """A TOE_FORCE frame; forces are rounded to 0.01 N and must fit ±327.67 N."""
    k = LEG_ORDER.index(leg)
    counts = []
    for f in force_n:
        c = round(f / FORCE_UNIT_N)
        if not -32768 <= c <= 32767:
            raise ValueError(f"toe force {f} N of {leg} does not fit the frame (±327.67 N)")
        counts.append(c)
    status = (TOE_CONTACT if contact else 0) | (TOE_FAULT if sensor_fault else 0)
    return can.Message(arbitration_id=TOE_FORCE_BASE_ID + k, is_extended_id=False,
                       data=_TOE.pack(counts[0], counts[1], counts[2], counter & 0xFF, status))


def decode_toe_force(msg: can.Message, time_s: float) -> ToeForce:
    k = msg.arbitration_id - TOE_FORCE_BASE_ID
    if not 0 <= k < len(LEG_ORDER) or len(msg.data) != _TOE.size:
        raise ValueError(f"not a TOE_FORCE frame: id 0x{msg.arbitration_id:03x}, {len(msg.data)} bytes")
    fx, fy, fz, counter, status = _TOE.unpack(bytes(msg.data))
    return ToeForce(leg=LEG_ORDER[k], force_n=(fx * FORCE_UNIT_N, fy * FORCE_UNIT_N, fz * FORCE_UNIT_N),
                    contact=bool(status & TOE_CONTACT), sensor_fault=bool(status & TOE_FAULT),
                    counter=counter, time_s=time_s)


# -- receiving side -------------------------------------------------------------------------------
class _Receiver(can.Listener):
    """The Notifier's listener; a separate object because Notifier.stop() calls listener.stop()."""

    def __init__(self, monitor: SafetyMonitor) -> None:
        self.monitor = monitor

    def on_message_received(self, msg: can.Message) -> None:
        self.monitor.on_message_received(msg)

    def on_error(self, exc: Exception) -> None:
        logger.error("CAN safety channel receive error: %s", exc)

    def stop(self) -> None:
        """can.Listener hook; the monitor owns no resources of its own to release."""


class SafetyMonitor:
    """Watches the safety channel and turns frames and silences into :class:`SafetyEvent` s.

    ``start()`` attaches a ``can.Notifier`` (with a ``can.Listener``), a dispatcher thread for
    ``on_event`` (when given) and (unless ``watchdog=False``) a thread that checks the heartbeat
    age every ``heartbeat_timeout_s / 5``. Tests may drive :meth:`check_heartbeat` themselves with
    an injected ``clock``. The monitor does not own the CAN bus. ``on_event`` runs on the
    dispatcher thread, never on the receive thread, and only while the monitor is started.
    """

    def __init__(self, bus: can.BusABC, *, heartbeat_timeout_s: float = 0.25,
                 on_event: Callable[[SafetyEvent], None] | None = None,
                 clock: Callable[[], float] = time.monotonic, watchdog: bool = True,
                 queue_capacity: int = 256) -> None:
        if not heartbeat_timeout_s > 0:
            raise ValueError(f"heartbeat_timeout_s must be > 0, got {heartbeat_timeout_s}")
        self.bus = bus
        self.heartbeat_timeout_s = heartbeat_timeout_s
        self.on_event = on_event
        self.clock = clock
        self.events = EventQueue(queue_capacity)
        self._callback_events = EventQueue(queue_capacity)
        self._dispatcher: threading.Thread | None = None
        self._stale_hb = 0
        self._last_malformed_log = -math.inf
        self._malformed_unlogged = 0
        self._watchdog_enabled = watchdog
        self._lock = threading.Lock()
        self._estop = False
        self._hb_flag = False
        self._hb_ok = False
        self._hb_lost_reported = False
        self._last_hb_counter: int | None = None
        self._last_hb_time: float | None = None
        self._heartbeats = 0
        self._malformed = 0
        self._toes: dict[str, ToeForce] = {}
        self._started_at = math.nan
        self._notifier: can.Notifier | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()

    # -- lifecycle ----------------------------------------------------------------------------
    def start(self) -> SafetyMonitor:
        if self._notifier is not None:
            return self
        self._started_at = self.clock()
        self._stop.clear()
        if self.on_event is not None:
            self._dispatcher = threading.Thread(target=self._dispatch, name="can-safety-events", daemon=True)
            self._dispatcher.start()
        self._notifier = can.Notifier(self.bus, [_Receiver(self)], timeout=0.05)
        if self._watchdog_enabled:
            self._thread = threading.Thread(target=self._watch, name="can-safety-watchdog", daemon=True)
            self._thread.start()
        return self

    def stop(self) -> None:
        """Detach from the bus and stop the watchdog (twice is fine)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        if self._notifier is not None:
            self._notifier.stop(timeout=2.0)
            self._notifier = None
        if self._dispatcher is not None:
            self._callback_events.wake()
            self._dispatcher.join(timeout=2.0)
            self._dispatcher = None

    def __enter__(self) -> SafetyMonitor:
        return self.start()

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.stop()

    # -- public -------------------------------------------------------------------------------
    def state(self) -> SafetyState:
        with self._lock:
            now = self.clock()
            age = None if self._last_hb_time is None else now - self._last_hb_time
            return SafetyState(estop=self._estop, heartbeat_ok=self._hb_ok, heartbeat_age_s=age,
                               heartbeats=self._heartbeats, malformed_frames=self._malformed,
                               toe_forces=MappingProxyType(dict(self._toes)), stale_heartbeats=self._stale_hb,
                               dropped_events=self.events.dropped + self._callback_events.dropped)

    def get_event(self, timeout: float | None = None) -> SafetyEvent | None:
        """The next event (safety transitions first), waiting up to ``timeout`` s; None if none came."""
        return self.events.get(timeout)

    def check_heartbeat(self) -> None:
        """Report HEARTBEAT_LOST once when no fresh heartbeat came for ``heartbeat_timeout_s``."""
        with self._lock:
            now = self.clock()
            since = self._last_hb_time if self._last_hb_time is not None else self._started_at
            if math.isnan(since) or now - since <= self.heartbeat_timeout_s or self._hb_lost_reported:
                return
            self._hb_ok = False
            self._hb_lost_reported = True
            detail = ("no operator heartbeat since start" if self._last_hb_time is None
                      else f"no fresh operator heartbeat for {now - since:.3f} s")
            event = SafetyEvent(EventKind.HEARTBEAT_LOST, now, f"{detail} (timeout {self.heartbeat_timeout_s} s)")
        self._emit(event)

    # -- frames -------------------------------------------------------------------------------
    def on_message_received(self, msg: can.Message) -> None:
        """Handle one received frame (called by the Notifier's thread)."""
        if msg.is_extended_id or msg.is_error_frame or msg.is_remote_frame:
            return
        events: list[SafetyEvent] = []
        with self._lock:
            now = self.clock()
            aid = msg.arbitration_id
            if aid == ESTOP_ID:
                self._on_estop(msg, now, events)
            elif aid == HEARTBEAT_ID:
                self._on_heartbeat(msg, now, events)
            elif TOE_FORCE_BASE_ID <= aid < TOE_FORCE_BASE_ID + len(LEG_ORDER):
                self._on_toe(msg, now, events)
        for e in events:
            self._emit(e)

    # -- internals (called with the lock held) --------------------------------------------------
    def _assert_estop(self, now: float, why: str, events: list[SafetyEvent]) -> None:
        if not self._estop:
            self._estop = True
            events.append(SafetyEvent(EventKind.ESTOP, now, why))

    def _on_estop(self, msg: can.Message, now: float, events: list[SafetyEvent]) -> None:
        data = bytes(msg.data)
        if len(data) != 2 or data[0] not in (ESTOP_STOP, ESTOP_RELEASE):
            self._malformed += 1
            events.append(SafetyEvent(EventKind.MALFORMED, now, f"ESTOP frame {data.hex()} (expected a5xx or 5axx)"))
            self._assert_estop(now, "malformed ESTOP frame treated as STOP", events)
            return
        if data[0] == ESTOP_STOP:
            self._assert_estop(now, f"ESTOP STOP frame (counter {data[1]})", events)
        elif self._estop:
            if self._hb_flag:
                logger.warning("ESTOP RELEASE ignored: the heartbeat still reports the e-stop button pressed")
                return
            self._estop = False
            events.append(SafetyEvent(EventKind.ESTOP_RELEASED, now, f"ESTOP RELEASE frame (counter {data[1]})"))

    def _on_heartbeat(self, msg: can.Message, now: float, events: list[SafetyEvent]) -> None:
        data = bytes(msg.data)
        if len(data) >= 2 and data[1] & HB_FLAG_ESTOP:      # the button is honoured in any frame
            self._hb_flag = True
            self._assert_estop(now, "heartbeat reports the e-stop button pressed", events)
        if len(data) != 2:
            self._malformed += 1
            events.append(SafetyEvent(EventKind.MALFORMED, now, f"HEARTBEAT frame {data.hex()} (expected 2 bytes)"))
            return
        counter, flags = data
        last = self._last_hb_counter
        if last is not None and not 1 <= (counter - last) % 256 <= MAX_COUNTER_SKIP:
            self._stale_hb += 1                      # repeated or replayed: not a sign of life
            return
        self._last_hb_counter = counter
        self._last_hb_time = now
        self._heartbeats += 1
        self._hb_flag = bool(flags & HB_FLAG_ESTOP)
        if not self._hb_ok:
            self._hb_ok = True
            self._hb_lost_reported = False
            events.append(SafetyEvent(EventKind.HEARTBEAT_OK, now, f"operator heartbeat (counter {counter})"))

    def _on_toe(self, msg: can.Message, now: float, events: list[SafetyEvent]) -> None:
        try:
            toe = decode_toe_force(msg, now)
        except ValueError as e:
            self._malformed += 1
            events.append(SafetyEvent(EventKind.MALFORMED, now, str(e)))
            return
        prev = self._toes.get(toe.leg)
        self._toes[toe.leg] = toe
        if toe.sensor_fault and not (prev and prev.sensor_fault):
            events.append(SafetyEvent(EventKind.TOE_SENSOR_FAULT, now, f"toe force sensor of {toe.leg} reports a fault"))

    def _emit(self, event: SafetyEvent) -> None:
        """Queue an event (never blocks; called on the receive or watchdog thread)."""
        if event.kind is EventKind.MALFORMED:
            self._malformed_unlogged += 1
            if event.time_s - self._last_malformed_log >= 1.0:      # a flood must not flood the log
                logger.warning("safety: malformed: %s (%d malformed frame(s) since the last report)",
                               event.detail, self._malformed_unlogged)
                self._last_malformed_log = event.time_s
                self._malformed_unlogged = 0
        elif event.kind in (EventKind.ESTOP, EventKind.HEARTBEAT_LOST):
            logger.warning("safety: %s: %s", event.kind.value, event.detail)
        else:
            logger.info("safety: %s: %s", event.kind.value, event.detail)
        self.events.put(event)
        if self.on_event is not None:
            self._callback_events.put(event)

    def _dispatch(self) -> None:
        """The dispatcher thread: runs ``on_event`` for each event, safety transitions first."""
        callback = self.on_event
        assert callback is not None
        while True:                   # on stop, what is queued is still delivered, then it ends
            event = self._callback_events.get(0.1)
            if event is None:
                if self._stop.is_set():
                    return
                continue
            try:
                callback(event)
            except Exception:  # noqa: BLE001 - a broken callback must not stop the channel
                logger.exception("safety event callback failed for %s", event.kind.value)

    def _watch(self) -> None:
        period = self.heartbeat_timeout_s / 5.0
        while not self._stop.wait(period):
            self.check_heartbeat()


# -- sending side ---------------------------------------------------------------------------------
class OperatorStation:
    """The operator's side: a periodic heartbeat with a changing counter, and the e-stop button."""

    def __init__(self, bus: can.BusABC, *, period_s: float = 0.05) -> None:
        if not period_s > 0:
            raise ValueError(f"period_s must be > 0, got {period_s}")
        self.bus = bus
        self.period_s = period_s
        self._lock = threading.Lock()
        self._counter = 0
        self._estop_counter = 0
        self._pressed = False
        self._task: can.broadcastmanager.CyclicSendTaskABC | None = None

    def start_heartbeat(self) -> None:
        if self._task is not None:
            return
        self._task = self.bus.send_periodic(encode_heartbeat(0, estop_pressed=self._pressed), self.period_s,
                                            modifier_callback=self._advance)

    def stop_heartbeat(self) -> None:
        """Stop sending heartbeats (the robot will report HEARTBEAT_LOST and hold)."""
        task, self._task = self._task, None
        if task is not None:
            task.stop()

    def press_estop(self) -> None:
        """Send ESTOP STOP; every following heartbeat carries the pressed flag too."""
        self._set_button(True)

    def release_estop(self) -> None:
        """Send a heartbeat with the flag clear, then ESTOP RELEASE (so the release is accepted)."""
        self._set_button(False)

    def _set_button(self, pressed: bool) -> None:
        with self._lock:
            self._pressed = pressed
            self._counter = (self._counter + 1) & 0xFF
            self._estop_counter = (self._estop_counter + 1) & 0xFF
            hb = encode_heartbeat(self._counter, estop_pressed=pressed)
            stop = encode_estop(pressed, self._estop_counter)
        self.bus.send(hb)
        self.bus.send(stop)

    def __enter__(self) -> OperatorStation:
        self.start_heartbeat()
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.stop_heartbeat()

    def _advance(self, msg: can.Message) -> None:
        with self._lock:
            self._counter = (self._counter + 1) & 0xFF
            msg.data[0] = self._counter
            msg.data[1] = HB_FLAG_ESTOP if self._pressed else 0
