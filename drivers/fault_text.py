"""What each Hardware Error Status bit means, what the firmware did, and what the operator does.

One table, so every message (telemetry problems, ServoFaultError, bring-up refusals) says the same
and is right about torque. Whether the firmware switched a servo's torque off depends on that
servo's Shutdown (63) mask, not on the bit alone: input voltage and motor encoder are not in the
factory mask (52 = overheating | electrical shock | overload), so on those the servo still holds.

No advice here is ever to reboot or disable a servo that holds load: a reboot switches torque
off, and a braced robot falls when a leg goes limp. The advice is to hold, remove the cause, and
reboot only a joint that carries no load (robot on the ground, or the leg in swing).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

from drivers.dynamixel.tables import (
    HW_ERR_ELECTRICAL_SHOCK,
    HW_ERR_INPUT_VOLTAGE,
    HW_ERR_MOTOR_ENCODER,
    HW_ERR_OVERHEATING,
    HW_ERR_OVERLOAD,
    HW_ERROR_NAMES,
    Reg,
)

__all__ = ["FAULT_KINDS", "DEFAULT_SHUTDOWN_MASK", "FaultKind", "fault_advice", "torque_cut"]

DEFAULT_SHUTDOWN_MASK = Reg.SHUTDOWN.initial
"""Factory Shutdown (63) value of the MX-106(2.0): overheating | electrical shock | overload."""

_UNLOADED_REBOOT = ("then, and only once that joint carries no load (robot on the ground or the leg in "
                    "swing), clear the latched error with reboot_joint()")


@dataclass(frozen=True)
class FaultKind:
    """One Hardware Error Status bit: its cause and the operator's next step."""

    bit: int
    name: str
    cause: str
    advice: str            # what to do; never "reboot a loaded servo" nor "disable torque"


FAULT_KINDS: Mapping[int, FaultKind] = MappingProxyType({
    HW_ERR_INPUT_VOLTAGE: FaultKind(
        HW_ERR_INPUT_VOLTAGE, HW_ERROR_NAMES[HW_ERR_INPUT_VOLTAGE],
        "the supply voltage is outside the servo's Min/Max Voltage Limit (32/34)",
        "check the battery or supply and its wiring under load; hold the posture, do not start a new round"),
    HW_ERR_OVERHEATING: FaultKind(
        HW_ERR_OVERHEATING, HW_ERROR_NAMES[HW_ERR_OVERHEATING],
        "the internal temperature reached the Temperature Limit (31)",
        "hold the posture and reduce that joint's load (its partner servo carries it); let it cool, "
        + _UNLOADED_REBOOT),
    HW_ERR_MOTOR_ENCODER: FaultKind(
        HW_ERR_MOTOR_ENCODER, HW_ERROR_NAMES[HW_ERR_MOTOR_ENCODER],
        "the motor encoder reports a malfunction (its position may be wrong)",
        "do not move that joint; hold, bring the robot down with the other legs, then inspect the servo"),
    HW_ERR_ELECTRICAL_SHOCK: FaultKind(
        HW_ERR_ELECTRICAL_SHOCK, HW_ERROR_NAMES[HW_ERR_ELECTRICAL_SHOCK],
        "an electrical shock or insufficient power was detected on the motor driver",
        "hold the posture and check the supply and the servo's connectors; " + _UNLOADED_REBOOT),
    HW_ERR_OVERLOAD: FaultKind(
        HW_ERR_OVERLOAD, HW_ERROR_NAMES[HW_ERR_OVERLOAD],
        "a load beyond the servo's maximum output has persisted",
        "hold the posture and take load off that joint (its partner servo carries it); " + _UNLOADED_REBOOT),
})


def torque_cut(bits: int, shutdown_mask: int = DEFAULT_SHUTDOWN_MASK) -> bool:
    """True when these error bits make the firmware switch the servo's torque off (per its mask)."""
    return bool(bits & shutdown_mask)


def fault_advice(bits: int, shutdown_mask: int = DEFAULT_SHUTDOWN_MASK) -> str:
    """``"overheating (cause): torque is OFF on that servo ...; advice"`` for every set bit."""
    parts = []
    for bit, kind in sorted(FAULT_KINDS.items()):
        if not bits & bit:
            continue
        state = ("the firmware has switched that servo's torque off (bit in its Shutdown mask)"
                 if bits & bit & shutdown_mask else "the servo still holds torque (bit not in its Shutdown mask)")
        parts.append(f"{kind.name}: {kind.cause}; {state}; {kind.advice}")
    unknown = bits & ~sum(FAULT_KINDS)
    if unknown:
        parts.append(f"unknown bits 0x{unknown:02x}: read the servo's Hardware Error Status (70) with "
                     "DYNAMIXEL Wizard; hold the posture")
    return "; ".join(parts)
