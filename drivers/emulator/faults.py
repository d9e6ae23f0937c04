"""Fault injection for the bus emulator: a plan (data, loadable from YAML) and the live injector.

Every random decision draws from one ``random.Random(seed)``, so a run with the same seed and the
same traffic drops the same replies. Timed faults fire at *simulated* time (seconds since the
emulator was created, see :attr:`BusEmulator.sim_time_s`).

Faults file (``schema: silvia-emulator-faults/1``)::

    schema: silvia-emulator-faults/1
    seed: 7
    drop_replies: {rate: 0.01, ids: [3, 4]}     # ids omitted: every servo
    corrupt_crc: {rate: 0.005}
    late_replies: {rate: 0.01, ids: [5], delay_s: 0.05}   # delay_s omitted: held until the next request
    silence: [12]
    stick_temperature: [{id: 5, celsius: 40}]
    overheat: [{id: 7, at_s: 10.0}]
    heat: [{id: 9, at_s: 5.0, watts: 40.0}]       # gradual: adds heat power to the thermal model
    overload: [{id: 8, at_s: 12.0}]
    voltage_sag: [{volts: 9.0, at_s: 20.0, ids: [1, 2], duration_s: 2.0}]
"""

from __future__ import annotations

import heapq
import logging
import os
import random
import threading
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from drivers.dynamixel.tables import HW_ERR_OVERLOAD, Reg
from silvia.errors import ConfigError
from silvia.yamlio import Validator, load_yaml_file

__all__ = ["FAULTS_SCHEMA", "MAX_LATE_DELAY_S", "FaultInjector", "FaultPlan", "Heating", "TimedFault",
           "VoltageSag", "load_fault_plan", "parse_fault_plan"]

logger = logging.getLogger(__name__)

FAULTS_SCHEMA = "silvia-emulator-faults/1"
MAX_LATE_DELAY_S = 60.0
"""Longest ``late_replies.delay_s`` a plan accepts [s of simulated time]."""


@dataclass(frozen=True)
class TimedFault:
    """A fault on servo ``id`` at simulated time ``at_s`` [s]."""

    id: int
    at_s: float = 0.0


@dataclass(frozen=True)
class VoltageSag:
    """Supply voltage drops to ``volts`` at ``at_s`` [s] (for ``duration_s``, None: for good)."""

    volts: float
    at_s: float = 0.0
    ids: tuple[int, ...] | None = None
    duration_s: float | None = None


@dataclass(frozen=True)
class Heating:
    """From ``at_s`` [s], servo ``id`` gets ``watts`` [W] of extra heat (a blocked fan, a winding
    going bad): its temperature climbs with the thermal time constant, so a monitor can see it
    coming, unlike :meth:`FaultInjector.overheat`, which jumps past the limit."""

    id: int
    watts: float
    at_s: float = 0.0


