"""The servo map: which two MX-106 servos drive each joint, and how a raw position becomes an angle.

Parsed from the ``servos:`` section of the robot description (``silvia/robots/silvia.yaml``) into
frozen dataclasses. Every error is a :class:`silvia.errors.ConfigError` naming the file and the
field (for example ``servos.joints.LF_knee.direction[1]``).

Joint angle from a servo's raw Present Position (pulses, 4096 per revolution)::

    q = direction · (raw − 2048) · 2π / 4096 − zero_offset        [rad]

and the inverse for a goal::

    raw = 2048 + direction · (q + zero_offset) · 4096 / 2π        [pulses]

The zero offsets and the per-servo torque constants are calibrated values: they come from the
calibration in use (:mod:`silvia.calibration_data`, :meth:`ServoMap.with_calibration`), not from
the robot description, so calibrating never changes the description's sha256. Without a
calibration they are 0 and the description's ``torque_constant_nm_per_a``.

``direction = −1`` marks the mirrored servo of a pair; the firmware's Drive Mode reverse bit is
not used, so a servo's raw value always means the same thing on the wire.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

from drivers.dynamixel.tables import BAUD_CODES, MX106_MODEL_NUMBER, POSITION_CENTER, PULSES_PER_REV
from silvia.calibration_data import Calibration
from silvia.errors import ConfigError
from silvia.robot import Robot, load_robot
from silvia.yamlio import Validator

__all__ = [
    "BusSettings",
    "JointServos",
    "MonitorSettings",
    "PositionGains",
    "ServoMap",
    "load_servo_map",
    "parse_servo_map",
    "robot_joint_names",
    "servo_map_from_robot",
]

RAD_PER_PULSE = 2.0 * math.pi / PULSES_PER_REV
SDK_MAX_BAUD = 4_000_000          # dynamixel_sdk's PortHandler cannot open 4.5 Mbps
POSITION_MODES = {3: "position", 4: "extended position", 5: "current-based position"}
JOINT_KINDS = ("hip_yaw", "hip_pitch", "knee")
DRIVE_MODE_REVERSE_BIT = 0x01

_SERVOS_KEYS = (
    "model_number", "min_firmware", "baud_rate", "return_delay_time_us", "status_return_level",
    "operating_mode", "drive_mode", "temperature_limit_c", "torque_constant_nm_per_a", "stall_torque_nm",
    "position_gains", "monitor", "joints",
)
_JOINT_KEYS = ("servos", "direction")
_MONITOR_KEYS = ("num_retry", "loss_window_s", "pair_disagreement_rad", "fight_current_a",
                 "temperature_spread_c", "quiet_guard_slack_s")


@dataclass(frozen=True)
class PositionGains:
    """Position PID gains in control-table units (K_P = p/128, K_I = i/65536, K_D = d/16)."""

    p: int = 850
    i: int = 0
    d: int = 0


@dataclass(frozen=True)
class BusSettings:
    """Protocol 2.0 settings the bring-up enforces on every servo of the map."""

    baud_rate: int = 1_000_000               # bps
    return_delay_time_us: int = 0            # µs, even, 0..508
    status_return_level: int = 2             # 0 ping only, 1 ping+read, 2 all
    operating_mode: int = 3                  # 3 position, 4 extended position, 5 current-based position
    drive_mode: int = 0                      # bit0 (reverse) must stay clear: direction is in software
    temperature_limit_c: int = 75            # °C, firmware shutdown threshold
    position_gains: PositionGains = field(default_factory=PositionGains)

    @property
    def return_delay_time_counts(self) -> int:
        """Return Delay Time register value (2 µs per count)."""
        return self.return_delay_time_us // 2


@dataclass(frozen=True)
class MonitorSettings:
    """How the joint layer judges communication and pair health."""

    num_retry: int = 2                       # extra tries per transaction before an error
    loss_window_s: float = 0.25              # s without a good reply before a joint is lost
    pair_disagreement_rad: float = 0.05      # rad; larger |q_a − q_b| is a fault
    fight_current_a: float = 1.0             # A; both currents above it with opposite sign = fighting
    temperature_spread_c: float = 10.0       # °C; a larger spread within a pair = a suspect sensor
    quiet_guard_slack_s: float = 0.002       # s; added to the quiet guard after a failed transaction


@dataclass(frozen=True)
class JointServos:
    """The two servos of one joint. Index 0 and 1 follow the order in the YAML."""

    name: str
    servo_ids: tuple[int, int]
    directions: tuple[int, int]
    zero_offsets_rad: tuple[float, float] = (0.0, 0.0)         # from the calibration in use
    torque_constants_nm_per_a: tuple[float, float] | None = None   # None: the map's nominal value

    def raw_to_rad(self, k: int, raw: int) -> float:
        """Joint angle [rad] seen by servo ``k`` (0 or 1) at raw position ``raw`` [pulses]."""
        return self.directions[k] * (raw - POSITION_CENTER) * RAD_PER_PULSE - self.zero_offsets_rad[k]

    def rad_to_raw(self, k: int, q_rad: float) -> int:
        """Raw goal position [pulses] that puts servo ``k`` at joint angle ``q_rad``."""
        return POSITION_CENTER + round(self.directions[k] * (q_rad + self.zero_offsets_rad[k]) / RAD_PER_PULSE)

    def velocity_to_joint(self, k: int, rad_s: float) -> float:
        """Servo shaft velocity [rad/s, servo frame] to the joint frame."""
        return self.directions[k] * rad_s

    def current_to_joint(self, k: int, current_a: float) -> float:
        """Servo current [A, servo frame] to the joint frame (sign of the joint torque it makes)."""
        return self.directions[k] * current_a


@dataclass(frozen=True)
class ServoMap:
    """Everything the driver layer needs from the robot description."""

    joints: tuple[JointServos, ...]
    bus: BusSettings = field(default_factory=BusSettings)
    monitor: MonitorSettings = field(default_factory=MonitorSettings)
    model_number: int = MX106_MODEL_NUMBER
    min_firmware: int = 39
    torque_constant_nm_per_a: float = 1.615   # N·m/A per servo, at the output shaft
    stall_torque_nm: float = 8.4              # N·m per servo at full PWM (885), 12 V (e-Manual)
    source: str | None = None

    def __post_init__(self) -> None:
        seen: dict[int, str] = {}
        names: set[str] = set()
        for j in self.joints:
            if j.name in names:
                raise ConfigError(f"joint {j.name!r} listed twice", source=self.source, field="servos.joints")
            names.add(j.name)
            for sid in j.servo_ids:
                if sid in seen:
                    raise ConfigError(
                        f"servo id {sid} is used by both {seen[sid]} and {j.name}; every servo needs its own id",
                        source=self.source, field=f"servos.joints.{j.name}.servos")
                seen[sid] = j.name

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @property
    def servo_ids(self) -> tuple[int, ...]:
        """Every servo id of the map, in joint order (joint 0 servo 0, joint 0 servo 1, ...)."""
        return tuple(sid for j in self.joints for sid in j.servo_ids)

    def joint(self, name: str) -> JointServos:
        for j in self.joints:
            if j.name == name:
                return j
        raise KeyError(f"unknown joint {name!r}; known joints: {list(self.joint_names)}")

    def joint_of_servo(self, servo_id: int) -> tuple[JointServos, int]:
        """The joint a servo belongs to and its index (0 or 1) in the pair."""
        for j in self.joints:
            if servo_id in j.servo_ids:
                return j, j.servo_ids.index(servo_id)
        raise KeyError(f"servo id {servo_id} is not in the servo map")

    def torque_constant(self, servo_id: int) -> float:
        """K_t [N·m/A] of one servo: calibrated if the map carries a calibration, else nominal."""
        j, k = self.joint_of_servo(servo_id)
        return self.torque_constant_nm_per_a if j.torque_constants_nm_per_a is None else j.torque_constants_nm_per_a[k]

    def with_calibration(self, calibration: Calibration) -> "ServoMap":
        """This map with the zero offsets and torque constants of a calibration.

        The calibration must list the same joints with the same servo ids (else ConfigError naming
        the calibration file and field).
        """
        joints = []
        for j in self.joints:
            if j.name not in calibration.joints:
                raise ConfigError(f"the calibration has no joint {j.name}", source=calibration.source, field="joints")
            c = calibration.joints[j.name]
            if c.servo_ids != j.servo_ids:
                raise ConfigError(f"servo ids {list(c.servo_ids)} differ from the servo map's {list(j.servo_ids)}",
                                  source=calibration.source, field=f"joints.{j.name}.servos")
            joints.append(replace(j, zero_offsets_rad=c.zero_offsets_rad,
                                  torque_constants_nm_per_a=c.torque_constants_nm_per_a))
        return replace(self, joints=tuple(joints))

    def with_zero_offsets(self, offsets: Mapping[str, tuple[float, float]]) -> "ServoMap":
        """This map with some joints' zero offsets replaced [rad, per servo]."""
        for n in offsets:
            self.joint(n)
        return replace(self, joints=tuple(replace(j, zero_offsets_rad=tuple(offsets[j.name]))
                                          if j.name in offsets else j for j in self.joints))

    def describe_servo(self, servo_id: int) -> str:
        """``"id 7 (LM_hip_yaw, servo 1 of 2)"`` for messages; ``"id 99 (not in the map)"`` otherwise."""
        try:
            j, k = self.joint_of_servo(servo_id)
        except KeyError:
            return f"id {servo_id} (not in the servo map)"
        return f"id {servo_id} ({j.name}, servo {k + 1} of 2)"


