"""One emulated MX-106(2.0): its control table, the firmware's rules, and its share of the physics.

The control table is the state: a READ copies bytes out of :attr:`EmulatedServo.table`, a WRITE is
checked (access, length, range) and copied in, and the physics writes the Present items back after
every step. The shaft it drives (:mod:`drivers.emulator.physics`) takes one :meth:`control`
snapshot per servo and step, then calls :meth:`spring_torque` and :meth:`after_step`.

Position convention (e-Manual, reference section 1.3): Present Position = actual position (with
Drive Mode bit0 reversal reflected about the centre 2048, i.e. negated modulo one turn) + Homing
Offset, whose sign is not reversed. The actual position is a continuous count that snaps back into
one turn (0..4095) at power-on, REBOOT and torque enable in Position Control mode.
"""

from __future__ import annotations

import math
import random
import struct
from dataclasses import dataclass

from drivers.dynamixel.protocol import ErrorNumber
from drivers.dynamixel.tables import (
    CURRENT_UNIT_A,
    HW_ERR_INPUT_VOLTAGE,
    HW_ERR_OVERHEATING,
    HW_ERR_OVERLOAD,
    PULSES_PER_REV,
    VELOCITY_UNIT_RPM,
    Access,
    Area,
    Reg,
)
from drivers.emulator.params import RPM_TO_RAD_S, ServoParams
from drivers.emulator.table import (
    ITEMS,
    OPERATING_MODES,
    OWNER,
    RANGES,
    TABLE_SIZE,
    Item,
    decode_value,
    encode_value,
    indirect_address_of,
)

__all__ = ["Control", "EmulatedServo", "StagedWrite"]

_RAD_PER_PULSE = 2.0 * math.pi / PULSES_PER_REV
_POSITION_MODES = (3, 4, 5)
_INDIRECT_DATA_SPANS = ((224, 252), (634, 662))
_CLEAR_MULTI_TURN = bytes((0x01, 0x44, 0x58, 0x4C, 0x22))


@dataclass(frozen=True)
class StagedWrite:
    """A checked write, ready to commit: final target address -> byte, and the items it touches."""

    targets: dict[int, int]
    items: tuple[Item, ...]


