"""The silvia-calibration/1 file: round trip, the store that keeps every calibration, refusals."""

from __future__ import annotations

import datetime as dt
import re
from dataclasses import replace
from pathlib import Path

import pytest
import yaml

from drivers.servo_map import load_servo_map, parse_servo_map, robot_joint_names
from silvia.calibration_data import (
    CalibrationStore,
    StiffnessFit,
    load_calibration,
    nominal_calibration,
    resolve_stiffness,
    write_calibration,
)
from silvia.errors import ConfigError
from silvia.robot import bundled_robot_path, load_robot


@pytest.fixture(scope="module")
def robot():
    return load_robot("silvia")


def _measured(robot, k=61.5):
    cal = nominal_calibration(robot, note="test")
    j = cal.joint("LF_knee")
    upd = replace(j, stiffness=StiffnessFit(k, 0.9995, 0.01, 0.02, 17, 0.05), zero_offsets_rad=(0.0, 0.0123),
                  torque_constants_nm_per_a=(1.40, 1.75))
    return cal.with_joints({"LF_knee": upd}, routine="stiffness", note="bench test")


def test_round_trip_through_a_store_keeps_every_value(tmp_path, robot):
    cal = _measured(robot)
    store = CalibrationStore(tmp_path / "cal")
    path = store.add(cal)
    back = load_calibration(tmp_path / "cal", robot=robot)
    assert back.source == str(path)
    assert back.robot_name == "silvia" and back.robot_sha256 == robot.sha256
    assert back.stiffness_nm_per_rad("LF_knee") == pytest.approx(61.5)
    assert back.stiffness_nm_per_rad("LF_hip_yaw") is None
    assert back.joint("LF_knee").zero_offsets_rad == pytest.approx((0.0, 0.0123))
    assert back.joint("LF_knee").torque_constants_nm_per_a == pytest.approx((1.40, 1.75))
    assert back.joint("LF_knee").stiffness.r2 == pytest.approx(0.9995)
    assert back.routines == ("stiffness",) and back.operator_note == "bench test"
    assert back.joint_names == tuple(robot_joint_names(robot.data))
    assert not back.warnings


def test_a_new_calibration_never_overwrites_the_previous_one(tmp_path, robot):
    store = CalibrationStore(tmp_path)
    first = store.add(_measured(robot, 60.0))
    second = store.add(_measured(robot, 64.0))      # same second: gets a suffix, not the same name
    assert first != second and first.exists() and second.exists()
    assert store.in_use_path() == second
    assert store.load_in_use(robot=robot).stiffness_nm_per_rad("LF_knee") == pytest.approx(64.0)
    store.use(first.name)
    assert store.load_in_use(robot=robot).stiffness_nm_per_rad("LF_knee") == pytest.approx(60.0)
    assert store.files() == sorted([first, second])
    with pytest.raises(ConfigError, match="exists; a calibration never overwrites"):
        write_calibration(_measured(robot), first)
    with pytest.raises(ConfigError, match="no calibration 'nope.yaml'"):
        store.use("nope.yaml")


def test_an_empty_store_has_no_calibration_in_use(tmp_path, robot):
    assert CalibrationStore(tmp_path).load_in_use(robot=robot) is None
    with pytest.raises(ConfigError, match="no calibration is in use"):
        load_calibration(tmp_path, robot=robot)


def _file(tmp_path, robot, mutate) -> Path:
    p = tmp_path / "a.yaml"
    write_calibration(_measured(robot), p)
    data = yaml.safe_load(p.read_text())
    mutate(data)
    q = tmp_path / "b.yaml"
    q.write_text(yaml.safe_dump(data, sort_keys=False))
    return q


def _knee(d):
    return d["joints"]["LF_knee"]


