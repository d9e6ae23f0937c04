"""Robot description: load and validate ``silvia-robot/1`` YAML into frozen dataclasses.

The file is the single home of every physical number (mass, geometry, limits). A leg is a serial
chain in URDF semantics; see :mod:`silvia.kinematics` for the forward kinematics it implies.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from silvia.yamlio import Validator, file_sha256, load_yaml_file

__all__ = ["LEG_NAMES", "Joint", "Leg", "Robot", "ToeContact", "bundled_robot_path", "load_robot", "robot_from_dict"]

LEG_NAMES = ("LF", "LM", "LR", "RF", "RM", "RR")
ROBOT_SCHEMA = "silvia-robot/1"
_ROBOTS_DIR = Path(__file__).parent / "robots"


@dataclass(frozen=True)
class Joint:
    """A revolute joint: fixed transform from the parent frame, then rotation about ``axis``."""

    name: str
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    axis: tuple[float, float, float]
    limits: tuple[float, float]  # rad


@dataclass(frozen=True)
class Leg:
    name: str
    mount_xyz: tuple[float, float, float]  # leg base frame in the body frame, m
    mount_rpy: tuple[float, float, float]  # rad
    joints: tuple[Joint, ...]
    toe: tuple[float, float, float]  # toe point in the last joint's frame, m

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @property
    def lower(self) -> np.ndarray:
        return np.array([j.limits[0] for j in self.joints])

    @property
    def upper(self) -> np.ndarray:
        return np.array([j.limits[1] for j in self.joints])


@dataclass(frozen=True)
class ToeContact:
    """How the toes touch a surface, and the least support margin (silvia.margin) a plan may use."""

    model: str  # "point": a point contact, force only (no moment), inside the friction cone
    min_margin: float  # fraction of m·g (docs/planner.md, "Support margin")


@dataclass(frozen=True)
class Robot:
    name: str
    mass: float  # kg
    com: tuple[float, float, float]  # centre of mass in the body frame, m
    gravity: float  # m/s^2
    legs: tuple[Leg, ...]
    tau_max: float  # N·m per joint
    max_jt_inf: float  # m, the paper's max||J^T||_inf (used by the bound torque model)
    nominal_height: float  # m
    nominal_toe_in_mount: tuple[float, float, float]  # m
    toe_contact: ToeContact = ToeContact("point", 0.1)
    data: dict[str, Any] = field(repr=False, compare=False, default_factory=dict)
    source: str | None = None
    sha256: str | None = None

    @property
    def leg_names(self) -> tuple[str, ...]:
        return tuple(leg.name for leg in self.legs)

    @property
    def weight(self) -> float:
        """m·g in N."""
        return self.mass * self.gravity

    def leg(self, name: str) -> Leg:
        for leg in self.legs:
            if leg.name == name:
                return leg
        raise KeyError(f"no leg {name!r}; legs are {list(self.leg_names)}")


def bundled_robot_path(name: str) -> Path:
    return _ROBOTS_DIR / f"{name}.yaml"


def load_robot(name_or_path: str | Path = "silvia") -> Robot:
    """Load a bundled robot by name (``silvia``) or a robot YAML file by path."""
    p = Path(name_or_path)
    if not p.is_file() and not p.suffix:
        candidate = bundled_robot_path(str(name_or_path))
        if not candidate.exists():
            from silvia.errors import ConfigError

            known = sorted(x.stem for x in _ROBOTS_DIR.glob("*.yaml"))
            raise ConfigError(f"unknown robot {str(name_or_path)!r}; bundled robots: {known}, or give a path to a YAML file")
        p = candidate
    data = load_yaml_file(p, expect_schema=ROBOT_SCHEMA)
    return robot_from_dict(data, source=str(p), sha256=file_sha256(p))


def _vec3(v: Validator, key: str, default: tuple[float, float, float] | None = None) -> tuple[float, float, float]:
    x = v.vector(key, 3, default=default)
    return (x[0], x[1], x[2])


def robot_from_dict(data: dict[str, Any], *, source: str | None = None, sha256: str | None = None) -> Robot:
    """Validate a parsed robot description. Errors name the field (``legs.LF.joints[1].limits``)."""
    v = Validator(data, source=source)
    name = v.string("name")
    mass = v.number("mass", positive=True)
    com = _vec3(v, "com")
    gravity = v.number("gravity", positive=True)
    names = v.child("leg_names").sequence(min_length=1)
    if len(set(names)) != len(names):
        raise v.child("leg_names").error(f"leg names must be unique, got {list(names)}")
    lim = v.child("limits")
    tau_max = lim.number("tau_max", positive=True)
    max_jt = lim.number("max_jt_inf", positive=True)
    ns = v.child("nominal_stance")
    nominal_height = ns.number("height", positive=True)
    nominal_toe = _vec3(ns, "toe_in_mount")
    tc = v.child("toe_contact")
    toe_contact = ToeContact(tc.string("model", choices=["point"]), tc.number("min_margin", nonnegative=True))

    legs_v = v.child("legs")
    legs_map = legs_v.mapping()
    missing = [n for n in names if n not in legs_map]
    if missing:
        raise legs_v.error(f"leg(s) {missing} listed in leg_names have no description")
    extra = [n for n in legs_map if n not in names]
    if extra:
        raise legs_v.error(f"leg(s) {extra} are described but not listed in leg_names")
    legs = []
    joint_names: set[str] = set()
    for leg_name in names:
        lv = legs_v.child(str(leg_name))
        mount = lv.child("mount")
        joints_v = lv.child("joints")
        joints = []
        for k in range(len(joints_v.sequence(min_length=1))):
            jv = joints_v.child(k)
            jname = jv.string("name")
            if jname in joint_names:
                raise jv.error(f"joint name {jname!r} is used twice", "name")
            joint_names.add(jname)
            axis = jv.unit_vector("axis")
            limits = jv.vector("limits", 2)
            if not limits[0] < limits[1]:
                raise jv.child("limits").error(f"expected [lower, upper] with lower < upper, got {list(limits)}")
            joints.append(Joint(jname, _vec3(jv, "xyz"), _vec3(jv, "rpy", (0.0, 0.0, 0.0)), axis, (limits[0], limits[1])))
        legs.append(Leg(str(leg_name), _vec3(mount, "xyz"), _vec3(mount, "rpy", (0.0, 0.0, 0.0)), tuple(joints), _vec3(lv, "toe")))
    return Robot(
        name=name, mass=mass, com=com, gravity=gravity, legs=tuple(legs), tau_max=tau_max,
        max_jt_inf=max_jt, nominal_height=nominal_height, nominal_toe_in_mount=nominal_toe, toe_contact=toe_contact,
        data=copy.deepcopy(data), source=source, sha256=sha256,
    )
