"""The joint layer: paired MX-106 servos seen as 18 joints, in SI units.

What the rest of the stack sees. One command per joint fans out to BOTH servos of the pair in the
same SYNC_WRITE packet, with each servo's direction and zero offset. One SYNC_READ per cycle of an
indirect-address telemetry block (position, velocity, current, input voltage, temperature and
Hardware Error Status, 14 bytes per servo) gives :class:`JointTelemetry` for every joint.

Sign conventions (joint frame, see :mod:`drivers.servo_map`): a servo's position, velocity and
current are multiplied by its ``direction``; the joint torque is the torque the two servos
together apply to the joint, ``τ = Kt · (d₀·I₀ + d₁·I₁)`` [N·m], positive in the direction of
increasing joint angle. An external load pushing the joint towards +q is resisted by a negative τ.

Safety: nothing here turns torque off implicitly (not on close, not on an error, not in
``__del__``); :meth:`JointBus.disable_torque` is the only way, and it is an explicit call.
Fault texts and advice come from one table, :mod:`drivers.fault_text`.

Threads: a JointBus is driven from ONE thread, the one that called :meth:`JointBus.bring_up`
(the executor owns the bus from one thread); a call from any other thread raises DriverError.
The bus underneath has a lock, but the joint layer's goals and samples do not, and interleaved
commands from two threads would be a motion nobody planned.
"""

from __future__ import annotations

import logging
import math
import struct
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TypeVar

from drivers.bus import ReplyTiming, ServoBus, ServoCommStats, SyncReadResult, encode_value
from drivers.dynamixel.tables import (
    CURRENT_UNIT_A,
    HW_ERR_OVERHEATING,
    HW_ERROR_NAMES,
    INDIRECT_ADDRESS_1,
    INDIRECT_DATA_1,
    PULSES_PER_REV,
    VELOCITY_UNIT_RPM,
    VOLTAGE_UNIT_V,
    Reg,
)
from drivers.fault_text import DEFAULT_SHUTDOWN_MASK, fault_advice
from drivers.errors import (
    BringUpError,
    CommError,
    CommTimeout,
    DriverError,
    PairFightError,
    ServoFaultError,
    ServoLostError,
)
from drivers.servo_map import JointServos, ServoMap

__all__ = [
    "TELEMETRY_ITEMS",
    "BringUpReport",
    "JointBus",
    "JointTelemetry",
    "ServoInfo",
    "ServoTelemetry",
    "TelemetryFrame",
    "hardware_error_text",
]

logger = logging.getLogger(__name__)

TELEMETRY_ITEMS: tuple[Reg, ...] = (
    Reg.PRESENT_POSITION,        # int32, pulses
    Reg.PRESENT_VELOCITY,        # int32, 0.229 rpm
    Reg.PRESENT_CURRENT,         # int16, 3.36 mA
    Reg.PRESENT_INPUT_VOLTAGE,   # uint16, 0.1 V
    Reg.PRESENT_TEMPERATURE,     # uint8, °C
    Reg.HARDWARE_ERROR_STATUS,   # uint8, bits (the SDK drops the alert bit of sync reads)
)
"""What one sync read returns per servo, in this order, through Indirect Data 1..14."""
_BLOCK = struct.Struct("<iihHBB")
TELEMETRY_LENGTH = _BLOCK.size
RPM_TO_RAD_S = 2.0 * math.pi / 60.0
POSITION_RANGE = {3: (0, PULSES_PER_REV - 1)}       # single-turn position mode; 4 and 5: ±256 rev
EXTENDED_RANGE = (-1_048_575, 1_048_575)
_T = TypeVar("_T")
BRING_UP_RETRIES = 5
"""Extra tries per bring-up transaction (at least; the map's num_retry if larger)."""
SETUP_PATIENCE_S = 2.0
"""A setup transaction (bring-up, enable_torque) that times out is tried again for this long [s]
once the bus has answered at all: a loaded host can starve the reply path (an emulator on this
host: round trips up to 0.2 s at load 13 and 0.87 s at load 15 on 2 cores), far beyond 6 tries
x 34 ms. Not on the control loop's clock; a servo that is really missing costs this much more at
bring-up (a chain broken halfway, 18 servos: 36 s more before the refusal lists them)."""
_HINT_MISSING = "check the cable / power of that servo, or run `silvia scan --port PORT` to see what answers"


