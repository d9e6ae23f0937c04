"""Fixtures of the execution tests: one fresh parallel-wall plan (tripod sequence, about 1 s) and
the robot, servo map and nominal stiffness it is executed with."""

from __future__ import annotations

from pathlib import Path

import pytest

from drivers.servo_map import load_servo_map
from silvia.cli import main
from silvia.plan import load_plan
from silvia.robot import bundled_robot_path, load_robot


@pytest.fixture(scope="session")
def wall_plan_file(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("plans") / "parallel-wall.yaml"
    rc = main(["plan", "parallel-wall", "--sequence", "LF LR RM / LM RF RR", "--workers", "1", "-o", str(out)])
    assert rc == 0 and out.exists()
    return out


@pytest.fixture()
def wall_plan(wall_plan_file):
    return load_plan(wall_plan_file)


@pytest.fixture(scope="session")
def robot():
    return load_robot("silvia")


@pytest.fixture(scope="session")
def servo_map():
    return load_servo_map(bundled_robot_path("silvia"))


@pytest.fixture(scope="session")
def stiffness(servo_map):
    from silvia.execution import joint_stiffness

    return joint_stiffness(servo_map)


@pytest.fixture(scope="session")
def wall_trajectories(wall_plan_file, stiffness, robot, servo_map):
    from silvia.execution import build_round_trajectories

    return build_round_trajectories(load_plan(wall_plan_file), stiffness, robot, servo_map)
