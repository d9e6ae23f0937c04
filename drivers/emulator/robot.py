"""Build the emulated bus of a robot from the ``servos:`` section (servo map) of its description.

The robot is resolved and loaded by :func:`silvia.robot.load_robot` (the one loader); the servo
map is parsed from the loaded description's data.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import replace
from typing import Any

from drivers.emulator.bus import BAUD_TO_CODE, BusEmulator
from drivers.emulator.faults import FaultPlan, load_fault_plan
from drivers.emulator.params import ServoParams
from drivers.servo_map import parse_servo_map, robot_joint_names
from silvia.errors import ConfigError
from silvia.robot import Robot, load_robot, resolve_robot_path, robot_from_dict

__all__ = ["emulator_for_robot", "resolve_robot_path", "servo_params_from_map"]


def servo_params_from_map(data: Mapping[str, Any], *, source: str | None = None,
                          defaults: ServoParams | None = None) -> tuple[list[ServoParams], int]:
    """(one ServoParams per servo of the robot's servo map, the map's baud rate).

    The map is parsed by :func:`drivers.servo_map.parse_servo_map` (errors name the field). Each
    joint becomes one shaft named after the joint, with each servo's direction as its mounting
    sign; the hidden zero-offset error is set so that the map's zero offsets (0 without a
    calibration) are exactly right (zero_offset_error = direction * zero_offset); change it per
    servo with ``overrides`` to give calibration something to find.
    """
    if "servos" not in data:
        raise ConfigError("no 'servos:' section (the servo map) in the robot description",
                          source=source, field="servos")
    smap = parse_servo_map(data["servos"], source=source,
                           expected_joints=robot_joint_names(data, source=source))
    base = defaults or ServoParams(id=1)
    out: list[ServoParams] = []
    for j in smap.joints:
        for sid, d, z in zip(j.servo_ids, j.directions, j.zero_offsets_rad):
            out.append(replace(base, id=sid, direction=int(d), shaft=j.name, zero_offset_error_rad=d * z,
                               torque_constant_nm_per_a=smap.torque_constant_nm_per_a))
    return out, smap.bus.baud_rate


def emulator_for_robot(robot: str | os.PathLike[str] | Robot | Mapping[str, Any] = "silvia", baud: int | None = None,
                       faults: FaultPlan | str | os.PathLike[str] | None = None, *,
                       overrides: Mapping[int, Mapping[str, Any]] | None = None,
                       defaults: ServoParams | None = None, **kwargs: Any) -> BusEmulator:
    """An emulated bus with every servo of the robot's servo map, paired per joint.

    ``robot``: a robot name, a robot YAML path, or an already parsed robot description (a
    mapping with its ``servos:`` section, e.g. ``Robot.data``). ``baud``: wire timing in bit/s (None: none); the servos' Baud Rate code follows ``baud`` or
    else the map's ``baud_rate``. ``faults``: a FaultPlan or a path to a faults YAML file.
    ``defaults``: ServoParams whose physical fields every servo starts from; ``overrides``: per
    servo id, ServoParams fields to change (e.g. ``{3: {"zero_offset_error_rad": 0.05}}`` for a
    servo mounted one tooth off). Other keyword arguments go to :class:`BusEmulator`
    (``realtime``, ``max_step_s`` ...).
    """
    if baud is not None and baud not in BAUD_TO_CODE:
        raise ConfigError(f"baud rate {baud} bit/s is not an MX-106(2.0) rate; use one of {sorted(BAUD_TO_CODE)}",
                          field="baud")
    if isinstance(robot, Mapping):     # a robot description already parsed (e.g. the copy inside a plan)
        loaded = robot_from_dict(dict(robot), source=str(robot.get("name", "robot description")))
    else:
        loaded = robot if isinstance(robot, Robot) else load_robot(robot)
    path = loaded.source
    params, map_baud = servo_params_from_map(loaded.data, source=path, defaults=defaults)
    if overrides:
        known = {p.id for p in params}
        unknown = sorted(set(overrides) - known)
        if unknown:
            raise ValueError(f"overrides name servo ids {unknown} that are not in the servo map of {path}")
        params = [replace(p, **overrides[p.id]) if p.id in overrides else p for p in params]
    if faults is not None and not isinstance(faults, FaultPlan):
        faults = load_fault_plan(faults)
    code = BAUD_TO_CODE.get(baud if baud is not None else map_baud)
    if code is None:
        raise ConfigError(f"baud rate {baud or map_baud} is not an MX-106(2.0) rate; use one of "
                          f"{sorted(BAUD_TO_CODE)}", source=str(path), field="servos.baud_rate")
    kwargs.setdefault("baud_code", code)
    return BusEmulator(params, baud=baud, faults=faults, **kwargs)
