"""Build the emulated bus of a robot from the ``servos:`` section (servo map) of its description."""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path
from collections.abc import Mapping
from typing import Any

from drivers.emulator.bus import BAUD_TO_CODE, BusEmulator
from drivers.emulator.faults import FaultPlan, load_fault_plan
from drivers.emulator.params import ServoParams
from silvia.errors import ConfigError
from silvia.yamlio import Validator, load_yaml_file

__all__ = ["emulator_for_robot", "resolve_robot_path", "servo_params_from_map"]

_ROBOTS_DIR = Path(__file__).resolve().parents[2] / "silvia" / "robots"


def resolve_robot_path(robot: str | os.PathLike[str]) -> Path:
    """A robot name ("silvia" -> silvia/robots/silvia.yaml) or a path to a robot YAML."""
    p = Path(robot)
    if p.suffix in (".yaml", ".yml") or p.is_file():
        return p
    candidate = _ROBOTS_DIR / f"{robot}.yaml"
    if candidate.exists():
        return candidate
    known = sorted(x.stem for x in _ROBOTS_DIR.glob("*.yaml"))
    raise ConfigError(f"unknown robot {str(robot)!r}: not a file and not one of {known}")


def servo_params_from_map(data: dict[str, Any], *, source: str | None = None,
                          defaults: ServoParams | None = None) -> tuple[list[ServoParams], int]:
    """(one ServoParams per servo of the map, the map's baud rate). Each joint becomes one shaft
    named after the joint; the servo's hidden zero-offset error is set so that the map's
    ``zero_offset_rad`` is exactly right (zero_offset_error = direction * zero_offset_rad)."""
    v = Validator(data, source=source).child("servos")
    baud = v.integer("baud_rate", 1_000_000, minimum=9_600, maximum=4_500_000)
    kt = v.number("torque_constant_nm_per_a", 1.615, positive=True)
    joints = v.child("joints")
    out: list[ServoParams] = []
    seen: dict[int, str] = {}
    base = defaults or ServoParams(id=1)
    for name, j in joints.items():
        ids_v = j.child("servos")
        ids_v.sequence(min_length=1)
        n = len(ids_v.data)
        dirs = j.vector("direction", n, default=[1.0] * n)
        zeros = j.vector("zero_offset_rad", n, default=[0.0] * n)
        for k in range(n):
            e = ids_v.child(k)
            if isinstance(e.data, bool) or not isinstance(e.data, int) or not 0 <= e.data <= 252:
                raise e.error(f"expected a servo id 0..252, got {e.data!r}")
            sid = int(e.data)
            if sid in seen:
                raise e.error(f"servo id {sid} is already used by joint {seen[sid]}")
            seen[sid] = name
            d = dirs[k]
            if d not in (1.0, -1.0):
                raise j.child("direction").child(k).error(f"must be 1 or -1, got {d:g}")
            out.append(replace(base, id=sid, direction=int(d), shaft=name,
                               zero_offset_error_rad=int(d) * zeros[k], torque_constant_nm_per_a=kt))
    if not out:
        raise joints.error("no joints in the servo map")
    return out, baud


def emulator_for_robot(robot: str | os.PathLike[str] = "silvia", baud: int | None = None,
                       faults: FaultPlan | str | os.PathLike[str] | None = None, *,
                       overrides: Mapping[int, Mapping[str, Any]] | None = None,
                       defaults: ServoParams | None = None, **kwargs: Any) -> BusEmulator:
    """An emulated bus with every servo of the robot's servo map, paired per joint.

    ``baud``: wire timing in bit/s (None: none); the servos' Baud Rate code follows ``baud`` or
    else the map's ``baud_rate``. ``faults``: a FaultPlan or a path to a faults YAML file.
    ``defaults``: ServoParams whose physical fields every servo starts from; ``overrides``: per
    servo id, ServoParams fields to change (e.g. ``{3: {"zero_offset_error_rad": 0.05}}`` for a
    servo mounted one tooth off). Other keyword arguments go to :class:`BusEmulator`
    (``realtime``, ``max_step_s`` ...).
    """
    path = resolve_robot_path(robot)
    data = load_yaml_file(path, expect_schema="silvia-robot/1")
    params, map_baud = servo_params_from_map(data, source=str(path), defaults=defaults)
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
