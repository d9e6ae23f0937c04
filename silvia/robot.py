"""Robot description: load and validate ``silvia-robot/1`` YAML into frozen dataclasses.

The file is the single home of every physical number (mass, geometry, limits). A leg is a serial
chain in URDF semantics; see :mod:`silvia.kinematics` for the forward kinematics it implies.
"""

from __future__ import annotations

import copy
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from silvia.errors import ConfigError
from silvia.yamlio import Validator, file_sha256, load_yaml_file

__all__ = ["LEG_NAMES", "BarToe", "Joint", "Leg", "MotionLimits", "Robot", "ToeContact", "bundled_robot_path", "load_robot",
           "resolve_robot_path", "robot_from_dict"]

LEG_NAMES = ("LF", "LM", "LR", "RF", "RM", "RR")
ROBOT_SCHEMA = "silvia-robot/1"
_ROBOTS_DIR = Path(__file__).parent / "robots"

# The fields a robot file may have, per section: a misspelt key (``rpyy:``) is an error instead of
# a silently dropped value. A new field is ONE entry in the list of its section.
ROBOT_KEYS = ["schema", "name", "mass", "com", "gravity", "leg_names", "limits", "nominal_stance", "legs",
              "servos", "toe_contact", "motion"]
TOE_CONTACT_KEYS = ["model", "min_margin", "bar"]
BAR_KEYS = ["length", "axis", "max_tilt", "legs"]
MAX_BAR_TILT_RAD = 0.5  # rad (29°): beyond this a tilted bar stands on one end, whatever its rubber
MOTION_KEYS = ["swing_clearance_m", "joint_velocity_rad_s", "joint_acceleration_rad_s2", "min_leg_singular_value_m"]
LIMITS_KEYS = ["tau_max", "max_jt_inf"]
NOMINAL_STANCE_KEYS = ["height", "toe_in_mount"]
LEG_KEYS = ["mount", "joints", "toe"]
MOUNT_KEYS = ["xyz", "rpy"]
JOINT_KEYS = ["name", "xyz", "rpy", "axis", "limits"]
# Plausible ranges: outside them a number is a typo or a unit error, not a robot.
MAX_MASS_KG = 1000.0
MAX_GRAVITY = 100.0
MAX_TORQUE_NM = 1000.0
MAX_LENGTH_M = 10.0
MAX_ANGLE_RAD = 4 * 3.141592653589793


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
class MotionLimits:
    """The ``motion:`` section: limits of executed trajectories (silvia.execution)."""

    swing_clearance_m: float  # m, lift of a swing toe along its surface normal
    joint_velocity_rad_s: float  # rad/s, every joint
    joint_acceleration_rad_s2: float  # rad/s^2, every joint
    min_leg_singular_value_m: float  # m, a loaded leg's Jacobian must not be closer to singular


@dataclass(frozen=True)
class BarToe:
    """A straight bar toe (docs/planner.md, "Bar toes"): a line contact of ``length`` centred on the
    toe point, along ``axis`` (unit, in the frame of the leg's last joint). On a surface it acts as
    two point contacts at its ends, each in its own friction cone, so it carries a contact torque
    about the toe point: up to (length/2)·f_n across the bar, torsion about the normal by friction,
    none about its own axis. It counts as lying flat while its axis is within ``max_tilt`` of the
    surface plane."""

    length: float  # m
    axis: tuple[float, float, float]  # unit, last joint's frame
    max_tilt: float  # rad
    legs: tuple[str, ...]  # the legs that have a bar toe (the others are points)


@dataclass(frozen=True)
class ToeContact:
    """How the toes touch a surface, and the least support margin (silvia.margin) a plan may use."""

    model: str  # "point": force only (no moment); "bar": ``bar`` legs carry a contact torque too
    min_margin: float  # fraction of m·g (docs/planner.md, "Support margin")
    bar: BarToe | None = None  # the bar of model "bar"; None for point toes

    def bar_legs(self) -> tuple[str, ...]:
        """Legs with a bar toe (empty for point toes)."""
        return self.bar.legs if self.bar is not None else ()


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
    motion: MotionLimits | None = None  # None: the description has no ``motion:`` section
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


def resolve_robot_path(name_or_path: str | os.PathLike[str] = "silvia", *, field: str | None = None,
                       source: str | None = None) -> Path:
    """THE robot resolver: a bundled robot name (``silvia``) or a path to a robot YAML file.

    ``field``/``source`` name where the reference came from (a scenario's ``robot:``), so that
    a missing file is reported there.
    """
    p = Path(name_or_path)
    if p.is_file():
        return p
    if p.suffix in (".yaml", ".yml") or os.sep in str(name_or_path):
        raise ConfigError(f"robot file not found: {p}", source=source, field=field)
    candidate = bundled_robot_path(str(name_or_path))
    if candidate.is_file():
        return candidate
    known = sorted(x.stem for x in _ROBOTS_DIR.glob("*.yaml"))
    raise ConfigError(f"unknown robot {str(name_or_path)!r}; bundled robots: {known}, or give a path to a YAML file",
                      source=source, field=field)


def load_robot(name_or_path: str | os.PathLike[str] = "silvia") -> Robot:
    """Load a bundled robot by name (``silvia``) or a robot YAML file by path."""
    p = resolve_robot_path(name_or_path)
    data = load_yaml_file(p, expect_schema=ROBOT_SCHEMA)
    return robot_from_dict(data, source=str(p), sha256=file_sha256(p))