def robot_joint_names(robot: Mapping[str, Any], *, source: str | None = None) -> tuple[str, ...]:
    """Joint names of the robot description: ``legs.<leg>.joints[*].name`` in ``leg_names`` order.

    Falls back to ``<leg>_<kind>`` for the three joint kinds when a leg lists no joints.
    """
    v = Validator(robot, source=source)
    legs = v.child("leg_names").sequence(min_length=1)
    names: list[str] = []
    for leg in legs:
        leg = str(leg)
        joints = None
        if v.has("legs") and v.child("legs").has(leg) and v.child("legs").child(leg).has("joints"):
            joints = v.child("legs").child(leg).child("joints")
        if joints is None:
            names.extend(f"{leg}_{kind}" for kind in JOINT_KINDS)
            continue
        for i in range(len(joints.sequence())):
            names.append(joints.child(i).string("name"))
    return tuple(names)


def _pair(v: Validator, key: str) -> Sequence[Any]:
    return v.child(key).sequence(length=2)


def _parse_joint(name: str, v: Validator) -> JointServos:
    if v.has("zero_offset_rad"):
        raise v.child("zero_offset_rad").error(
            "zero offsets are calibrated values and live in the calibration file (silvia-calibration/1), not "
            "in the robot description: remove this field and run `silvia calibrate pairs`")
    v.reject_unknown(_JOINT_KEYS)
    ids_v = v.child("servos")
    ids_v.sequence(length=2)
    ids = []
    for k in range(2):
        ids.append(ids_v.child(k).as_servo_id())
    if ids[0] == ids[1]:
        raise ids_v.error(f"the two servos of a joint need different ids, got {ids}")
    dirs = []
    dir_v = v.child("direction")
    dir_v.sequence(length=2)
    for k in range(2):
        c = dir_v.child(k)
        if isinstance(c.data, bool) or c.data not in (1, -1):
            raise c.error(f"direction must be 1 or -1, got {c.data!r}")
        dirs.append(int(c.data))
    return JointServos(name=name, servo_ids=(ids[0], ids[1]), directions=(dirs[0], dirs[1]))


