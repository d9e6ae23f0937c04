"""The servo map: parsing the robot description's `servos:` section and the angle conversions."""

from __future__ import annotations

import copy
import math
import re
from pathlib import Path
from typing import Any

import pytest
import yaml

from drivers.servo_map import load_servo_map, parse_servo_map, robot_joint_names
from silvia.errors import ConfigError


@pytest.fixture
def robot(robot_yaml: Path) -> dict[str, Any]:
    return yaml.safe_load(robot_yaml.read_text())


def _parse(robot: dict[str, Any]):
    return parse_servo_map(robot["servos"], source="robot.yaml", expected_joints=robot_joint_names(robot))


def test_silvia_map_has_18_joints_and_36_distinct_servos(robot_yaml: Path) -> None:
    m = load_servo_map(robot_yaml)
    assert len(m.joints) == 18
    assert sorted(m.servo_ids) == list(range(1, 37))
    assert m.joint("LF_knee").servo_ids == (5, 6)
    assert m.joint("LF_knee").directions == (1, -1)
    assert m.bus.return_delay_time_us == 0 and m.bus.operating_mode == 3
    assert m.torque_constant_nm_per_a == pytest.approx(1.615)
    assert m.describe_servo(6) == "id 6 (LF_knee, servo 2 of 2)"


def test_raw_and_radian_conversions_round_trip_with_direction_and_offset(robot: dict[str, Any]) -> None:
    j = _parse(robot).with_zero_offsets({"LF_knee": (0.1, -0.05)}).joint("LF_knee")
    for q in (-1.0, 0.0, 0.3, 1.2):
        raw0, raw1 = j.rad_to_raw(0, q), j.rad_to_raw(1, q)
        assert j.raw_to_rad(0, raw0) == pytest.approx(q, abs=2 * math.pi / 4096)
        assert j.raw_to_rad(1, raw1) == pytest.approx(q, abs=2 * math.pi / 4096)
    # the mirrored servo moves the other way on the wire
    assert j.rad_to_raw(0, 0.5) - j.rad_to_raw(0, 0.0) == pytest.approx(326, abs=1)
    assert j.rad_to_raw(1, 0.5) - j.rad_to_raw(1, 0.0) == pytest.approx(-326, abs=1)
    # q = d·(raw − 2048)·2π/4096 − offset
    assert j.raw_to_rad(0, 2048) == pytest.approx(-0.1)
    assert j.raw_to_rad(1, 2048) == pytest.approx(0.05)


@pytest.mark.parametrize("mutate, field, message", [
    (lambda s: s["joints"]["LF_knee"].update(servos=[5, 1]), "servos.joints.LF_knee.servos",
     "servo id 1 is used by both LF_hip_yaw and LF_knee"),
    (lambda s: s["joints"]["LF_knee"].update(servos=[5, 253]), "servos.joints.LF_knee.servos[1]",
     "servo id must be in 0..252"),
    (lambda s: s["joints"]["LF_knee"].update(servos=[5, 5]), "servos.joints.LF_knee.servos",
     "need different ids"),
    (lambda s: s["joints"]["LF_knee"].update(direction=[1, 0]), "servos.joints.LF_knee.direction[1]",
     "direction must be 1 or -1"),
    (lambda s: s["joints"].update(LF_ankle=s["joints"].pop("LF_knee")), "servos.joints",
     "missing ['LF_knee']; not joints of the robot ['LF_ankle']"),
    (lambda s: s.update(baud_rate=4_500_000), "servos.baud_rate", "cannot be opened by the Python dynamixel-sdk"),
    (lambda s: s.update(operating_mode=1), "servos.operating_mode", "must be one of [3, 4, 5]"),
    (lambda s: s.update(drive_mode=1), "servos.drive_mode", "bit 0 (reverse direction) must be clear"),
    (lambda s: s.update(return_delay_time_us=3), "servos.return_delay_time_us", "multiple of 2"),
    (lambda s: s.update(torque_constant_nm_per_a=0), "servos.torque_constant_nm_per_a", "must be > 0"),
    (lambda s: s.update(baudrate=1), "servos.baudrate", "unknown field(s) ['baudrate'] (did you mean 'baud_rate'?)"),
])
def test_invalid_maps_are_refused_naming_the_field(robot: dict[str, Any], mutate, field: str, message: str) -> None:
    bad = copy.deepcopy(robot)
    mutate(bad["servos"])
    with pytest.raises(ConfigError, match=re.escape(message)) as info:
        _parse(bad)
    assert info.value.field == field
    assert info.value.source == "robot.yaml"


def test_monitor_settings_are_optional_and_validated(robot: dict[str, Any]) -> None:
    robot["servos"]["monitor"] = {"loss_window_s": 0.5, "num_retry": 1}
    m = _parse(robot)
    assert m.monitor.loss_window_s == 0.5 and m.monitor.num_retry == 1
    robot["servos"]["monitor"] = {"loss_window_s": -1}
    with pytest.raises(ConfigError, match="must be > 0"):
        _parse(robot)
    robot["servos"]["monitor"] = {"quiet_guard_slack_s": 0.004}
    assert _parse(robot).monitor.quiet_guard_slack_s == 0.004
    robot["servos"]["monitor"] = {"quiet_guard_slack_s": 2}
    with pytest.raises(ConfigError, match="must be <= 0.5") as info:
        _parse(robot)
    assert info.value.field == "servos.monitor.quiet_guard_slack_s"


def test_missing_servos_section_is_a_config_error(tmp_path: Path, robot: dict[str, Any]) -> None:
    del robot["servos"]
    p = tmp_path / "r.yaml"
    p.write_text(yaml.safe_dump(robot))
    with pytest.raises(ConfigError, match="no 'servos:' section"):
        load_servo_map(p)