def hardware_error_text(bits: int) -> str:
    """``"overheating, overload"`` for Hardware Error Status bits (``"none"`` for 0)."""
    names = [name for bit, name in sorted(HW_ERROR_NAMES.items()) if bits & bit]
    unknown = bits & ~sum(HW_ERROR_NAMES)
    if unknown:
        names.append(f"unknown bits 0x{unknown:02x}")
    return ", ".join(names) or "none"


def indirect_address_bytes(items: Sequence[Reg] = TELEMETRY_ITEMS) -> bytes:
    """Indirect Address 1..n contents: each byte of each item, as 2-byte little-endian addresses."""
    out = bytearray()
    for reg in items:
        for b in range(reg.size):
            out += (reg.address + b).to_bytes(2, "little")
    return bytes(out)


@dataclass(frozen=True)
class ServoTelemetry:
    """One servo's last good sample, in the JOINT frame (direction applied), SI units."""

    servo_id: int
    raw_position: int            # pulses, as on the wire (servo frame)
    position_rad: float          # joint angle seen by this servo (offset applied)
    velocity_rad_s: float
    current_a: float             # signed so that positive drives the joint towards +q
    torque_nm: float             # Kt · current_a
    voltage_v: float
    temperature_c: float
    hardware_error: int          # Hardware Error Status bits
    age_s: float                 # time since this sample was read
    fresh: bool                  # read in this cycle


@dataclass(frozen=True)
class JointTelemetry:
    """One joint (a pair of servos) at one cycle. Units: rad, rad/s, N·m, °C, V."""

    name: str
    position_rad: float                      # mean of the two servos' joint angles
    servo_positions_rad: tuple[float, float]
    velocity_rad_s: float                    # mean
    torque_nm: float                         # sum of both servos' torques
    temperature_c: float                     # the hotter servo
    voltage_v: float                         # the lower input voltage of the two
    hardware_error: int                      # OR of both servos' Hardware Error Status
    disagreement_rad: float                  # servo 0 angle − servo 1 angle
    fighting: bool                           # currents of opposite sign, both above fight_current_a
    pair_mismatch: bool                      # |disagreement| above pair_disagreement_rad
    temperature_suspect: bool                # pair temperature spread above temperature_spread_c
    stale: bool                              # at least one servo did not answer this cycle
    lost: bool                               # a servo has not answered for longer than the loss window
    age_s: float                             # age of the older of the two samples
    servos: tuple[ServoTelemetry, ServoTelemetry]

    @property
    def servo_ids(self) -> tuple[int, int]:
        return (self.servos[0].servo_id, self.servos[1].servo_id)

    @property
    def healthy(self) -> bool:
        return not (self.lost or self.stale or self.hardware_error or self.fighting or self.pair_mismatch)