@pytest.mark.parametrize("mutate, field, message", [
    (lambda d: d["robot"].update(name="other"), "robot.name", "this calibration is for robot 'other', not 'silvia'"),
    (lambda d: d["robot"].update(sha256="0" * 64), "robot.sha256", "another version of the robot description"),
    (lambda d: _knee(d)["stiffness"].update(k_nm_per_rad=float("nan")), "joints.LF_knee.stiffness.k_nm_per_rad",
     "must be a finite number"),
    (lambda d: _knee(d)["stiffness"].update(k_nm_per_rad=-3.0), "joints.LF_knee.stiffness.k_nm_per_rad", "must be > 0"),
    (lambda d: _knee(d).update(torque_constants_nm_per_a=[1.6, 0.0]), "joints.LF_knee.torque_constants_nm_per_a[1]",
     "must be > 0"),
    (lambda d: _knee(d).update(zero_offsets_rad=[0.0, float("inf")]), "joints.LF_knee.zero_offsets_rad[1]",
     "must be a finite number"),
    (lambda d: _knee(d).update(servos=[6, 5]), "joints.LF_knee.servos", "differ from the servo map's [5, 6]"),
    (lambda d: _knee(d).pop("torque_constants_nm_per_a"), "joints.LF_knee.torque_constants_nm_per_a",
     "missing required field"),
    (lambda d: _knee(d).update(stifness={}), "joints.LF_knee.stifness", "stiffness"),   # names it, suggests the fix
    (lambda d: d["joints"].pop("RR_knee"), "joints", "missing ['RR_knee']"),
    (lambda d: d.update(schema="silvia-calibration/2"), "schema", "version 2 is not supported"),
    (lambda d: d.update(date="yesterday"), "date", "expected an ISO 8601 date"),
])
def test_bad_calibrations_are_refused_naming_the_field(tmp_path, robot, mutate, field, message):
    p = _file(tmp_path, robot, mutate)
    with pytest.raises(ConfigError, match=re.escape(message)) as e:
        load_calibration(p, robot=robot)
    assert e.value.field == field
    assert str(p) in str(e.value)


def test_a_truncated_file_is_refused(tmp_path, robot):
    p = tmp_path / "a.yaml"
    write_calibration(_measured(robot), p)
    text = p.read_text()
    cut = tmp_path / "cut.yaml"
    cut.write_text(text[: text.index("LF_knee:") + 30])     # a write cut short mid-joint
    with pytest.raises(ConfigError) as e:
        load_calibration(cut, robot=robot)
    assert str(cut) in str(e.value)
    cut.write_text(text[: len(text) // 3] + "\n  ]: {")
    with pytest.raises(ConfigError, match="malformed YAML at line"):
        load_calibration(cut, robot=robot)


def test_an_old_calibration_loads_with_a_warning(tmp_path, robot):
    p = tmp_path / "a.yaml"
    write_calibration(_measured(robot), p)
    later = dt.datetime.now(dt.timezone.utc) + dt.timedelta(days=200)
    cal = load_calibration(p, robot=robot, now=later)
    assert len(cal.warnings) == 1 and "older than 90 days" in cal.warnings[0]
    assert not load_calibration(p, robot=robot, now=later, max_age_days=365).warnings


def test_stiffness_falls_back_to_nominal_where_not_measured(robot):
    names = robot_joint_names(robot.data)
    k, fallback = resolve_stiffness(_measured(robot), names, 60.0)
    assert k["LF_knee"] == pytest.approx(61.5) and k["RR_knee"] == 60.0
    assert "LF_knee" not in fallback and len(fallback) == 17
    k, fallback = resolve_stiffness(None, names, {n: 50.0 + i for i, n in enumerate(names)})
    assert k[names[3]] == 53.0 and fallback == tuple(names)


def test_the_servo_map_takes_offsets_and_torque_constants_from_the_calibration(robot):
    path = bundled_robot_path("silvia")
    sha_before = load_robot(path).sha256
    smap = load_servo_map(path, _measured(robot))
    j = smap.joint("LF_knee")
    assert j.zero_offsets_rad == pytest.approx((0.0, 0.0123))
    assert smap.torque_constant(5) == pytest.approx(1.40) and smap.torque_constant(6) == pytest.approx(1.75)
    assert load_servo_map(path).torque_constant(6) == pytest.approx(1.615)
    assert load_servo_map(path).joint("LF_knee").zero_offsets_rad == (0.0, 0.0)
    assert j.raw_to_rad(1, 2048) == pytest.approx(-0.0123)
    assert load_robot(path).sha256 == sha_before


def test_a_zero_offset_in_the_robot_description_is_refused(robot):
    data = yaml.safe_load(bundled_robot_path("silvia").read_text())
    data["servos"]["joints"]["LF_knee"]["zero_offset_rad"] = [0.0, 0.01]
    with pytest.raises(ConfigError, match="silvia calibrate pairs") as e:
        parse_servo_map(data["servos"], expected_joints=robot_joint_names(data))
    assert e.value.field == "servos.joints.LF_knee.zero_offset_rad"