def _vec3(v: Validator, key: str, default: tuple[float, float, float] | None = None, *,
          bound: float = MAX_LENGTH_M) -> tuple[float, float, float]:
    x = v.vector(key, 3, default=default, minimum=-bound, maximum=bound)
    return (x[0], x[1], x[2])


def _toe_contact(tc: Validator, leg_names: list[str]) -> ToeContact:
    """``toe_contact``: the model, the least margin, and for ``model: bar`` the bar's parameters."""
    model = tc.string("model", choices=["point", "bar"])
    min_margin = tc.number("min_margin", nonnegative=True)
    if model == "point":
        if tc.has("bar"):
            raise tc.error("a 'bar' section needs model: bar (point toes have no bar); remove it or set model: bar",
                           "bar")
        return ToeContact(model, min_margin)
    if not tc.has("bar"):
        raise tc.error("model: bar needs a 'bar' section: {length: m, axis: [x, y, z] in the last joint's frame, "
                       "max_tilt: rad, legs: [...] (optional, default all legs)}", "bar")
    bv = tc.child("bar")
    bv.reject_unknown(BAR_KEYS)
    length = bv.number("length", positive=True, maximum=1.0)
    axis = bv.unit_vector("axis")
    max_tilt = bv.number("max_tilt", positive=True, maximum=MAX_BAR_TILT_RAD)
    legs = bv.child("legs").names(min_length=1) if bv.has("legs") else list(leg_names)
    unknown = [x for x in legs if x not in leg_names]
    if unknown:
        raise bv.child("legs").error(f"unknown leg(s) {unknown}; the robot's legs are {list(leg_names)}")
    return ToeContact(model, min_margin, BarToe(length, axis, max_tilt, tuple(x for x in leg_names if x in legs)))


def robot_from_dict(data: dict[str, Any], *, source: str | None = None, sha256: str | None = None,
                    field_prefix: str = "") -> Robot:
    """Validate a parsed robot description. Errors name the field (``legs.LF.joints[1].limits``);
    ``field_prefix`` places it inside another file (``robot.description`` of a plan)."""
    v = Validator(data, source=source, path=field_prefix)
    v.reject_unknown(ROBOT_KEYS)
    name = v.string("name")
    mass = v.number("mass", positive=True, maximum=MAX_MASS_KG)
    com = _vec3(v, "com")
    gravity = v.number("gravity", positive=True, maximum=MAX_GRAVITY)
    names = v.child("leg_names").names(min_length=1)
    lim = v.child("limits")
    lim.reject_unknown(LIMITS_KEYS)
    tau_max = lim.number("tau_max", positive=True, maximum=MAX_TORQUE_NM)
    max_jt = lim.number("max_jt_inf", positive=True, maximum=MAX_LENGTH_M)
    ns = v.child("nominal_stance")
    ns.reject_unknown(NOMINAL_STANCE_KEYS)
    nominal_height = ns.number("height", positive=True, maximum=MAX_LENGTH_M)
    nominal_toe = _vec3(ns, "toe_in_mount")
    tc = v.child("toe_contact")
    tc.reject_unknown(TOE_CONTACT_KEYS)
    toe_contact = _toe_contact(tc, names)

    motion = None
    if v.has("motion"):
        mv = v.child("motion")
        mv.reject_unknown(MOTION_KEYS)
        motion = MotionLimits(*(mv.number(f, positive=True) for f in (
            "swing_clearance_m", "joint_velocity_rad_s", "joint_acceleration_rad_s2", "min_leg_singular_value_m")))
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
        lv.reject_unknown(LEG_KEYS)
        mount = lv.child("mount")
        mount.reject_unknown(MOUNT_KEYS)
        joints_v = lv.child("joints")
        joints = []
        for k in range(len(joints_v.sequence(min_length=1))):
            jv = joints_v.child(k)
            jv.reject_unknown(JOINT_KEYS)
            jname = jv.name("name")
            if jname in joint_names:
                raise jv.error(f"joint name {jname!r} is used twice", "name")
            joint_names.add(jname)
            axis = jv.unit_vector("axis")
            limits = jv.vector("limits", 2, minimum=-MAX_ANGLE_RAD, maximum=MAX_ANGLE_RAD)
            if not limits[0] < limits[1]:
                raise jv.child("limits").error(f"expected [lower, upper] with lower < upper, got {list(limits)}")
            joints.append(Joint(jname, _vec3(jv, "xyz"), _vec3(jv, "rpy", (0.0, 0.0, 0.0), bound=MAX_ANGLE_RAD), axis,
                                (limits[0], limits[1])))
        legs.append(Leg(str(leg_name), _vec3(mount, "xyz"), _vec3(mount, "rpy", (0.0, 0.0, 0.0), bound=MAX_ANGLE_RAD),
                        tuple(joints), _vec3(lv, "toe")))
    return Robot(
        name=name, mass=mass, com=com, gravity=gravity, legs=tuple(legs), tau_max=tau_max,
        max_jt_inf=max_jt, nominal_height=nominal_height, nominal_toe_in_mount=nominal_toe, toe_contact=toe_contact,
        motion=motion,
        data=copy.deepcopy(data), source=source, sha256=sha256,
    )