@dataclass(frozen=True)
class TelemetryFrame:
    """Every joint at one cycle, plus the servos that did not answer and why."""

    stamp_s: float
    joints: Mapping[str, JointTelemetry]
    failed: Mapping[int, str] = field(default_factory=dict)
    shutdown_masks: Mapping[int, int] = field(default_factory=dict)   # Shutdown (63) per servo id
    corrupt_only: frozenset[int] = frozenset()   # servos whose failed tries since their last good reply were all corrupted replies

    def __getitem__(self, joint: str) -> JointTelemetry:
        return self.joints[joint]

    def problems(self) -> list[str]:
        """One line per lost, faulted, fighting or suspect joint (empty when all is well)."""
        out = []
        for j in self.joints.values():
            ids = f"ids {j.servo_ids[0]}/{j.servo_ids[1]}"
            if j.lost:
                missing = [s.servo_id for s in j.servos if not s.fresh]
                garbled = [sid for sid in missing if sid in self.corrupt_only]
                silent = [sid for sid in missing if sid not in self.corrupt_only]
                how = []
                if silent:
                    how.append(f"servo(s) {silent} silent")
                if garbled:
                    how.append(f"servo(s) {garbled} answering only with corrupted replies")
                out.append(f"{j.name} ({ids}): LOST, {' and '.join(how)} for {j.age_s:.3f} s")
            elif j.stale:
                out.append(f"{j.name} ({ids}): stale, a servo missed this cycle (age {j.age_s:.3f} s)")
            for s in j.servos:
                if s.hardware_error:
                    out.append(f"{j.name} (id {s.servo_id}): hardware error {hardware_error_text(s.hardware_error)}")
            if j.fighting:
                out.append(f"{j.name} ({ids}): servos fighting, currents {j.servos[0].current_a:+.2f} A and "
                           f"{j.servos[1].current_a:+.2f} A in the joint frame")
            if j.pair_mismatch:
                out.append(f"{j.name} ({ids}): servos disagree by {j.disagreement_rad:+.4f} rad")
            if j.temperature_suspect:
                out.append(f"{j.name} ({ids}): temperatures {j.servos[0].temperature_c:.0f} and "
                           f"{j.servos[1].temperature_c:.0f} °C differ too much (a stuck sensor, or one servo "
                           "carrying the pair's load)")
        return out

    def raise_for_faults(self) -> None:
        """Raise for the worst problem: ServoLostError, then ServoFaultError, then PairFightError.

        The message lists every problem of the frame, not only the first.
        """
        problems = self.problems()
        if not problems:
            return
        text = "; ".join(problems)
        for j in self.joints.values():
            if j.lost:
                sid = next(s.servo_id for s in j.servos if not s.fresh)
                raise ServoLostError(f"{text}; {_HINT_MISSING}", servo_id=sid, joint=j.name)
        for j in self.joints.values():
            for s in j.servos:
                if s.hardware_error:
                    mask = self.shutdown_masks.get(s.servo_id, DEFAULT_SHUTDOWN_MASK)
                    raise ServoFaultError(
                        f"{text}; id {s.servo_id} ({j.name}): {fault_advice(s.hardware_error, mask)}",
                        servo_id=s.servo_id, error_bits=s.hardware_error, joint=j.name)
        for j in self.joints.values():
            if j.fighting or j.pair_mismatch:
                raise PairFightError(f"{text}; calibrate the pair's zero offsets (`silvia calibrate pairs`)",
                                     joint=j.name, servo_ids=j.servo_ids)


@dataclass(frozen=True)
class ServoInfo:
    """What bring-up found for one servo."""

    servo_id: int
    joint: str
    model_number: int
    firmware_version: int
    torque_was_on: bool


@dataclass(frozen=True)
class BringUpReport:
    """Result of :meth:`JointBus.bring_up`."""

    servos: tuple[ServoInfo, ...]
    changed: tuple[str, ...]                 # settings written, "id 3: Operating Mode 1 -> 3"
    warnings: tuple[str, ...]
    positions_rad: Mapping[str, float]       # joint angles at bring-up


@dataclass
class _Sample:
    raw_position: int
    raw_velocity: int
    raw_current: int
    raw_voltage: int
    temperature: int
    hardware_error: int
    t: float          # clock time of the read [s]
    cycle: int        # which read it came from


