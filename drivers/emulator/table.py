"""Control-table layout of the emulated MX-106(2.0): which item owns each byte, and value ranges.

The item list is :class:`drivers.dynamixel.tables.Reg` plus the 56 Indirect Address / Indirect
Data items. Ranges come from the e-Manual (reference section 1.2/1.3); goal items whose range
depends on other items (Goal Position vs the position limits, Goal Velocity vs Velocity Limit ...)
are checked in :mod:`drivers.emulator.servo`.
"""

from __future__ import annotations

from dataclasses import dataclass

from drivers.dynamixel.tables import (
    INDIRECT_ADDRESS_1,
    INDIRECT_ADDRESS_29,
    INDIRECT_COUNT,
    INDIRECT_DATA_1,
    INDIRECT_DATA_29,
    Access,
    Area,
    Reg,
)

__all__ = ["TABLE_SIZE", "Item", "ITEMS", "OWNER", "RANGES", "OPERATING_MODES",
           "indirect_address_of", "indirect_data_of", "decode_value", "encode_value"]

#: One past the last byte (Indirect Data 56 at 661).
TABLE_SIZE = INDIRECT_DATA_29 + 28


@dataclass(frozen=True)
class Item:
    name: str
    address: int
    size: int
    access: Access
    area: Area
    signed: bool
    initial: int
    reg: Reg | None = None
    #: 1..56 for Indirect Address / Indirect Data items.
    indirect: int = 0
    is_indirect_data: bool = False


def indirect_address_of(n: int) -> int:
    """Address of Indirect Address n (1..56)."""
    return INDIRECT_ADDRESS_1 + 2 * (n - 1) if n <= 28 else INDIRECT_ADDRESS_29 + 2 * (n - 29)


def indirect_data_of(n: int) -> int:
    """Address of Indirect Data n (1..56)."""
    return INDIRECT_DATA_1 + (n - 1) if n <= 28 else INDIRECT_DATA_29 + (n - 29)


def _build_items() -> tuple[Item, ...]:
    items = [Item(r.name, r.address, r.size, r.access, r.area, r.signed, r.initial, reg=r) for r in Reg]
    for n in range(1, INDIRECT_COUNT + 1):
        items.append(Item(f"INDIRECT_ADDRESS_{n}", indirect_address_of(n), 2, Access.RW, Area.RAM,
                          False, indirect_data_of(n), indirect=n))
        items.append(Item(f"INDIRECT_DATA_{n}", indirect_data_of(n), 1, Access.RW, Area.RAM,
                          False, 0, indirect=n, is_indirect_data=True))
    return tuple(sorted(items, key=lambda it: it.address))


ITEMS = _build_items()


def _build_owner() -> tuple[Item | None, ...]:
    owner: list[Item | None] = [None] * TABLE_SIZE
    for it in ITEMS:
        for a in range(it.address, it.address + it.size):
            if owner[a] is not None:
                raise AssertionError(f"control table overlap at {a}: {owner[a]} and {it}")
            owner[a] = it
    return tuple(owner)


#: OWNER[address] -> the item that byte belongs to, or None for an undefined address.
OWNER = _build_owner()

OPERATING_MODES = frozenset({0, 1, 3, 4, 5, 16})

#: Static (min, max) of writable items, raw control-table units [E-MX][E-inc:*].
RANGES: dict[Reg, tuple[int, int]] = {
    Reg.ID: (0, 252),
    Reg.BAUD_RATE: (0, 7),
    Reg.RETURN_DELAY_TIME: (0, 254),
    Reg.DRIVE_MODE: (0, 7),
    Reg.OPERATING_MODE: (0, 16),
    Reg.SECONDARY_ID: (0, 255),
    Reg.PROTOCOL_TYPE: (2, 2),  # Protocol 1.0 is not emulated
    Reg.HOMING_OFFSET: (-1_044_479, 1_044_479),
    Reg.MOVING_THRESHOLD: (0, 1023),
    Reg.TEMPERATURE_LIMIT: (0, 100),
    Reg.MAX_VOLTAGE_LIMIT: (95, 160),
    Reg.MIN_VOLTAGE_LIMIT: (95, 160),
    Reg.PWM_LIMIT: (0, 885),
    Reg.CURRENT_LIMIT: (0, 2047),
    Reg.ACCELERATION_LIMIT: (0, 32767),
    Reg.VELOCITY_LIMIT: (0, 1023),
    Reg.MAX_POSITION_LIMIT: (0, 4095),
    Reg.MIN_POSITION_LIMIT: (0, 4095),
    Reg.SHUTDOWN: (0, 255),
    Reg.TORQUE_ENABLE: (0, 1),
    Reg.LED: (0, 1),
    Reg.STATUS_RETURN_LEVEL: (0, 2),
    Reg.VELOCITY_I_GAIN: (0, 16383),
    Reg.VELOCITY_P_GAIN: (0, 16383),
    Reg.POSITION_D_GAIN: (0, 16383),
    Reg.POSITION_I_GAIN: (0, 16383),
    Reg.POSITION_P_GAIN: (0, 16383),
    Reg.FEEDFORWARD_2ND_GAIN: (0, 16383),
    Reg.FEEDFORWARD_1ST_GAIN: (0, 16383),
    Reg.BUS_WATCHDOG: (0, 127),
    Reg.PROFILE_ACCELERATION: (0, 32767),
    Reg.PROFILE_VELOCITY: (0, 32767),
}


def decode_value(data: bytes | bytearray, signed: bool) -> int:
    return int.from_bytes(data, "little", signed=signed)


def encode_value(value: int, size: int, signed: bool) -> bytes:
    """Little-endian bytes; out-of-range values are wrapped (two's complement), as firmware does."""
    mod = 1 << (8 * size)
    return (int(value) % mod).to_bytes(size, "little")
