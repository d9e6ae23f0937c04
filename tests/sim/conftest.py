"""Fixtures of the body-simulation tests: one planned parallel-wall transition, and helpers that
drive the emulated servos directly through their control tables (lockstep, no bus traffic)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pytest

from drivers.dynamixel.tables import Reg
from drivers.servo_map import ServoMap, parse_servo_map


@pytest.fixture(scope="session")
def plan(tmp_path_factory):
    """A nominal parallel-wall plan (3 starts: its stances, not the search, are under test)."""
    from silvia.plan import load_plan

    from tests.shared_solves import plan_file

    return load_plan(plan_file(tmp_path_factory.mktemp("plan"), "parallel-wall", "--starts", "3"))


@pytest.fixture(scope="session")
def scenario():
    from silvia.scenario import load_scenario

    return load_scenario("parallel-wall")


@pytest.fixture(scope="session")
def servo_map(scenario) -> ServoMap:
    return parse_servo_map(scenario.robot.data["servos"])


def torque_on(emu) -> None:
    """What a bring-up plus enable_torque does to every servo: goal := present, torque on."""
    with emu.lock:
        for sid in emu.servo_ids:
            s = emu.servo(sid)
            s.poke(Reg.GOAL_POSITION, s.read(Reg.PRESENT_POSITION))
            s.poke(Reg.TORQUE_ENABLE, 1)


def set_goals(emu, servo_map: ServoMap, goals_rad: Mapping[str, float]) -> None:
    """Goal angles [rad] per joint, written into both servos' Goal Position as the driver would."""
    with emu.lock:
        for name, q in goals_rad.items():
            j = servo_map.joint(name)
            for k, sid in enumerate(j.servo_ids):
                emu.servo(sid).poke(Reg.GOAL_POSITION, j.rad_to_raw(k, float(q)))


def leg_goals(robot, leg: str, q) -> dict[str, float]:
    return {j.name: float(v) for j, v in zip(robot.leg(leg).joints, np.asarray(q))}