def _parse_bus(v: Validator) -> BusSettings:
    baud = v.integer("baud_rate", 1_000_000)
    if baud not in BAUD_CODES.values():
        raise v.child("baud_rate").error(
            f"MX-106(2.0) supports {sorted(BAUD_CODES.values())} bps, got {baud}")
    if baud > SDK_MAX_BAUD:
        raise v.child("baud_rate").error(
            f"{baud} bps cannot be opened by the Python dynamixel-sdk (its PortHandler stops at "
            f"{SDK_MAX_BAUD}); use 4000000")
    rdt = v.integer("return_delay_time_us", 0, minimum=0, maximum=508)
    if rdt % 2:
        raise v.child("return_delay_time_us").error(f"must be a multiple of 2 µs (the register counts 2 µs), got {rdt}")
    srl = v.integer("status_return_level", 2, minimum=0, maximum=2)
    mode = v.integer("operating_mode", 3)
    if mode not in POSITION_MODES:
        raise v.child("operating_mode").error(
            f"the joint layer commands goal positions, so operating_mode must be one of "
            f"{sorted(POSITION_MODES)} ({', '.join(POSITION_MODES.values())}), got {mode}")
    drive = v.integer("drive_mode", 0, minimum=0, maximum=255)
    if drive & DRIVE_MODE_REVERSE_BIT:
        raise v.child("drive_mode").error(
            "bit 0 (reverse direction) must be clear: mirrored servos are handled by `direction` in software")
    temp = v.integer("temperature_limit_c", 75, minimum=0, maximum=100)
    gains = PositionGains()
    if v.has("position_gains"):
        g = v.child("position_gains")
        g.reject_unknown(("p", "i", "d"))
        gains = PositionGains(p=g.integer("p", 850, minimum=0, maximum=16383),
                              i=g.integer("i", 0, minimum=0, maximum=16383),
                              d=g.integer("d", 0, minimum=0, maximum=16383))
    return BusSettings(baud_rate=baud, return_delay_time_us=rdt, status_return_level=srl,
                       operating_mode=mode, drive_mode=drive, temperature_limit_c=temp, position_gains=gains)


