"""MX-106(2.0) control table: pure data, keyed by an Enum.

Source: ROBOTIS e-Manual, https://emanual.robotis.com/docs/en/dxl/mx/mx-106-2/
(see shared/reference/mx106-protocol2-reference.md, section 1).
"""

from __future__ import annotations

from enum import Enum


class Area(Enum):
    EEPROM = "eeprom"   # writable only while Torque Enable = 0
    RAM = "ram"


class Access(Enum):
    R = "r"
    RW = "rw"


class Reg(Enum):
    """Control-table item: value = (address, size in bytes, access, area, signed, initial)."""

    MODEL_NUMBER = (0, 2, Access.R, Area.EEPROM, False, 321)
    MODEL_INFORMATION = (2, 4, Access.R, Area.EEPROM, False, 0)
    FIRMWARE_VERSION = (6, 1, Access.R, Area.EEPROM, False, 45)
    ID = (7, 1, Access.RW, Area.EEPROM, False, 1)
    BAUD_RATE = (8, 1, Access.RW, Area.EEPROM, False, 1)
    RETURN_DELAY_TIME = (9, 1, Access.RW, Area.EEPROM, False, 250)
    DRIVE_MODE = (10, 1, Access.RW, Area.EEPROM, False, 0)
    OPERATING_MODE = (11, 1, Access.RW, Area.EEPROM, False, 3)
    SECONDARY_ID = (12, 1, Access.RW, Area.EEPROM, False, 255)
    PROTOCOL_TYPE = (13, 1, Access.RW, Area.EEPROM, False, 2)
    HOMING_OFFSET = (20, 4, Access.RW, Area.EEPROM, True, 0)
    MOVING_THRESHOLD = (24, 4, Access.RW, Area.EEPROM, False, 10)
    TEMPERATURE_LIMIT = (31, 1, Access.RW, Area.EEPROM, False, 80)
    MAX_VOLTAGE_LIMIT = (32, 2, Access.RW, Area.EEPROM, False, 160)
    MIN_VOLTAGE_LIMIT = (34, 2, Access.RW, Area.EEPROM, False, 95)
    PWM_LIMIT = (36, 2, Access.RW, Area.EEPROM, False, 885)
    CURRENT_LIMIT = (38, 2, Access.RW, Area.EEPROM, False, 2047)
    ACCELERATION_LIMIT = (40, 4, Access.RW, Area.EEPROM, False, 32767)
    VELOCITY_LIMIT = (44, 4, Access.RW, Area.EEPROM, False, 210)
    MAX_POSITION_LIMIT = (48, 4, Access.RW, Area.EEPROM, False, 4095)
    MIN_POSITION_LIMIT = (52, 4, Access.RW, Area.EEPROM, False, 0)
    SHUTDOWN = (63, 1, Access.RW, Area.EEPROM, False, 52)

    TORQUE_ENABLE = (64, 1, Access.RW, Area.RAM, False, 0)
    LED = (65, 1, Access.RW, Area.RAM, False, 0)
    STATUS_RETURN_LEVEL = (68, 1, Access.RW, Area.RAM, False, 2)
    REGISTERED_INSTRUCTION = (69, 1, Access.R, Area.RAM, False, 0)
    HARDWARE_ERROR_STATUS = (70, 1, Access.R, Area.RAM, False, 0)
    VELOCITY_I_GAIN = (76, 2, Access.RW, Area.RAM, False, 1920)
    VELOCITY_P_GAIN = (78, 2, Access.RW, Area.RAM, False, 100)
    POSITION_D_GAIN = (80, 2, Access.RW, Area.RAM, False, 0)
    POSITION_I_GAIN = (82, 2, Access.RW, Area.RAM, False, 0)
    POSITION_P_GAIN = (84, 2, Access.RW, Area.RAM, False, 850)
    FEEDFORWARD_2ND_GAIN = (88, 2, Access.RW, Area.RAM, False, 0)
    FEEDFORWARD_1ST_GAIN = (90, 2, Access.RW, Area.RAM, False, 0)
    BUS_WATCHDOG = (98, 1, Access.RW, Area.RAM, False, 0)
    GOAL_PWM = (100, 2, Access.RW, Area.RAM, True, 885)
    GOAL_CURRENT = (102, 2, Access.RW, Area.RAM, True, 2047)
    GOAL_VELOCITY = (104, 4, Access.RW, Area.RAM, True, 0)
    PROFILE_ACCELERATION = (108, 4, Access.RW, Area.RAM, False, 0)
    PROFILE_VELOCITY = (112, 4, Access.RW, Area.RAM, False, 0)
    GOAL_POSITION = (116, 4, Access.RW, Area.RAM, True, 2048)
    REALTIME_TICK = (120, 2, Access.R, Area.RAM, False, 0)
    MOVING = (122, 1, Access.R, Area.RAM, False, 0)
    MOVING_STATUS = (123, 1, Access.R, Area.RAM, False, 0)
    PRESENT_PWM = (124, 2, Access.R, Area.RAM, True, 0)
    PRESENT_CURRENT = (126, 2, Access.R, Area.RAM, True, 0)
    PRESENT_VELOCITY = (128, 4, Access.R, Area.RAM, True, 0)
    PRESENT_POSITION = (132, 4, Access.R, Area.RAM, True, 2048)
    VELOCITY_TRAJECTORY = (136, 4, Access.R, Area.RAM, True, 0)
    POSITION_TRAJECTORY = (140, 4, Access.R, Area.RAM, True, 0)
    PRESENT_INPUT_VOLTAGE = (144, 2, Access.R, Area.RAM, False, 120)
    PRESENT_TEMPERATURE = (146, 1, Access.R, Area.RAM, False, 25)

    @property
    def address(self) -> int:
        return self.value[0]

    @property
    def size(self) -> int:
        return self.value[1]

    @property
    def access(self) -> Access:
        return self.value[2]

    @property
    def area(self) -> Area:
        return self.value[3]

    @property
    def signed(self) -> bool:
        return self.value[4]

    @property
    def initial(self) -> int:
        return self.value[5]


