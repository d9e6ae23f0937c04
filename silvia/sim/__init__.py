"""The robot body behind the emulator: a quasi-static compliant hexapod (docs/sim.md).

It may import silvia core and drivers; the executor (silvia.execution) never imports it: the body
sits behind the emulated bus, and only the top level (CLI, daemon, tests) wires the two together.
"""

from silvia.sim.body import FALL_REASONS, BodyState, Contact, FallReport, RobotBody, RobotFell
from silvia.sim.config import SIM_SCHEMA, SimSettings, load_sim_settings
from silvia.sim.emulated import (
    EmulatedRobot,
    Stance,
    emulated_robot,
    emulated_robot_for_plan,
    emulated_robot_for_scenario,
)
from silvia.sim.legs import LegChains

__all__ = [
    "FALL_REASONS",
    "SIM_SCHEMA",
    "BodyState",
    "Contact",
    "EmulatedRobot",
    "FallReport",
    "LegChains",
    "RobotBody",
    "RobotFell",
    "SimSettings",
    "Stance",
    "emulated_robot",
    "emulated_robot_for_plan",
    "emulated_robot_for_scenario",
    "load_sim_settings",
]