class JointBus:
    """The 18 joints of the servo map on one open :class:`~drivers.bus.ServoBus`.

    The JointBus does not own the bus: whoever opened the bus closes it (closing never turns
    torque off). ``clock`` [s] is injectable for tests of the loss window.
    """

    def __init__(self, bus: ServoBus, servo_map: ServoMap, *,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.bus = bus
        self.map = servo_map
        self.clock = clock
        for j in servo_map.joints:
            for k, sid in enumerate(j.servo_ids):
                bus.servo_names[sid] = f"{j.name}, servo {k + 1} of 2"
        # the quiet guard after a failed transaction (docs/drivers.md): the largest Return Delay Time
        # until bring-up has enforced the map's
        bus.reply_timing = ReplyTiming(guard_slack_s=servo_map.monitor.quiet_guard_slack_s)
        self._ids = servo_map.servo_ids
        self._samples: dict[int, _Sample] = {}
        self._goal_raw: dict[int, int] = {}
        self._brought_up = False
        self._cycle = 0
        self._read_time = math.nan
        self._pos_range = POSITION_RANGE.get(servo_map.bus.operating_mode, EXTENDED_RANGE)
        self._shutdown: dict[int, int] = {}
        self._owner: threading.Thread | None = None

    # -- bring-up ---------------------------------------------------------------------------
    def bring_up(self) -> BringUpReport:
        """Check every servo, enforce the map's settings, and make the goals equal present positions.

        1. ping every expected id (the reply carries model and firmware), check both: ONE
           BringUpError lists every missing or wrong servo;
        2. set Status Return Level 2 for the bring-up (a servo left at 0 or 1 would answer
           nothing else), read Torque Enable; EEPROM items (Return Delay Time, Drive Mode, Operating Mode,
           Temperature Limit) are written only on servos whose torque is off; a servo holding
           torque with a wrong EEPROM value is a problem, not a reason to switch its torque off;
        3. write the indirect telemetry block and the position gains (RAM) where they differ, and
           (last) the map's Status Return Level;
        4. read the telemetry block once; goal := present position on servos with torque off
           (acknowledged writes), the present goal is kept on servos already holding.
        Torque is not enabled here: call :meth:`enable_torque`.
        """
        self._claim_owner()
        # bring-up is not on the control loop's clock: a few more tries per transaction cost only
        # a timeout each, and one unlucky transaction out of ~700 must not refuse the robot
        n = max(self.map.monitor.num_retry, BRING_UP_RETRIES)
        problems: list[str] = []
        bad: list[int] = []
        infos: list[ServoInfo] = []
        self.bus.status_return_level = 2          # what the servos are set to below
        found: dict[int, tuple[ServoInfo | None, str, bool]] = {}
        for sid in self._ids:
            found[sid] = self._probe_servo(sid, n, patient=any(f[0] for f in found.values()))
        first = next((k for k, sid in enumerate(self._ids) if found[sid][0] is not None), None)
        for sid in self._ids[:first or 0]:  # timed out before any servo had answered; now the bus has
            if found[sid][2]:
                found[sid] = self._probe_servo(sid, n, patient=True)
        for sid in self._ids:
            info, problem, _ = found[sid]
            if info is not None:
                infos.append(info)
            else:
                problems.append(problem)
                bad.append(sid)
        if problems:
            raise BringUpError(self._problem_text(problems), problems=problems, servo_ids=bad)

        changed: list[str] = []
        for info in infos:
            found = self._configure(info, changed, n)
            problems.extend(found)
            if found:
                bad.append(info.servo_id)
        if problems:
            raise BringUpError(self._problem_text(problems), problems=problems, servo_ids=bad)
        self.bus.reply_timing = ReplyTiming(return_delay_s=self.map.bus.return_delay_time_us * 1e-6,
                                            guard_slack_s=self.map.monitor.quiet_guard_slack_s)

        result = self._sync_read_telemetry(n)
        if result.failed:
            problems = [f"{self.map.describe_servo(sid)}: no telemetry ({why})" for sid, why in result.failed.items()]
            raise BringUpError(self._problem_text(problems), problems=problems, servo_ids=list(result.failed))
        for sid, sample in self._samples.items():
            if sample.hardware_error:
                mask = self._shutdown.get(sid, DEFAULT_SHUTDOWN_MASK)
                problems.append(f"{self.map.describe_servo(sid)}: hardware error "
                                f"{hardware_error_text(sample.hardware_error)}: "
                                f"{fault_advice(sample.hardware_error, mask)}")
        if problems:
            raise BringUpError(self._problem_text(problems), problems=problems,
                               servo_ids=[s for s, x in self._samples.items() if x.hardware_error])

        for info in infos:
            sid = info.servo_id
            if info.torque_was_on:
                self._goal_raw[sid] = self._setup(lambda: self.bus.read(sid, Reg.GOAL_POSITION, num_retry=n))
            else:
                raw = self._samples[sid].raw_position
                self._setup(lambda: self.bus.write(sid, Reg.GOAL_POSITION, raw, num_retry=n))
                self._goal_raw[info.servo_id] = raw

        srl = self.map.bus.status_return_level
        if srl != 2:
            for info in infos:
                self.bus.write(info.servo_id, Reg.STATUS_RETURN_LEVEL, srl, num_retry=n)
                changed.append(f"id {info.servo_id}: Status Return Level -> {srl}")
        self.bus.status_return_level = srl
        self._brought_up = True

        frame = self._frame(self._read_time, {})
        warnings = [p for p in frame.problems() if "disagree" in p or "fighting" in p]
        for w in warnings:
            logger.warning("bring-up: %s", w)
        logger.info("bring-up done: %d servos, %d settings changed", len(infos), len(changed))
        return BringUpReport(servos=tuple(infos), changed=tuple(changed), warnings=tuple(warnings),
                             positions_rad=MappingProxyType({n_: j.position_rad for n_, j in frame.joints.items()}))

    def _probe_servo(self, sid: int, n: int, *, patient: bool) -> tuple[ServoInfo | None, str, bool]:
        """Bring-up step 1 for one servo: (info, or None and the problem, whether it was a timeout).
        ``patient``: a timeout is tried again for SETUP_PATIENCE_S (the bus has answered)."""
        j, _ = self.map.joint_of_servo(sid)
        who = self.map.describe_servo(sid)
        try:
            pong = self._setup(lambda: self.bus.ping(sid, num_retry=n), alive=patient)
        except CommError as e:
            return None, f"{who}: no reply to ping after {e.tries} tries", isinstance(e, CommTimeout)
        model = pong.model_number
        if model != self.map.model_number:
            return None, f"{who}: model {model} found, expected {self.map.model_number} (MX-106(2.0))", False
        # a servo left at Status Return Level 0/1 by an earlier session answers no writes (and
        # at 0 no reads): put it at 2 for the bring-up (RAM, harmless); it executes the write
        # but does not acknowledge it, which costs the retries' timeouts only on such a servo. A
        # corrupted or lost reply is retried like any other; a write that stays unacknowledged
        # is not a problem in itself: the reads below tell whether the servo now answers.
        try:
            self.bus.write(sid, Reg.STATUS_RETURN_LEVEL, 2, num_retry=n)
        except CommError as e:
            logger.info("%s did not acknowledge Status Return Level 2 (it was below 2?): %s", who, e)
        try:
            fw = pong.firmware_version
            if fw is None:
                fw = self._setup(lambda: self.bus.read(sid, Reg.FIRMWARE_VERSION, num_retry=n))
            torque = self._setup(lambda: self.bus.read(sid, Reg.TORQUE_ENABLE, num_retry=n))
            self._shutdown[sid] = self._setup(lambda: self.bus.read(sid, Reg.SHUTDOWN, num_retry=n))
        except CommError as e:
            return None, f"{who}: answers pings but not reads ({e})", False
        if fw < self.map.min_firmware:
            return None, (f"{who}: firmware {fw} found, expected >= {self.map.min_firmware} "
                          "(update it with DYNAMIXEL Wizard)"), False
        return ServoInfo(sid, j.name, model, fw, bool(torque)), "", False

    def _problem_text(self, problems: list[str]) -> str:
        lines = "\n  - ".join(problems)
        src = f" (servo map {self.map.source})" if self.map.source else ""
        return (f"bring-up refused: {len(problems)} of {len(self._ids)} servos missing or wrong{src}:\n  - {lines}\n"
                f"{_HINT_MISSING}")

    def _configure(self, info: ServoInfo, changed: list[str], num_retry: int | None = None) -> list[str]:
        """Enforce the map's settings on one servo (EEPROM only while its torque is off).

        Returns the problems found (a wrong EEPROM value on a servo that holds torque).
        """
        problems: list[str] = []
        sid, cfg = info.servo_id, self.map.bus
        n = self.map.monitor.num_retry if num_retry is None else num_retry
        eeprom = ((Reg.RETURN_DELAY_TIME, cfg.return_delay_time_counts), (Reg.DRIVE_MODE, cfg.drive_mode),
                  (Reg.OPERATING_MODE, cfg.operating_mode), (Reg.TEMPERATURE_LIMIT, cfg.temperature_limit_c))
        for reg, want in eeprom:
            have = self._setup(lambda: self.bus.read(sid, reg, num_retry=n))
            if have == want:
                continue
            if info.torque_was_on:
                problems.append(f"id {sid} ({info.joint}): {reg.name} is {have}, expected {want}, and the servo "
                                "holds torque; EEPROM items change only with torque off: put the robot down "
                                "safely, call disable_torque() explicitly, then bring up again")
                continue
            self._setup(lambda: self.bus.write(sid, reg, want, num_retry=n))
            changed.append(f"id {sid}: {reg.name} {have} -> {want}")
        want_ind = indirect_address_bytes()     # RAM (address >= 64): writable with torque on
        have_ind = self._setup(lambda: self.bus.read_raw(sid, INDIRECT_ADDRESS_1, len(want_ind), num_retry=n))
        if have_ind != want_ind:
            self._setup(lambda: self.bus.write_raw(sid, INDIRECT_ADDRESS_1, want_ind, num_retry=n))
            changed.append(f"id {sid}: indirect telemetry block")
        g = cfg.position_gains
        want_gains = b"".join(encode_value(v, 2, signed=False) for v in (g.d, g.i, g.p))   # 80 D, 82 I, 84 P
        have_gains = self._setup(lambda: self.bus.read_raw(sid, Reg.POSITION_D_GAIN.address, 6, num_retry=n))
        if have_gains != want_gains:
            self._setup(lambda: self.bus.write_raw(sid, Reg.POSITION_D_GAIN.address, want_gains, num_retry=n))
            changed.append(f"id {sid}: position gains -> P {g.p} I {g.i} D {g.d}")
        return problems

    def _setup(self, call: Callable[[], _T], *, alive: bool = True) -> _T:
        """One setup transaction (idempotent: a ping, a read, an acknowledged write of a value),
        tried again for :data:`SETUP_PATIENCE_S` after a CommTimeout when the bus is ``alive``
        (has answered): a starved host, not a missing servo, is the likely cause then."""
        deadline = time.monotonic() + SETUP_PATIENCE_S
        while True:
            try:
                return call()
            except CommTimeout as e:
                if not alive or time.monotonic() >= deadline:
                    raise
                logger.info("setup transaction timed out, trying again (host load?): %s", e)

    # -- torque -----------------------------------------------------------------------------
    def enable_torque(self, joints: Iterable[str] | None = None) -> None:
        """Enable torque on the joints' servos without a jump.

        Refuses (raising) when a servo is lost or stale, reports a hardware error, or the pair
        disagrees by more than ``pair_disagreement_rad``. On each servo whose torque is off, the
        goal is first set to its present position with an acknowledged write.
        """
        self._require_up()
        names = self._joint_names(joints)
        frame = self.read_telemetry()
        sub = TelemetryFrame(frame.stamp_s, {n: frame.joints[n] for n in names}, frame.failed)
        for j in sub.joints.values():
            if j.stale or j.lost:
                raise ServoLostError(f"cannot enable torque on {j.name}: {'; '.join(sub.problems())}",
                                     servo_id=next(s.servo_id for s in j.servos if not s.fresh), joint=j.name)
        sub.raise_for_faults()
        n = max(self.map.monitor.num_retry, BRING_UP_RETRIES)   # not on the loop's clock (as bring-up)
        for name in names:
            j = self.map.joint(name)
            for sid in j.servo_ids:
                if self._setup(lambda sid=sid: self.bus.read(sid, Reg.TORQUE_ENABLE, num_retry=n)):
                    continue
                raw = self._samples[sid].raw_position
                self._setup(lambda sid=sid, raw=raw: self.bus.write(sid, Reg.GOAL_POSITION, raw, num_retry=n))
                self._goal_raw[sid] = raw
                self._setup(lambda sid=sid: self.bus.write(sid, Reg.TORQUE_ENABLE, 1, num_retry=n))
                if not self._setup(lambda sid=sid: self.bus.read(sid, Reg.TORQUE_ENABLE, num_retry=n)):
                    # the firmware acknowledges the write but keeps torque off while an error is latched
                    bits = self.bus.read(sid, Reg.HARDWARE_ERROR_STATUS, num_retry=n)
                    mask = self._shutdown.get(sid, DEFAULT_SHUTDOWN_MASK)
                    raise ServoFaultError(
                        f"{self.map.describe_servo(sid)}: torque stayed off after Torque Enable = 1; hardware "
                        f"error {hardware_error_text(bits)}: {fault_advice(bits, mask)}",
                        servo_id=sid, error_bits=bits, joint=name)
        logger.info("torque enabled on %s", names)

    def reboot_joint(self, name: str) -> None:
        """REBOOT both servos of a joint to clear a latched hardware error (explicit only).

        A reboot switches the joint's torque off. Call it only when the joint carries no load
        (the robot on the ground, or the leg in swing); the caller decides, the driver cannot
        know where the robot is.

        After a reboot the firmware has torque OFF and its RAM at defaults, so this re-applies the
        map's settings and the indirect telemetry block, and sets each goal to its present
        position. Torque stays off: call :meth:`enable_torque` when the cause is gone.
        """
        self._require_up()
        j = self._known(name)
        n = self.map.monitor.num_retry
        logger.warning("rebooting both servos of %s (torque goes off)", name)
        for sid in j.servo_ids:
            self.bus.reboot(sid, num_retry=n)
        changed: list[str] = []
        srl = self.map.bus.status_return_level
        for sid in j.servo_ids:
            model = self.bus.ping(sid, num_retry=n).model_number
            fw = self.bus.read(sid, Reg.FIRMWARE_VERSION, num_retry=n)
            problems = self._configure(ServoInfo(sid, name, model, fw, False), changed)
            if problems:
                raise BringUpError(self._problem_text(problems), problems=problems, servo_ids=[sid])
            raw = self.bus.read(sid, Reg.PRESENT_POSITION, num_retry=n)
            self.bus.write(sid, Reg.GOAL_POSITION, raw, num_retry=n)
            self._goal_raw[sid] = raw
            if self.bus.read(sid, Reg.STATUS_RETURN_LEVEL, num_retry=n) != srl:
                self.bus.write(sid, Reg.STATUS_RETURN_LEVEL, srl, num_retry=n)
        logger.info("rebooted %s: %s", name, "; ".join(changed) or "settings unchanged")

    def disable_torque(self, joints: Iterable[str] | None = None) -> None:
        """Switch torque OFF. Explicit only: a braced robot falls when its legs go limp."""
        self._require_up()
        names = self._joint_names(joints)
        logger.warning("disabling torque on %s (explicit request)", names)
        self.bus.set_torque([sid for n in names for sid in self.map.joint(n).servo_ids], False,
                            num_retry=self.map.monitor.num_retry)

    # -- control loop -----------------------------------------------------------------------
    def command(self, positions_rad: Mapping[str, float]) -> None:
        """Goal angles [rad] for some joints: both servos of each, in ONE fire-and-forget sync write."""
        self._require_up()
        payload: dict[int, int] = {}
        for name, q in positions_rad.items():
            j = self._known(name)
            if not math.isfinite(q):
                raise ValueError(f"goal of {name} must be a finite angle in rad, got {q!r}")
            for k, sid in enumerate(j.servo_ids):
                raw = j.rad_to_raw(k, q)
                lo, hi = self._pos_range
                if not lo <= raw <= hi:
                    raise ValueError(f"goal {q:+.4f} rad of {name} needs raw position {raw} on servo id {sid}, "
                                     f"outside {lo}..{hi} of operating mode {self.map.bus.operating_mode}")
                payload[sid] = raw
        self.bus.sync_write(Reg.GOAL_POSITION, payload)
        self._goal_raw.update(payload)

    def hold(self) -> dict[str, float]:
        """Re-send the last commanded goal of every joint (ONE sync write); returns them [rad].

        What an abort calls: the robot keeps the posture it was last commanded to, with torque
        ON. Torque is never touched here, on purpose: switching it off would drop a braced robot,
        and switching it on belongs to :meth:`enable_torque` (which checks the servos first).
        Re-sending also restores a goal that a lost sync write never delivered.
        """
        self._require_up()
        missing = [sid for sid in self._ids if sid not in self._goal_raw]
        if missing:   # pragma: no cover - bring_up sets every goal or raises
            raise DriverError(f"no goal known for servo ids {missing}; bring_up() first")
        self.bus.sync_write(Reg.GOAL_POSITION, {sid: self._goal_raw[sid] for sid in self._ids})
        return self.goals_rad()

    def goals_rad(self) -> dict[str, float]:
        """The last goal of each joint [rad] (mean of its two servos' goals)."""
        out = {}
        for j in self.map.joints:
            if all(sid in self._goal_raw for sid in j.servo_ids):
                out[j.name] = 0.5 * sum(j.raw_to_rad(k, self._goal_raw[sid]) for k, sid in enumerate(j.servo_ids))
        return out

    def read_telemetry(self) -> TelemetryFrame:
        """One sync read of every servo's telemetry block -> a :class:`TelemetryFrame`.

        A servo that misses a cycle keeps its last sample, flagged ``stale`` with its age; after
        the loss window its joint is ``lost``. Nothing is ever silently reused.
        """
        self._require_up()
        result = self._sync_read_telemetry()
        return self._frame(self._read_time, result.failed)

    def _corrupt_only(self, failed: Mapping[int, str]) -> frozenset[int]:
        if not failed:
            return frozenset()
        stats = self.bus.comm_stats()
        return frozenset(sid for sid in failed if sid in stats and stats[sid].consecutive_failures
                         and stats[sid].consecutive_timeouts == 0)

    def comm_stats(self) -> dict[int, ServoCommStats]:
        """The bus's per-servo counters (ok, failures, timeouts, ...) for the map's servos."""
        stats = self.bus.comm_stats()
        return {sid: stats[sid] for sid in self._ids if sid in stats}

    # -- internals --------------------------------------------------------------------------
    def _claim_owner(self) -> None:
        me = threading.current_thread()
        if self._owner is not None and self._owner is not me and self._owner.is_alive():
            self._check_owner()
        self._owner = me

    def _check_owner(self) -> None:
        me = threading.current_thread()
        owner = self._owner
        if owner is not None and owner is not me:
            raise DriverError(f"JointBus called from thread {me.name!r} but it is owned by thread {owner.name!r}, "
                              "which brought it up: the executor owns the bus from one thread; hand commands "
                              "to that thread (a queue) instead of calling the bus from here")

    def _require_up(self) -> None:
        if not self._brought_up:
            raise DriverError("the joints are not brought up; call bring_up() first")
        self._check_owner()

    def _known(self, name: str) -> JointServos:
        try:
            return self.map.joint(name)
        except KeyError:
            raise ValueError(f"unknown joint {name!r}; known joints: {list(self.map.joint_names)}") from None

    def _joint_names(self, joints: Iterable[str] | None) -> list[str]:
        if joints is None:
            return list(self.map.joint_names)
        names = [joints] if isinstance(joints, str) else list(joints)
        for n in names:
            self._known(n)
        return names

    def _sync_read_telemetry(self, num_retry: int | None = None) -> SyncReadResult:
        result = self.bus.sync_read(INDIRECT_DATA_1, TELEMETRY_LENGTH, self._ids,
                                    num_retry=self.map.monitor.num_retry if num_retry is None else num_retry)
        t = self._read_time = self.clock()
        self._cycle += 1
        for sid, block in result.data.items():
            pos, vel, cur, volt, temp, hw = _BLOCK.unpack(block)
            self._samples[sid] = _Sample(pos, vel, cur, volt, temp, hw, t, self._cycle)
        return result

    def _servo(self, j: JointServos, k: int, now: float) -> ServoTelemetry:
        sid = j.servo_ids[k]
        s = self._samples.get(sid)
        if s is None:
            nan = math.nan
            return ServoTelemetry(sid, 0, nan, nan, nan, nan, nan, nan, 0, math.inf, False)
        d = j.directions[k]
        current = d * s.raw_current * CURRENT_UNIT_A
        return ServoTelemetry(
            servo_id=sid, raw_position=s.raw_position, position_rad=j.raw_to_rad(k, s.raw_position),
            velocity_rad_s=d * s.raw_velocity * VELOCITY_UNIT_RPM * RPM_TO_RAD_S, current_a=current,
            torque_nm=self.map.torque_constant(sid) * current, voltage_v=s.raw_voltage * VOLTAGE_UNIT_V,
            temperature_c=float(s.temperature), hardware_error=s.hardware_error, age_s=now - s.t,
            fresh=s.cycle == self._cycle)

    def _frame(self, now: float, failed: Mapping[int, str]) -> TelemetryFrame:
        mon = self.map.monitor
        joints: dict[str, JointTelemetry] = {}
        for j in self.map.joints:
            a, b = self._servo(j, 0, now), self._servo(j, 1, now)
            disagreement = a.position_rad - b.position_rad
            fighting = (a.current_a * b.current_a < 0
                        and min(abs(a.current_a), abs(b.current_a)) > mon.fight_current_a)
            age = max(a.age_s, b.age_s)
            joints[j.name] = JointTelemetry(
                name=j.name, position_rad=0.5 * (a.position_rad + b.position_rad),
                servo_positions_rad=(a.position_rad, b.position_rad),
                velocity_rad_s=0.5 * (a.velocity_rad_s + b.velocity_rad_s),
                torque_nm=a.torque_nm + b.torque_nm, temperature_c=max(a.temperature_c, b.temperature_c),
                voltage_v=min(a.voltage_v, b.voltage_v), hardware_error=a.hardware_error | b.hardware_error,
                disagreement_rad=disagreement, fighting=fighting,
                pair_mismatch=abs(disagreement) > mon.pair_disagreement_rad,
                temperature_suspect=(abs(a.temperature_c - b.temperature_c) > mon.temperature_spread_c
                                     and not (a.hardware_error | b.hardware_error) & HW_ERR_OVERHEATING),
                stale=not (a.fresh and b.fresh), lost=age > mon.loss_window_s, age_s=age, servos=(a, b))
        return TelemetryFrame(stamp_s=now, joints=MappingProxyType(joints), failed=MappingProxyType(dict(failed)),
                              shutdown_masks=MappingProxyType(dict(self._shutdown)),
                              corrupt_only=self._corrupt_only(failed))