# Indirect addressing: Indirect Address n (2 bytes each) points Indirect Data n at any item.
INDIRECT_ADDRESS_1 = 168   # Indirect Address 1..28 at 168..222 (step 2)
INDIRECT_DATA_1 = 224      # Indirect Data 1..28 at 224..251 (step 1)
INDIRECT_ADDRESS_29 = 578  # Indirect Address 29..56 at 578..632
INDIRECT_DATA_29 = 634     # Indirect Data 29..56 at 634..661
INDIRECT_COUNT = 56

# Hardware Error Status (70) / Shutdown (63) bits.
HW_ERR_INPUT_VOLTAGE = 0x01
HW_ERR_OVERHEATING = 0x04
HW_ERR_MOTOR_ENCODER = 0x08
HW_ERR_ELECTRICAL_SHOCK = 0x10
HW_ERR_OVERLOAD = 0x20
HW_ERROR_NAMES = {
    HW_ERR_INPUT_VOLTAGE: "input voltage",
    HW_ERR_OVERHEATING: "overheating",
    HW_ERR_MOTOR_ENCODER: "motor encoder",
    HW_ERR_ELECTRICAL_SHOCK: "electrical shock",
    HW_ERR_OVERLOAD: "overload",
}

# Baud Rate (8) codes, MX(2.0).
BAUD_CODES = {0: 9_600, 1: 57_600, 2: 115_200, 3: 1_000_000, 4: 2_000_000,
              5: 3_000_000, 6: 4_000_000, 7: 4_500_000}

# Unit conversions (e-Manual).
PULSES_PER_REV = 4096
POSITION_CENTER = 2048
CURRENT_UNIT_A = 0.00336        # Present/Goal Current, A per count
VELOCITY_UNIT_RPM = 0.229       # Present/Goal Velocity, rev/min per count
VOLTAGE_UNIT_V = 0.1            # Present Input Voltage, V per count
RETURN_DELAY_UNIT_S = 2e-6      # Return Delay Time, s per count

MX106_MODEL_NUMBER = 321