class EmulatedServo:
    """Control table plus hidden physical state of one servo. Not thread-safe: the bus locks."""

    def __init__(self, params: ServoParams, *, baud_code: int = 1):
        self.params = params
        self.table = bytearray(TABLE_SIZE)
        self._init_table(keep_eeprom=False)
        self.table[Reg.ID.address] = params.id
        self.table[Reg.BAUD_RATE.address] = baud_code
        self.table[Reg.MODEL_NUMBER.address:Reg.MODEL_NUMBER.address + 2] = params.model_number.to_bytes(2, "little")
        self.table[Reg.FIRMWARE_VERSION.address] = params.firmware_version
        # Hidden state (SI).
        self.temperature_c = params.ambient_c if params.initial_temperature_c is None else params.initial_temperature_c
        self.supply_voltage_v = params.supply_voltage_v
        self.torque_nm = 0.0            # output torque in the servo's own frame
        self.current_a = 0.0
        self.encoder_rad = params.direction * params.initial_shaft_angle_rad + params.zero_offset_error_rad
        self.velocity_rad_s = 0.0       # servo frame
        self.integrator = 0.0           # ∫ position error dt [rad·s]
        self.overload_s = 0.0
        self.turn_offset = 0            # whole turns removed from the continuous count [pulses]
        self.stuck_temperature_c: float | None = None
        self.extra_heat_w = 0.0         # injected heat power (fault 'heat') [W]
        self.registered: tuple[int, bytes] | None = None
        self._noise = random.Random(params.noise_seed * 1000 + params.id)
        self.snap_turns()
        self.refresh_present(0.0)

    # -- table helpers ---------------------------------------------------------------------------
    @property
    def id(self) -> int:
        return self.table[Reg.ID.address]

    def read(self, reg: Reg) -> int:
        """Decoded (signed where the item is signed) value of a control-table item."""
        a = reg.address
        return decode_value(self.table[a:a + reg.size], reg.signed)

    def poke(self, reg: Reg, value: int) -> None:
        """Set an item directly, bypassing the firmware's checks (for tests and set-up)."""
        a = reg.address
        self.table[a:a + reg.size] = encode_value(value, reg.size, reg.signed)

    def _init_table(self, *, keep_eeprom: bool, keep: tuple[Reg, ...] = ()) -> None:
        saved = {r: self.read(r) for r in keep}
        for it in ITEMS:
            if keep_eeprom and it.area is Area.EEPROM:
                continue
            if it.reg in (Reg.MODEL_NUMBER, Reg.FIRMWARE_VERSION, Reg.MODEL_INFORMATION):
                continue
            self.table[it.address:it.address + it.size] = encode_value(it.initial, it.size, it.signed)
        for r, v in saved.items():
            self.poke(r, v)

    @property
    def torque_enabled(self) -> bool:
        return self.table[Reg.TORQUE_ENABLE.address] == 1

    @property
    def hardware_error(self) -> int:
        return self.table[Reg.HARDWARE_ERROR_STATUS.address]

    @property
    def status_return_level(self) -> int:
        return self.table[Reg.STATUS_RETURN_LEVEL.address]

    @property
    def return_delay_s(self) -> float:
        return self.table[Reg.RETURN_DELAY_TIME.address] * 2e-6

    @property
    def reverse(self) -> int:
        """-1 when Drive Mode bit0 (reverse) is set, else +1."""
        return -1 if self.table[Reg.DRIVE_MODE.address] & 0x01 else 1

    @property
    def true_angle_rad(self) -> float:
        """The servo's true encoder angle from the centre count 2048 [rad], before Homing Offset
        and Drive Mode (= direction * shaft angle + zero_offset_error)."""
        return self.encoder_rad

    # -- reads -----------------------------------------------------------------------------------
    def _indirect_target(self, n: int) -> int:
        a = indirect_address_of(n)
        return self.table[a] | (self.table[a + 1] << 8)

    def read_bytes(self, address: int, length: int) -> tuple[int, bytes]:
        """(error number, data) for a READ of ``length`` bytes at ``address``."""
        if length <= 0:
            return ErrorNumber.DATA_LENGTH, b""
        end = address + length
        if address < 0 or end > TABLE_SIZE or OWNER[address] is None:
            return ErrorNumber.ACCESS, b""
        if not any(lo < end and address < hi for lo, hi in _INDIRECT_DATA_SPANS):
            return 0, bytes(self.table[address:end])
        out = bytearray(self.table[address:end])
        for i in range(length):
            it = OWNER[address + i]
            if it is not None and it.is_indirect_data:
                t = self._indirect_target(it.indirect)
                out[i] = self.table[t] if 0 <= t < TABLE_SIZE and not _is_indirect_data(t) else 0
        return 0, bytes(out)

    # -- writes ----------------------------------------------------------------------------------
    def stage_write(self, address: int, data: bytes) -> tuple[int, StagedWrite | None]:
        """Check a WRITE against the firmware's rules: (error number, staged write or None).

        Access Error: undefined or read-only byte, EEPROM while torque is on, an indirect slot
        pointing outside the RAM area. Data Length Error: the span covers part of an item.
        Data Range Error: a value outside the item's range.
        """
        if not data:
            return ErrorNumber.DATA_LENGTH, None
        if address < 0 or address + len(data) > TABLE_SIZE:
            return ErrorNumber.ACCESS, None
        targets: dict[int, int] = {}
        for i, b in enumerate(data):
            a = address + i
            it = OWNER[a]
            if it is None:
                return ErrorNumber.ACCESS, None
            if it.is_indirect_data:
                t = self._indirect_target(it.indirect)
                if not 64 <= t < TABLE_SIZE or OWNER[t] is None or _is_indirect_data(t):
                    return ErrorNumber.ACCESS, None
                a = t
            targets[a] = b
        touched: dict[Item, int] = {}
        for a in targets:
            it = OWNER[a]
            assert it is not None
            touched[it] = touched.get(it, 0) + 1
        torque_on = self.torque_enabled
        for it, n in touched.items():
            if it.access is Access.R:
                return ErrorNumber.ACCESS, None
            if it.area is Area.EEPROM and torque_on:
                return ErrorNumber.ACCESS, None
            if n != it.size:
                return ErrorNumber.DATA_LENGTH, None
        staged = bytearray(self.table)
        for a, b in targets.items():
            staged[a] = b
        for it in touched:
            err = self._check_range(it, staged)
            if err:
                return err, None
        return 0, StagedWrite(targets, tuple(touched))

    def _check_range(self, it: Item, t: bytearray) -> int:
        v = decode_value(t[it.address:it.address + it.size], it.signed)
        if it.indirect and not it.is_indirect_data:
            return 0 if 64 <= v < TABLE_SIZE else ErrorNumber.DATA_RANGE
        reg = it.reg
        if reg is None:
            return 0

        def get(r: Reg) -> int:
            return decode_value(t[r.address:r.address + r.size], r.signed)

        if reg is Reg.OPERATING_MODE:
            return 0 if v in OPERATING_MODES else ErrorNumber.DATA_RANGE
        if reg in RANGES:
            lo, hi = RANGES[reg]
            return 0 if lo <= v <= hi else ErrorNumber.DATA_RANGE
        if reg is Reg.GOAL_POSITION:
            mode = get(Reg.OPERATING_MODE)
            if mode == 3:
                ok = get(Reg.MIN_POSITION_LIMIT) <= v <= get(Reg.MAX_POSITION_LIMIT)
            elif mode in (4, 5):
                ok = -1_048_575 <= v <= 1_048_575
            else:
                ok = True
            return 0 if ok else ErrorNumber.DATA_RANGE
        if reg is Reg.GOAL_VELOCITY:
            return 0 if abs(v) <= get(Reg.VELOCITY_LIMIT) else ErrorNumber.DATA_RANGE
        if reg is Reg.GOAL_CURRENT:
            return 0 if abs(v) <= get(Reg.CURRENT_LIMIT) else ErrorNumber.DATA_RANGE
        if reg is Reg.GOAL_PWM:
            return 0 if abs(v) <= get(Reg.PWM_LIMIT) else ErrorNumber.DATA_RANGE
        return 0

    def commit(self, staged: StagedWrite) -> None:
        """Apply a staged write and the firmware's reactions to it."""
        was_on = self.torque_enabled
        old_mode = self.read(Reg.OPERATING_MODE)
        for a, b in staged.targets.items():
            self.table[a] = b
        regs = {it.reg for it in staged.items if it.reg is not None}
        if Reg.OPERATING_MODE in regs and self.read(Reg.OPERATING_MODE) != old_mode:
            # e-Manual: a mode change resets the profile and the goal PWM/current to their limits.
            self.poke(Reg.PROFILE_VELOCITY, 0)
            self.poke(Reg.PROFILE_ACCELERATION, 0)
            self.poke(Reg.GOAL_PWM, self.read(Reg.PWM_LIMIT))
            self.poke(Reg.GOAL_CURRENT, self.read(Reg.CURRENT_LIMIT))
            if self.read(Reg.OPERATING_MODE) == 3:
                self.snap_turns()
        if Reg.TORQUE_ENABLE in regs:
            if self.torque_enabled and self.hardware_error:
                # Latched shutdown: torque stays off until REBOOT (the status carries the alert).
                self.table[Reg.TORQUE_ENABLE.address] = 0
            elif self.torque_enabled and not was_on:
                self.integrator = 0.0
                if self.read(Reg.OPERATING_MODE) == 3:
                    self.snap_turns()
        self.refresh_present_position()

    def write_bytes(self, address: int, data: bytes) -> int:
        """Stage and commit; returns the error number (0: done)."""
        err, staged = self.stage_write(address, data)
        if staged is not None:
            self.commit(staged)
        return err

    # -- instructions with side effects ----------------------------------------------------------
    def reboot(self) -> None:
        """REBOOT: hardware error cleared, torque off, RAM back to defaults, position snaps into
        one turn and Goal Position is set to it (so enabling torque does not move)."""
        self._init_table(keep_eeprom=True)
        self.integrator = 0.0
        self.overload_s = 0.0
        self.registered = None
        self.snap_turns()
        self.refresh_present_position()
        self.poke(Reg.GOAL_POSITION, self.read(Reg.PRESENT_POSITION))

    def factory_reset(self, mode: int) -> None:
        """FACTORY_RESET: 0xFF everything (ID becomes 1), 0x01 all but ID, 0x02 all but ID and baud."""
        keep: tuple[Reg, ...] = ()
        if mode == 0x01:
            keep = (Reg.ID,)
        elif mode == 0x02:
            keep = (Reg.ID, Reg.BAUD_RATE)
        self._init_table(keep_eeprom=False, keep=keep)
        self.reboot()

    def clear_multi_turn(self, params: bytes) -> int:
        if params != _CLEAR_MULTI_TURN:
            return ErrorNumber.DATA_RANGE
        if self.table[Reg.MOVING.address]:
            return ErrorNumber.RESULT_FAIL
        self.snap_turns()
        self.refresh_present_position()
        return 0

    def snap_turns(self) -> None:
        """Remove whole turns so the actual position count lies in 0..4095."""
        p = _pulses(self.encoder_rad)
        self.turn_offset = (p // PULSES_PER_REV) * PULSES_PER_REV

    # -- physics ---------------------------------------------------------------------------------
    def control(self) -> "Control":
        """The position loop as configured now (one snapshot of the control table per step)."""
        (drive_mode, mode, homing, moving_thr, temp_limit, max_v, min_v, pwm_limit, current_limit,
         vel_limit, shutdown, torque, d_gain, i_gain, p_gain, goal_current, profile_vel,
         goal_pos) = _CFG.unpack_from(self.table, _CFG_START)
        p = self.params
        c = Control()
        c.active = torque == 1 and mode in _POSITION_MODES
        c.reverse = -1 if drive_mode & 0x01 else 1
        c.homing = homing
        scale = max(self.supply_voltage_v, 0.0) / p.nominal_voltage_v
        c.stall_nm = p.stall_torque_nm * scale
        c.stall_a = p.stall_current_a * scale
        c.k = p.reference_stiffness_nm_per_rad * p_gain / p.reference_p_gain
        kp = p_gain / 128.0
        period = p.control_period_s
        c.ki = i_gain / 65536.0 / period / kp if kp > 0 else 0.0
        kd = d_gain / 16.0 * period / kp if kp > 0 else 0.0
        c.damping = c.k * (p.response_time_s + kd)
        kt = p.torque_constant_nm_per_a
        lim = min(c.stall_nm * min(1.0, pwm_limit / 885.0), current_limit * CURRENT_UNIT_A * kt)
        if mode == 5:
            lim = min(lim, abs(goal_current) * CURRENT_UNIT_A * kt)
        c.torque_limit = max(lim, 0.0)
        v = min(p.no_load_speed_rad_s * scale, vel_limit * _VEL_UNIT_RAD_S)
        if profile_vel > 0 and not drive_mode & 0x04:
            v = min(v, profile_vel * _VEL_UNIT_RAD_S)
        c.speed_limit = max(v, 0.0)
        c.goal_position = goal_pos
        goal = goal_pos - homing
        c.goal_rad = (c.reverse * (goal - 2048) + self.turn_offset) * _RAD_PER_PULSE
        c.temperature_limit = temp_limit
        c.voltage_limits = (min_v, max_v)
        c.moving_threshold = moving_thr
        c.shutdown = shutdown
        return c

    def torque_active(self) -> bool:
        return self.control().active

    def stiffness(self) -> float:
        """Position-loop stiffness [N·m/rad] at the current Position P Gain."""
        return self.control().k

    def goal_encoder_rad(self) -> float:
        """Goal Position converted to the encoder angle it asks for [rad from centre]."""
        return self.control().goal_rad

    def spring_torque(self, c: "Control", encoder_rad: float) -> tuple[float, bool]:
        """(torque [N·m, servo frame], saturated) the position loop produces at an angle."""
        raw = c.k * (c.goal_rad - encoder_rad + c.ki * self.integrator)
        lim = c.torque_limit
        if raw >= lim:
            return lim, True
        if raw <= -lim:
            return -lim, True
        return raw, False

    def after_step(self, c: "Control", encoder_rad: float, velocity_rad_s: float, dt: float,
                   sim_time_s: float) -> int:
        """Take the new shaft state, update current, heat and the firmware's protections.

        Returns the hardware-error bits that tripped in this step (0 if none).
        """
        self.encoder_rad = encoder_rad
        self.velocity_rad_s = velocity_rad_s
        p = self.params
        if c.active:
            tau, sat = self.spring_torque(c, encoder_rad)
            if c.ki > 0 and not sat:
                self.integrator += (c.goal_rad - encoder_rad) * dt
                cap = c.torque_limit / (c.k * c.ki) if c.k > 0 else 0.0
                self.integrator = max(-cap, min(cap, self.integrator))
        else:
            tau = 0.0
        self.torque_nm = tau
        self.current_a = current = tau / p.torque_constant_nm_per_a
        # First-order thermal model, integrated exactly over dt.
        power = (current * current * p.winding_resistance_ohm + max(self.supply_voltage_v, 0.0) * p.standby_current_a
                 + self.extra_heat_w)
        t_ss = p.ambient_c + p.thermal_resistance_c_per_w * power
        self.temperature_c = t_ss + (self.temperature_c - t_ss) * math.exp(-dt / p.thermal_time_constant_s)
        # Overload: sustained current near stall.
        if c.active and abs(current) >= p.overload_current_fraction * c.stall_a > 0:
            self.overload_s += dt
        else:
            self.overload_s = max(0.0, self.overload_s - dt)
        tripped = 0
        if self.sensed_temperature_c() > c.temperature_limit:
            tripped |= HW_ERR_OVERHEATING
        if self.overload_s >= p.overload_time_s:
            tripped |= HW_ERR_OVERLOAD
        v10 = self.supply_voltage_v * 10.0
        if not c.voltage_limits[0] <= v10 <= c.voltage_limits[1]:
            tripped |= HW_ERR_INPUT_VOLTAGE
        tripped &= ~self.hardware_error
        self.trip(tripped)
        self._publish(c, sim_time_s)
        return tripped

    def trip(self, bits: int) -> None:
        """Latch hardware-error bits; a bit enabled in Shutdown(63) turns torque off."""
        if not bits:
            return
        self.table[Reg.HARDWARE_ERROR_STATUS.address] |= bits
        if bits & self.table[Reg.SHUTDOWN.address]:
            self.table[Reg.TORQUE_ENABLE.address] = 0
            self.torque_nm = 0.0
            self.current_a = 0.0

    def sensed_temperature_c(self) -> float:
        """What the firmware's sensor reads (a stuck sensor fools the firmware too)."""
        return self.temperature_c if self.stuck_temperature_c is None else self.stuck_temperature_c

    # -- present values --------------------------------------------------------------------------
    def present_position_count(self) -> int:
        p = _pulses(self.encoder_rad) - self.turn_offset
        return 2048 + self.reverse * (p - 2048) + self.read(Reg.HOMING_OFFSET)

    def refresh_present_position(self) -> None:
        self.poke(Reg.PRESENT_POSITION, self.present_position_count())

    def refresh_present(self, sim_time_s: float) -> None:
        """Re-publish every Present item from the hidden state."""
        self._publish(self.control(), sim_time_s)

    def _publish(self, c: "Control", sim_time_s: float) -> None:
        r = c.reverse
        position = 2048 + r * (_pulses(self.encoder_rad) - self.turn_offset - 2048) + c.homing
        current = self.current_a
        p = self.params
        if p.position_noise_counts > 0:
            position += round(self._noise.gauss(0.0, p.position_noise_counts))
        if p.current_noise_fraction > 0:
            current *= 1.0 + self._noise.gauss(0.0, p.current_noise_fraction)
        cur = max(-2047, min(2047, round(r * current / CURRENT_UNIT_A)))
        vel = round(r * self.velocity_rad_s / _VEL_UNIT_RAD_S)
        pwm = max(-885, min(885, round(r * self.torque_nm / c.stall_nm * 885))) if c.stall_nm > 0 else 0
        moving = 1 if abs(vel) > c.moving_threshold else 0
        in_pos = 1 if abs(c.goal_position - position) <= 20 else 0
        _PRESENT.pack_into(
            self.table, _PRESENT_START,
            int(sim_time_s * 1000) % 32768, moving, in_pos | (0x02 if moving else 0), pwm, cur, vel,
            position, 0, c.goal_position, max(0, min(65535, round(self.supply_voltage_v * 10))),
            max(0, min(255, round(self.sensed_temperature_c()))))


class Control:
    """Snapshot of one servo's position loop for one physics step (SI units)."""

    __slots__ = ("active", "reverse", "homing", "stall_nm", "stall_a", "k", "ki", "damping",
                 "torque_limit", "speed_limit", "goal_position", "goal_rad", "temperature_limit",
                 "voltage_limits", "moving_threshold", "shutdown")


def _build_struct(fields: list[tuple[int, str]]) -> tuple[int, struct.Struct]:
    start = fields[0][0]
    fmt = "<"
    cur = start
    for addr, code in fields:
        if addr < cur:
            raise AssertionError(f"overlapping fields at {addr}")
        fmt += "x" * (addr - cur) + code
        cur = addr + struct.calcsize("<" + code)
    return start, struct.Struct(fmt)


_CFG_START, _CFG = _build_struct([
    (Reg.DRIVE_MODE.address, "B"), (Reg.OPERATING_MODE.address, "B"), (Reg.HOMING_OFFSET.address, "i"),
    (Reg.MOVING_THRESHOLD.address, "I"), (Reg.TEMPERATURE_LIMIT.address, "B"),
    (Reg.MAX_VOLTAGE_LIMIT.address, "H"), (Reg.MIN_VOLTAGE_LIMIT.address, "H"),
    (Reg.PWM_LIMIT.address, "H"), (Reg.CURRENT_LIMIT.address, "H"), (Reg.VELOCITY_LIMIT.address, "I"),
    (Reg.SHUTDOWN.address, "B"), (Reg.TORQUE_ENABLE.address, "B"), (Reg.POSITION_D_GAIN.address, "H"),
    (Reg.POSITION_I_GAIN.address, "H"), (Reg.POSITION_P_GAIN.address, "H"),
    (Reg.GOAL_CURRENT.address, "h"), (Reg.PROFILE_VELOCITY.address, "I"), (Reg.GOAL_POSITION.address, "i"),
])
#: Realtime Tick .. Present Temperature (120..146), written in one go after every step.
_PRESENT_START, _PRESENT = _build_struct([
    (Reg.REALTIME_TICK.address, "H"), (Reg.MOVING.address, "B"), (Reg.MOVING_STATUS.address, "B"),
    (Reg.PRESENT_PWM.address, "h"), (Reg.PRESENT_CURRENT.address, "h"), (Reg.PRESENT_VELOCITY.address, "i"),
    (Reg.PRESENT_POSITION.address, "i"), (Reg.VELOCITY_TRAJECTORY.address, "i"),
    (Reg.POSITION_TRAJECTORY.address, "i"), (Reg.PRESENT_INPUT_VOLTAGE.address, "H"),
    (Reg.PRESENT_TEMPERATURE.address, "B"),
])
_VEL_UNIT_RAD_S = VELOCITY_UNIT_RPM * RPM_TO_RAD_S


def _pulses(encoder_rad: float) -> int:
    return 2048 + math.floor(encoder_rad / _RAD_PER_PULSE + 0.5)


def _is_indirect_data(address: int) -> bool:
    it = OWNER[address] if 0 <= address < TABLE_SIZE else None
    return it is not None and it.is_indirect_data
