"""Wire-level MX-106(2.0) Protocol 2.0 bus emulator: the unmodified dynamixel-sdk connects to it
through a pseudo-terminal as to a U2D2. See docs/emulator.md.

    with emulator_for_robot("silvia") as emu:
        port = emu.port                    # PortHandler(port) ...
        emu.set_external_torque("LF_knee", 2.0)
        emu.advance(0.5)
"""

from drivers.emulator.bus import BAUD_TO_CODE, BusEmulator, BusStats
from drivers.emulator.faults import (
    FAULTS_SCHEMA,
    FaultInjector,
    FaultPlan,
    Heating,
    TimedFault,
    VoltageSag,
    load_fault_plan,
    parse_fault_plan,
)
from drivers.emulator.params import ServoParams, p_gain_stiffness
from drivers.emulator.physics import Shaft
from drivers.emulator.robot import emulator_for_robot, resolve_robot_path, servo_params_from_map
from drivers.emulator.servo import EmulatedServo

__all__ = [
    "BAUD_TO_CODE",
    "FAULTS_SCHEMA",
    "BusEmulator",
    "BusStats",
    "EmulatedServo",
    "FaultInjector",
    "FaultPlan",
    "Heating",
    "ServoParams",
    "Shaft",
    "TimedFault",
    "VoltageSag",
    "emulator_for_robot",
    "load_fault_plan",
    "p_gain_stiffness",
    "parse_fault_plan",
    "resolve_robot_path",
    "servo_params_from_map",
]