def _parse_monitor(v: Validator) -> MonitorSettings:
    if not v.has("monitor"):
        return MonitorSettings()
    m = v.child("monitor")
    m.reject_unknown(_MONITOR_KEYS)
    d = MonitorSettings()
    return MonitorSettings(
        num_retry=m.integer("num_retry", d.num_retry, minimum=0, maximum=10),
        loss_window_s=m.number("loss_window_s", d.loss_window_s, positive=True),
        pair_disagreement_rad=m.number("pair_disagreement_rad", d.pair_disagreement_rad, positive=True),
        fight_current_a=m.number("fight_current_a", d.fight_current_a, positive=True),
        temperature_spread_c=m.number("temperature_spread_c", d.temperature_spread_c, positive=True),
        quiet_guard_slack_s=m.number("quiet_guard_slack_s", d.quiet_guard_slack_s, positive=True, maximum=0.5),
    )


def parse_servo_map(servos: Any, *, source: str | None = None,
                    expected_joints: Sequence[str] | None = None) -> ServoMap:
    """Build a :class:`ServoMap` from the ``servos:`` mapping.

    ``expected_joints`` (the robot's joint names) makes the map's joints match them exactly:
    a missing or an extra joint is an error naming both lists.
    """
    v = Validator(servos, source=source, path="servos")
    v.reject_unknown(_SERVOS_KEYS)
    model = v.integer("model_number", MX106_MODEL_NUMBER, minimum=0, maximum=65535)
    min_fw = v.integer("min_firmware", 39, minimum=0, maximum=255)
    kt = v.number("torque_constant_nm_per_a", 1.615, positive=True)
    stall = v.number("stall_torque_nm", 8.4, positive=True)
    bus = _parse_bus(v)
    monitor = _parse_monitor(v)
    jv = v.child("joints")
    joints = tuple(_parse_joint(name, j) for name, j in jv.items())
    if not joints:
        raise jv.error("no joints listed")
    if expected_joints is not None:
        have = [j.name for j in joints]
        missing = [n for n in expected_joints if n not in have]
        extra = [n for n in have if n not in expected_joints]
        if missing or extra:
            parts = []
            if missing:
                parts.append(f"missing {missing}")
            if extra:
                parts.append(f"not joints of the robot {extra}")
            raise jv.error(f"joints must match the robot's joints exactly: {'; '.join(parts)}")
        order = {n: i for i, n in enumerate(expected_joints)}
        joints = tuple(sorted(joints, key=lambda j: order[j.name]))
    return ServoMap(joints=joints, bus=bus, monitor=monitor, model_number=model, min_firmware=min_fw,
                    torque_constant_nm_per_a=kt, stall_torque_nm=stall, source=source)


def servo_map_from_robot(robot: Robot, calibration: Calibration | None = None) -> ServoMap:
    """The servo map of a loaded robot description (its ``servos:`` data), checked against its joints.

    With ``calibration`` the map carries its zero offsets and torque constants.
    """
    if "servos" not in robot.data:
        raise ConfigError("no 'servos:' section (the servo map) in the robot description", source=robot.source,
                          field="servos")
    joints = tuple(j.name for leg in robot.legs for j in leg.joints)
    smap = parse_servo_map(robot.data["servos"], source=robot.source, expected_joints=joints)
    return smap if calibration is None else smap.with_calibration(calibration)


def load_servo_map(robot: str | os.PathLike[str] | Robot = "silvia", calibration: Calibration | None = None) -> ServoMap:
    """The servo map of a robot (name, path or loaded Robot): the robot is loaded and validated by
    :func:`silvia.robot.load_robot`, the one loader, then its ``servos:`` data is parsed.

    With ``calibration`` the map carries its zero offsets and torque constants.
    """
    return servo_map_from_robot(robot if isinstance(robot, Robot) else load_robot(robot), calibration)