@dataclass(frozen=True)
class FaultPlan:
    """Faults to inject from the start; every field defaults to "no fault"."""

    seed: int = 0
    drop_rate: float = 0.0
    drop_ids: tuple[int, ...] | None = None
    corrupt_rate: float = 0.0
    corrupt_ids: tuple[int, ...] | None = None
    late_rate: float = 0.0
    late_ids: tuple[int, ...] | None = None
    late_delay_s: float | None = None        # None: held until the next request arrives
    silenced: tuple[int, ...] = ()
    stuck_temperatures: Mapping[int, float] = field(default_factory=dict)
    overheat: tuple[TimedFault, ...] = ()
    overload: tuple[TimedFault, ...] = ()
    heat: tuple[Heating, ...] = ()
    voltage_sags: tuple[VoltageSag, ...] = ()
    source: str | None = field(default=None, compare=False)    # the faults file, for messages

    def servo_ids_by_field(self) -> list[tuple[str, int]]:
        """Every servo id the plan names, with the field it came from (``overheat[0].id``)."""
        out: list[tuple[str, int]] = []
        for key, ids in (("drop_replies.ids", self.drop_ids), ("corrupt_crc.ids", self.corrupt_ids),
                         ("late_replies.ids", self.late_ids), ("silence", self.silenced)):
            out += [(f"{key}[{k}]", i) for k, i in enumerate(ids or ())]
        out += [(f"stick_temperature[{k}].id", i) for k, i in enumerate(self.stuck_temperatures)]
        for key, items in (("overheat", self.overheat), ("overload", self.overload), ("heat", self.heat)):
            out += [(f"{key}[{k}].id", f.id) for k, f in enumerate(items)]
        out += [(f"heat[{k}].id", h.id) for k, h in enumerate(self.heat)]
        for k, sag in enumerate(self.voltage_sags):
            out += [(f"voltage_sag[{k}].ids[{m}]", i) for m, i in enumerate(sag.ids or ())]
        return out

    def __post_init__(self) -> None:
        for name in ("drop_rate", "corrupt_rate", "late_rate"):
            r = getattr(self, name)
            if not 0.0 <= r <= 1.0:
                raise ValueError(f"{name} must be within 0..1, got {r}")
        if self.late_delay_s is not None and not 0.0 < self.late_delay_s <= MAX_LATE_DELAY_S:
            raise ValueError(f"late_delay_s must be in (0, {MAX_LATE_DELAY_S:g}] s, got {self.late_delay_s}")


def _check_delay(delay_s: float | None) -> None:
    if delay_s is not None and not 0.0 < delay_s <= MAX_LATE_DELAY_S:
        raise ValueError(f"delay_s must be in (0, {MAX_LATE_DELAY_S:g}] s or None (until the next request), "
                         f"got {delay_s}")


def _ids(v: Validator, key: str) -> tuple[int, ...] | None:
    if not v.has(key):
        return None
    c = v.child(key)
    seq = c.sequence()
    out = []
    for i in range(len(seq)):
        out.append(c.child(i).as_servo_id())
    return tuple(out)


def _servo_id(v: Validator) -> int:
    return v.child("id").as_servo_id()


def parse_fault_plan(data: Mapping[str, Any], *, source: str | None = None) -> FaultPlan:
    """Validate a parsed faults mapping; errors name the field (silvia.errors.ConfigError)."""
    v = Validator(data, source=source)
    v.reject_unknown(["schema", "seed", "drop_replies", "corrupt_crc", "late_replies", "silence",
                      "stick_temperature", "overheat", "heat", "overload", "voltage_sag"])
    seed = v.integer("seed", 0, minimum=0)
    rates: dict[str, tuple[float, tuple[int, ...] | None]] = {}
    for key in ("drop_replies", "corrupt_crc"):
        if v.has(key):
            c = v.child(key)
            c.reject_unknown(["rate", "ids"])
            rates[key] = (c.number("rate", minimum=0.0, maximum=1.0), _ids(c, "ids"))
        else:
            rates[key] = (0.0, None)
    late: tuple[float, tuple[int, ...] | None, float | None] = (0.0, None, None)
    if v.has("late_replies"):
        c = v.child("late_replies")
        c.reject_unknown(["rate", "ids", "delay_s"])
        delay = c.number("delay_s", positive=True, maximum=MAX_LATE_DELAY_S) if c.has("delay_s") else None
        late = (c.number("rate", minimum=0.0, maximum=1.0), _ids(c, "ids"), delay)
    silenced = _ids(v, "silence") or ()
    stuck: dict[int, float] = {}
    if v.has("stick_temperature"):
        c = v.child("stick_temperature")
        for i in range(len(c.sequence())):
            e = c.child(i)
            e.reject_unknown(["id", "celsius"])
            stuck[_servo_id(e)] = e.number("celsius", minimum=-40.0, maximum=200.0)
    timed: dict[str, tuple[TimedFault, ...]] = {}
    for key in ("overheat", "overload"):
        items = []
        if v.has(key):
            c = v.child(key)
            for i in range(len(c.sequence())):
                e = c.child(i)
                e.reject_unknown(["id", "at_s"])
                items.append(TimedFault(_servo_id(e), e.number("at_s", 0.0, nonnegative=True)))
        timed[key] = tuple(items)
    heat = []
    if v.has("heat"):
        c = v.child("heat")
        for i in range(len(c.sequence())):
            e = c.child(i)
            e.reject_unknown(["id", "at_s", "watts"])
            heat.append(Heating(_servo_id(e), e.number("watts", minimum=0.0, maximum=1000.0),
                                e.number("at_s", 0.0, nonnegative=True)))
    sags = []
    if v.has("voltage_sag"):
        c = v.child("voltage_sag")
        for i in range(len(c.sequence())):
            e = c.child(i)
            e.reject_unknown(["volts", "at_s", "ids", "duration_s"])
            dur = e.number("duration_s", positive=True) if e.has("duration_s") else None
            sags.append(VoltageSag(e.number("volts", minimum=0.0, maximum=30.0),
                                   e.number("at_s", 0.0, nonnegative=True), _ids(e, "ids"), dur))
    return FaultPlan(seed=seed, drop_rate=rates["drop_replies"][0], drop_ids=rates["drop_replies"][1],
                     corrupt_rate=rates["corrupt_crc"][0], corrupt_ids=rates["corrupt_crc"][1],
                     late_rate=late[0], late_ids=late[1], late_delay_s=late[2],
                     silenced=tuple(silenced), stuck_temperatures=stuck, overheat=timed["overheat"],
                     overload=timed["overload"], heat=tuple(heat), voltage_sags=tuple(sags), source=source)


def load_fault_plan(path: str | os.PathLike[str]) -> FaultPlan:
    """Read and validate a faults YAML file (``schema: silvia-emulator-faults/1``)."""
    data = load_yaml_file(path, expect_schema=FAULTS_SCHEMA)
    return parse_fault_plan(data, source=str(path))


class FaultInjector:
    """The live fault switches of one emulator (``emu.faults``). Thread-safe through the bus lock.

    Methods take effect immediately; the timed ones (``at_s``) fire when simulated time reaches
    ``at_s`` (immediately if it has passed or is None).
    """

    def __init__(self, lock: threading.RLock, servo_lookup: Callable[[int], Any],
                 all_ids: Callable[[], Iterable[int]], now: Callable[[], float], seed: int = 0):
        self._lock = lock
        self._servo = servo_lookup
        self._all_ids = all_ids
        self._now = now
        self._rng = random.Random(seed)
        self._drop: tuple[float, frozenset[int] | None] = (0.0, None)
        self._corrupt: tuple[float, frozenset[int] | None] = (0.0, None)
        self._drop_next: dict[int, int] = {}
        self._corrupt_next: dict[int, int] = {}
        self._late: tuple[float, frozenset[int] | None, float | None] = (0.0, None, None)
        self._late_next: dict[int, list[float | None]] = {}
        self.silenced: set[int] = set()
        self._events: list[tuple[float, int, str, Callable[[], None]]] = []
        self._seq = 0
        self.dropped = 0
        self.corrupted = 0
        self.delayed = 0

    # -- set-up from a plan ------------------------------------------------------------------
    def apply_plan(self, plan: FaultPlan) -> None:
        """Apply every fault of ``plan``; a servo id that is not on this bus is a ConfigError
        naming the field (a timed fault on it would otherwise fail later, inside the clock)."""
        known = set(self._all_ids())
        for key, sid in plan.servo_ids_by_field():
            if sid not in known:
                raise ConfigError(f"servo id {sid} is not on this bus (ids {min(known)}..{max(known)}); "
                                  "name a servo of the servo map", source=plan.source, field=key)
        with self._lock:
            self._rng.seed(plan.seed)
            self.drop_replies(plan.drop_rate, plan.drop_ids)
            self.corrupt_crc(plan.corrupt_rate, plan.corrupt_ids)
            self.delay_replies(plan.late_rate, plan.late_ids, delay_s=plan.late_delay_s)
            for i in plan.silenced:
                self.silence(i)
            for i, c in plan.stuck_temperatures.items():
                self.stick_temperature(i, c)
            for f in plan.overheat:
                self.overheat(f.id, at_s=f.at_s)
            for f in plan.overload:
                self.overload(f.id, at_s=f.at_s)
            for h in plan.heat:
                self.heat(h.id, h.watts, at_s=h.at_s)
            for s in plan.voltage_sags:
                self.voltage_sag(s.volts, at_s=s.at_s, ids=s.ids, duration_s=s.duration_s)

    # -- reply faults ------------------------------------------------------------------------
    def drop_replies(self, rate: float, ids: Iterable[int] | None = None) -> None:
        """Drop each reply (of ``ids``, default every servo) with probability ``rate``."""
        if not 0.0 <= rate <= 1.0:
            raise ValueError(f"rate must be within 0..1, got {rate}")
        with self._lock:
            self._drop = (rate, None if ids is None else frozenset(ids))

    def drop_next(self, servo_id: int, count: int = 1) -> None:
        """Drop exactly the next ``count`` replies of one servo (deterministic, for tests)."""
        with self._lock:
            self._drop_next[servo_id] = self._drop_next.get(servo_id, 0) + count

    def corrupt_next(self, servo_id: int, count: int = 1) -> None:
        """Send exactly the next ``count`` replies of one servo with a wrong CRC (for tests)."""
        with self._lock:
            self._corrupt_next[servo_id] = self._corrupt_next.get(servo_id, 0) + count

    def corrupt_crc(self, rate: float, ids: Iterable[int] | None = None) -> None:
        """Send each reply (of ``ids``) with a wrong CRC with probability ``rate``."""
        if not 0.0 <= rate <= 1.0:
            raise ValueError(f"rate must be within 0..1, got {rate}")
        with self._lock:
            self._corrupt = (rate, None if ids is None else frozenset(ids))

    def delay_replies(self, rate: float, ids: Iterable[int] | None = None, *, delay_s: float | None = None) -> None:
        """Send each reply (of ``ids``) late with probability ``rate``: after the host's timeout.

        ``delay_s`` [s of simulated time]: the reply goes out that long after its request, or just
        before the replies to the next request if that arrives first (the line is FIFO: a late
        reply never overtakes a later one). None: held until the next request arrives, then sent
        just before its replies, after the host has flushed its input (the worst case, and
        deterministic). The replies after a late one in the same SYNC/BULK read queue behind it.
        """
        if not 0.0 <= rate <= 1.0:
            raise ValueError(f"rate must be within 0..1, got {rate}")
        _check_delay(delay_s)
        with self._lock:
            self._late = (rate, None if ids is None else frozenset(ids), delay_s)

    def delay_next(self, servo_id: int, count: int = 1, *, delay_s: float | None = None) -> None:
        """Send exactly the next ``count`` replies of one servo late (see :meth:`delay_replies`)."""
        _check_delay(delay_s)
        with self._lock:
            self._late_next.setdefault(servo_id, []).extend([delay_s] * count)

    def late_delay(self, servo_id: int) -> tuple[bool, float | None]:
        """(is this reply late, its delay or None) for one status packet that is being sent (lock held)."""
        queue = self._late_next.get(servo_id)
        if queue:
            self.delayed += 1
            return True, queue.pop(0)
        rate, ids, delay = self._late
        if rate > 0 and (ids is None or servo_id in ids) and self._rng.random() < rate:
            self.delayed += 1
            return True, delay
        return False, None

    def silence(self, servo_id: int) -> None:
        """The servo stops answering and hears nothing (a broken cable or a dead board)."""
        with self._lock:
            self.silenced.add(servo_id)

    def unsilence(self, servo_id: int) -> None:
        with self._lock:
            self.silenced.discard(servo_id)

    def filter_reply(self, servo_id: int, packet: bytes) -> bytes | None:
        """Apply drop/corrupt to one outgoing status packet (called by the bus, lock held)."""
        n = self._drop_next.get(servo_id, 0)
        if n:
            self._drop_next[servo_id] = n - 1
            self.dropped += 1
            return None
        rate, ids = self._drop
        if rate > 0 and (ids is None or servo_id in ids) and self._rng.random() < rate:
            self.dropped += 1
            return None
        rate, ids = self._corrupt
        n = self._corrupt_next.get(servo_id, 0)
        if n:
            self._corrupt_next[servo_id] = n - 1
        if n or (rate > 0 and (ids is None or servo_id in ids) and self._rng.random() < rate):
            self.corrupted += 1
            return packet[:-2] + bytes((packet[-2] ^ 0xFF, packet[-1]))
        return packet

    # -- sensor and physical faults ----------------------------------------------------------
    def stick_temperature(self, servo_id: int, celsius: float | None) -> None:
        """The temperature sensor reads ``celsius`` whatever the truth (None: unstick). The
        firmware's overheat protection sees the stuck value too."""
        with self._lock:
            self._servo(servo_id).stuck_temperature_c = None if celsius is None else float(celsius)

    def overheat(self, servo_id: int, *, at_s: float | None = None) -> None:
        """At ``at_s`` the servo's true temperature jumps 5 °C above its Temperature Limit."""
        def fire() -> None:
            s = self._servo(servo_id)
            s.temperature_c = max(s.temperature_c, s.read(Reg.TEMPERATURE_LIMIT) + 5.0)
        self._schedule(at_s, f"overheat servo {servo_id}", fire)

    def heat(self, servo_id: int, watts: float, *, at_s: float | None = None) -> None:
        """From ``at_s`` on, ``watts`` [W] of extra heat flow into the servo's thermal model (0
        stops it). The temperature rises towards ambient + R_th·(losses + watts) with the thermal
        time constant, so it crosses a monitor's warning before the firmware's Temperature Limit."""
        if not watts >= 0:
            raise ValueError(f"heat power must be >= 0 W, got {watts}")
        self._servo(servo_id)

        def fire() -> None:
            self._servo(servo_id).extra_heat_w = float(watts)
        self._schedule(at_s, f"heat servo {servo_id} by {watts} W", fire)

    def overload(self, servo_id: int, *, at_s: float | None = None) -> None:
        """At ``at_s`` the firmware detects an overload (as after sustained stall current)."""
        def fire() -> None:
            self._servo(servo_id).trip(HW_ERR_OVERLOAD)
        self._schedule(at_s, f"overload servo {servo_id}", fire)

    def voltage_sag(self, volts: float, *, at_s: float | None = None, ids: Iterable[int] | None = None,
                    duration_s: float | None = None) -> None:
        """At ``at_s`` the supply of ``ids`` (default all) drops to ``volts`` [V]; restored after
        ``duration_s`` if given."""
        targets = None if ids is None else tuple(ids)

        def servos() -> list[Any]:
            return [self._servo(i) for i in (targets if targets is not None else self._all_ids())]

        def fire() -> None:
            for s in servos():
                s.supply_voltage_v = float(volts)

        def restore() -> None:
            for s in servos():
                s.supply_voltage_v = s.params.supply_voltage_v

        self._schedule(at_s, f"voltage sag to {volts} V", fire)
        if duration_s is not None:
            start = self._now() if at_s is None else at_s
            self._schedule(start + duration_s, "voltage restored", restore)

    def _schedule(self, at_s: float | None, what: str, fn: Callable[[], None]) -> None:
        with self._lock:
            t = self._now() if at_s is None else float(at_s)
            heapq.heappush(self._events, (t, self._seq, what, fn))
            self._seq += 1
            if t <= self._now():
                self.fire_due(self._now())

    def fire_due(self, now_s: float) -> None:
        """Run every scheduled fault whose time has come (called by the bus, lock held)."""
        while self._events and self._events[0][0] <= now_s:
            t, _, what, fn = heapq.heappop(self._events)
            logger.info("fault injected at t=%.3f s: %s", t, what)
            fn()
