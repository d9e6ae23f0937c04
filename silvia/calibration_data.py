"""The ``silvia-calibration/1`` file: what was measured on one physical robot, and which file is in use.

Calibrated values live here, not in the robot description, so calibrating never changes the
description's sha256 that plans record. One file holds, per joint (the two servos of a pair):

* ``stiffness``: the virtual-spring stiffness k [N·m/rad] of the position-controlled pair (BOTH
  servos together, the k of VJM), with its fit quality (R², RMS residual [N·m], hysteresis [N·m]);
  absent when not measured (the executor then uses its nominal k, see :func:`resolve_stiffness`);
* ``zero_offsets_rad``: the servo map's per-servo zero offsets (q = d·(raw − 2048)·2π/4096 − offset);
* ``homing_offsets_counts``: what each servo's Homing Offset(20) held when the offsets were measured
  (the offsets above are relative to that reading);
* ``torque_constants_nm_per_a``: per servo, output torque per ampere [N·m/A].

Storage (a *calibration store*, one folder per robot)::

    calibrations/
      silvia-20261214T201500Z.yaml     every calibration ever written, never overwritten
      silvia-20261214T203012Z.yaml
      in_use.yaml                      schema silvia-calibration-in-use/1: which file is in use

:meth:`CalibrationStore.add` writes a new timestamped file (atomically, with a suffix if the name
exists) and then, atomically too, points ``in_use.yaml`` at it; the previous file stays.
:meth:`CalibrationStore.use` switches back to any earlier file. :func:`load_calibration` accepts a
file or a store folder (then the file in use).

Refused, with the file and field named: another robot (``robot.name``), another version of the
description (``robot.sha256``), servo ids that differ from the description's servo map
(``joints.<joint>.servos``), a corrupted file (malformed YAML, missing or unknown fields), NaN or
infinite numbers, zero or negative stiffness or torque constants. A calibration older than
``max_age_days`` loads with a warning (kept in :attr:`Calibration.warnings` and logged).
"""

from __future__ import annotations

import datetime as _dt
import logging
import math
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from silvia.errors import ConfigError
from silvia.yamlio import Validator, atomic_write_text, check_schema, dump_yaml, load_yaml_file

__all__ = [
    "CALIBRATION_SCHEMA",
    "DEFAULT_MAX_AGE_DAYS",
    "IN_USE_FILE",
    "IN_USE_SCHEMA",
    "Calibration",
    "CalibrationStore",
    "JointCalibration",
    "StiffnessFit",
    "TorqueConstantFit",
    "calibration_to_dict",
    "load_calibration",
    "nominal_calibration",
    "parse_calibration",
    "resolve_stiffness",
    "write_calibration",
]

logger = logging.getLogger(__name__)

CALIBRATION_SCHEMA = "silvia-calibration/1"
IN_USE_SCHEMA = "silvia-calibration-in-use/1"
IN_USE_FILE = "in_use.yaml"
#: A calibration older than this many days loads with a warning (override with ``max_age_days``).
DEFAULT_MAX_AGE_DAYS = 90.0
ROUTINES = ("stiffness", "pairs", "torque-constant")
_TOP_KEYS = ("schema", "robot", "date", "operator_note", "routines", "based_on", "joints")
_JOINT_KEYS = ("servos", "zero_offsets_rad", "homing_offsets_counts", "torque_constants_nm_per_a",
               "torque_constant_fit", "stiffness")
_STIFF_KEYS = ("k_nm_per_rad", "r2", "residual_nm", "hysteresis_nm", "points", "range_rad")
_KT_KEYS = ("r2", "residual_nm", "points")
_MAX_HOMING = 1_044_479


@dataclass(frozen=True)
class StiffnessFit:
    """k of one joint (both servos) from a least-squares fit of torque against deflection."""

    k_nm_per_rad: float      # N·m/rad, > 0
    r2: float                # coefficient of determination of the linear fit, <= 1
    residual_nm: float       # RMS residual of the fit [N·m]
    hysteresis_nm: float     # largest torque difference between the two sweep directions at one command [N·m]
    points: int              # settled samples in the fit
    range_rad: float         # half-width of the commanded sweep [rad]


@dataclass(frozen=True)
class TorqueConstantFit:
    """Quality of the per-servo torque-constant fit of one joint."""

    r2: float
    residual_nm: float
    points: int


@dataclass(frozen=True)
class JointCalibration:
    """Calibrated values of one joint; index 0/1 = the servo order of the servo map."""

    name: str
    servo_ids: tuple[int, int]
    zero_offsets_rad: tuple[float, float] = (0.0, 0.0)
    homing_offsets_counts: tuple[int, int] = (0, 0)
    torque_constants_nm_per_a: tuple[float, float] = (1.615, 1.615)
    torque_constant_fit: TorqueConstantFit | None = None   # None: nominal, not measured
    stiffness: StiffnessFit | None = None                   # None: not measured (nominal fallback)


@dataclass(frozen=True)
class Calibration:
    """One calibration of one robot (every joint of its servo map)."""

    robot_name: str
    robot_sha256: str
    date: _dt.datetime                      # when it was measured (UTC)
    joints: Mapping[str, JointCalibration]  # in the robot's joint order
    operator_note: str = ""
    routines: tuple[str, ...] = ()          # what this session measured ("stiffness", "pairs", ...)
    based_on: str | None = None             # the file whose other values were carried over
    source: str | None = None               # the file it was read from
    warnings: tuple[str, ...] = field(default=(), compare=False)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(self.joints)

    def joint(self, name: str) -> JointCalibration:
        try:
            return self.joints[name]
        except KeyError:
            raise KeyError(f"joint {name!r} is not in the calibration; joints: {list(self.joints)}") from None

    def stiffness_nm_per_rad(self, name: str) -> float | None:
        """Calibrated k of a joint [N·m/rad, both servos], or None when it was never measured."""
        s = self.joint(name).stiffness
        return None if s is None else s.k_nm_per_rad

    def zero_offsets(self) -> dict[str, tuple[float, float]]:
        return {n: j.zero_offsets_rad for n, j in self.joints.items()}

    def torque_constants(self) -> dict[str, tuple[float, float]]:
        return {n: j.torque_constants_nm_per_a for n, j in self.joints.items()}

    def age_days(self, now: _dt.datetime | None = None) -> float:
        now = now or _dt.datetime.now(_dt.timezone.utc)
        return (now - self.date).total_seconds() / 86400.0

    def with_joints(self, updates: Mapping[str, JointCalibration], *, routine: str, note: str = "",
                    date: _dt.datetime | None = None) -> "Calibration":
        """A new calibration: this one with ``updates`` replacing some joints (a new session)."""
        unknown = [n for n in updates if n not in self.joints]
        if unknown:
            raise KeyError(f"joints {unknown} are not in the calibration; joints: {list(self.joints)}")
        joints = {n: updates.get(n, j) for n, j in self.joints.items()}
        based = Path(self.source).name if self.source else None
        return replace(self, joints=joints, date=date or _now(), operator_note=note, routines=(routine,),
                       based_on=based, source=None, warnings=())


def _now() -> _dt.datetime:
    return _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0)


def nominal_calibration(robot: Any, *, note: str = "nominal values, nothing measured") -> Calibration:
    """A calibration with nothing measured, for a :class:`silvia.robot.Robot` with a servo map.

    Zero offsets 0, Homing Offsets 0, the description's torque constant for every servo, no
    stiffness. Routines start from it when no calibration is in use yet.
    """
    servos = _servo_section(robot)
    kt = float(servos.get("torque_constant_nm_per_a", 1.615))
    joints: dict[str, JointCalibration] = {}
    for name in _robot_joint_names(robot):
        ids = servos["joints"][name]["servos"]
        joints[name] = JointCalibration(name, (int(ids[0]), int(ids[1])), torque_constants_nm_per_a=(kt, kt))
    return Calibration(robot_name=robot.name, robot_sha256=robot.sha256 or "", date=_now(), joints=joints,
                       operator_note=note)


# -- reading --------------------------------------------------------------------------------------
def _parse_date(v: Validator) -> _dt.datetime:
    raw = v.raw("date")
    if isinstance(raw, _dt.datetime):
        d = raw
    elif isinstance(raw, str):
        try:
            d = _dt.datetime.fromisoformat(raw.replace("Z", "+00:00"))
        except ValueError:
            raise v.child("date").error(f"expected an ISO 8601 date and time such as 2026-12-14T20:15:00Z, got {raw!r}") from None
    else:
        raise v.child("date").error(f"expected an ISO 8601 date and time, got {raw!r}")
    if d.tzinfo is None:
        d = d.replace(tzinfo=_dt.timezone.utc)
    return d


def _pair(v: Validator, key: str, **kw: Any) -> tuple[float, float]:
    x = v.vector(key, 2, **kw)
    return (x[0], x[1])


def _parse_joint(name: str, v: Validator) -> JointCalibration:
    v.reject_unknown(_JOINT_KEYS)
    sv = v.child("servos")
    sv.sequence(length=2)
    ids = []
    for k in range(2):
        ids.append(sv.child(k).as_servo_id())
    offsets = _pair(v, "zero_offsets_rad")
    for k, off in enumerate(offsets):
        if abs(off) >= math.pi:
            raise v.child("zero_offsets_rad").child(k).error(f"zero offset must be within ±π rad, got {off:g}")
    homing = (0, 0)
    if v.has("homing_offsets_counts"):
        hv = v.child("homing_offsets_counts")
        hv.sequence(length=2)
        hs = []
        for k in range(2):
            c = hv.child(k)
            if isinstance(c.data, bool) or not isinstance(c.data, int) or abs(c.data) > _MAX_HOMING:
                raise c.error(f"expected an integer Homing Offset within ±{_MAX_HOMING} counts, got {c.data!r}")
            hs.append(int(c.data))
        homing = (hs[0], hs[1])
    kt = _pair(v, "torque_constants_nm_per_a", positive=True)
    kt_fit = None
    if v.has("torque_constant_fit"):
        f = v.child("torque_constant_fit")
        f.reject_unknown(_KT_KEYS)
        kt_fit = TorqueConstantFit(r2=f.number("r2", maximum=1.0), residual_nm=f.number("residual_nm", nonnegative=True),
                                   points=f.integer("points", minimum=2))
    stiff = None
    if v.has("stiffness"):
        s = v.child("stiffness")
        s.reject_unknown(_STIFF_KEYS)
        stiff = StiffnessFit(
            k_nm_per_rad=s.number("k_nm_per_rad", positive=True),
            r2=s.number("r2", maximum=1.0),
            residual_nm=s.number("residual_nm", nonnegative=True),
            hysteresis_nm=s.number("hysteresis_nm", nonnegative=True),
            points=s.integer("points", minimum=2),
            range_rad=s.number("range_rad", positive=True),
        )
    return JointCalibration(name=name, servo_ids=(ids[0], ids[1]), zero_offsets_rad=offsets,
                            homing_offsets_counts=homing, torque_constants_nm_per_a=kt,
                            torque_constant_fit=kt_fit, stiffness=stiff)


def parse_calibration(data: Mapping[str, Any], *, source: str | None = None, robot: Any = None,
                      max_age_days: float | None = DEFAULT_MAX_AGE_DAYS,
                      now: _dt.datetime | None = None) -> Calibration:
    """Validate a parsed ``silvia-calibration/1`` mapping.

    With ``robot`` (a :class:`silvia.robot.Robot`), the calibration must be for that robot: same
    name, same description sha256, the same joints and servo ids as its servo map.
    """
    check_schema(data, CALIBRATION_SCHEMA, source=source)
    v = Validator(data, source=source)
    v.reject_unknown(_TOP_KEYS)
    rv = v.child("robot")
    rv.reject_unknown(("name", "sha256"))
    name = rv.string("name")
    sha = rv.string("sha256")
    if not re.fullmatch(r"[0-9a-f]{64}", sha):
        raise rv.child("sha256").error(f"expected 64 lowercase hex digits (a sha256), got {sha!r}")
    date = _parse_date(v)
    note = v.raw("operator_note", "")
    if not isinstance(note, str):
        raise v.child("operator_note").error(f"expected text, got {note!r}")
    routines: tuple[str, ...] = ()
    if v.has("routines"):
        rs = v.child("routines")
        routines = tuple(rs.child(i).data for i in range(len(rs.sequence())))
        for i, r in enumerate(routines):
            if r not in ROUTINES:
                raise rs.child(i).error(f"unknown routine {r!r}; known: {list(ROUTINES)}")
    based_on = v.raw("based_on", None)
    if based_on is not None and not isinstance(based_on, str):
        raise v.child("based_on").error(f"expected a file name, got {based_on!r}")
    jv = v.child("joints")
    joints = {n: _parse_joint(n, j) for n, j in jv.items()}
    if not joints:
        raise jv.error("no joints listed")
    seen: dict[int, str] = {}
    for j in joints.values():
        for sid in j.servo_ids:
            if sid in seen:
                raise jv.child(j.name).child("servos").error(f"servo id {sid} is also listed for {seen[sid]}")
            seen[sid] = j.name
    if robot is not None:
        joints = _check_robot(robot, name, sha, joints, rv, jv)
    cal = Calibration(robot_name=name, robot_sha256=sha, date=date, joints=joints, operator_note=note,
                      routines=routines, based_on=based_on, source=source)
    warnings = []
    if max_age_days is not None:
        age = cal.age_days(now)
        if age > max_age_days:
            warnings.append(f"{source or 'calibration'}: measured {age:.0f} days ago ({date:%Y-%m-%d}), older "
                            f"than {max_age_days:g} days; recalibrate (`silvia calibrate ...`) if the robot "
                            "was repaired or behaves differently")
        elif age < -1.0 / 24:
            warnings.append(f"{source or 'calibration'}: date {date.isoformat()} is in the future; check the clock")
    for w in warnings:
        logger.warning("%s", w)
    return replace(cal, warnings=tuple(warnings))


def _servo_section(robot: Any) -> Mapping[str, Any]:
    data = getattr(robot, "data", None) or {}
    servos = data.get("servos")
    if not isinstance(servos, Mapping) or not isinstance(servos.get("joints"), Mapping):
        raise ConfigError("the robot description has no servo map ('servos.joints')",
                          source=getattr(robot, "source", None), field="servos")
    return servos


def _robot_joint_names(robot: Any) -> list[str]:
    return [j.name for leg in robot.legs for j in leg.joints]


def _check_robot(robot: Any, name: str, sha: str, joints: dict[str, JointCalibration],
                 rv: Validator, jv: Validator) -> dict[str, JointCalibration]:
    if name != robot.name:
        raise rv.child("name").error(f"this calibration is for robot {name!r}, not {robot.name!r}; use that "
                                     "robot's calibration or calibrate this one")
    names = _robot_joint_names(robot)
    missing = [n for n in names if n not in joints]
    extra = [n for n in joints if n not in names]
    if missing or extra:
        parts = ([f"missing {missing}"] if missing else []) + ([f"not joints of the robot {extra}"] if extra else [])
        raise jv.error(f"joints must match the robot's joints: {'; '.join(parts)}")
    servos = _servo_section(robot)["joints"]
    for n in names:
        want = tuple(int(x) for x in servos[n]["servos"])
        if joints[n].servo_ids != want:
            raise jv.child(n).child("servos").error(
                f"servo ids {list(joints[n].servo_ids)} differ from the servo map's {list(want)}; the servos were "
                "renumbered since this calibration: recalibrate")
    if robot.sha256 and sha != robot.sha256:
        raise rv.child("sha256").error(
            f"this calibration was made with another version of the robot description ({sha[:12]}..., the "
            f"description {robot.source or ''} is {robot.sha256[:12]}...); recalibrate, since geometry or servo "
            "map may have changed")
    return {n: joints[n] for n in names}


def _read_in_use(folder: Path) -> Path:
    ptr = folder / IN_USE_FILE
    if not ptr.exists():
        raise ConfigError(f"{folder} is a calibration folder without {IN_USE_FILE}: no calibration is in use; "
                          "run `silvia calibrate ...` or choose one with CalibrationStore.use()", source=str(folder))
    data = load_yaml_file(ptr, expect_schema=IN_USE_SCHEMA)
    v = Validator(data, source=str(ptr))
    v.reject_unknown(("schema", "robot", "in_use", "since"))
    fname = v.string("in_use")
    if Path(fname).name != fname:
        raise v.child("in_use").error(f"expected a file name inside {folder}, got {fname!r}")
    path = folder / fname
    if not path.is_file():
        raise v.child("in_use").error(f"the calibration in use, {path}, does not exist")
    return path


def load_calibration(path: str | os.PathLike[str], *, robot: Any = None,
                     max_age_days: float | None = DEFAULT_MAX_AGE_DAYS,
                     now: _dt.datetime | None = None) -> Calibration:
    """Read a calibration file, or the calibration in use of a store folder (see the module docstring)."""
    p = Path(path)
    if p.is_dir():
        p = _read_in_use(p)
    data = load_yaml_file(p)
    return parse_calibration(data, source=str(p), robot=robot, max_age_days=max_age_days, now=now)


def resolve_stiffness(calibration: Calibration | None, joint_names: Sequence[str],
                      nominal: Mapping[str, float] | float) -> tuple[dict[str, float], tuple[str, ...]]:
    """(k per joint [N·m/rad, both servos], the joints that fell back to ``nominal``).

    The calibration's k where the joint was measured; ``nominal`` (one value or per joint, e.g.
    the executor's k from the P gain) where it was not or when there is no calibration. The
    fallback is logged once per call, naming the joints.
    """
    out: dict[str, float] = {}
    fallback: list[str] = []
    for n in joint_names:
        k = None if calibration is None else calibration.stiffness_nm_per_rad(n)
        if k is None:
            k = float(nominal) if isinstance(nominal, (int, float)) else float(nominal[n])
            fallback.append(n)
        out[n] = k
    if fallback:
        logger.info("stiffness: nominal k for %s (%s)", fallback if len(fallback) < len(joint_names) else "all joints",
                    "no calibration" if calibration is None else "not calibrated")
    return out, tuple(fallback)


# -- writing --------------------------------------------------------------------------------------
def calibration_to_dict(cal: Calibration) -> dict[str, Any]:
    joints: dict[str, Any] = {}
    for n, j in cal.joints.items():
        d: dict[str, Any] = {"servos": list(j.servo_ids),
                             "zero_offsets_rad": [round(float(x), 7) for x in j.zero_offsets_rad],
                             "homing_offsets_counts": [int(x) for x in j.homing_offsets_counts],
                             "torque_constants_nm_per_a": [round(float(x), 5) for x in j.torque_constants_nm_per_a]}
        if j.torque_constant_fit is not None:
            f = j.torque_constant_fit
            d["torque_constant_fit"] = {"r2": round(f.r2, 6), "residual_nm": round(f.residual_nm, 5), "points": f.points}
        if j.stiffness is not None:
            s = j.stiffness
            d["stiffness"] = {"k_nm_per_rad": round(s.k_nm_per_rad, 4), "r2": round(s.r2, 6),
                              "residual_nm": round(s.residual_nm, 5), "hysteresis_nm": round(s.hysteresis_nm, 5),
                              "points": s.points, "range_rad": round(s.range_rad, 5)}
        joints[n] = d
    return {"schema": CALIBRATION_SCHEMA, "robot": {"name": cal.robot_name, "sha256": cal.robot_sha256},
            "date": cal.date.astimezone(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "operator_note": cal.operator_note, "routines": list(cal.routines), "based_on": cal.based_on,
            "joints": joints}


def _check_writable(cal: Calibration) -> None:
    """Refuse to write what :func:`parse_calibration` would refuse to read."""
    parse_calibration(calibration_to_dict(cal), source="(calibration being written)", max_age_days=None)


def write_calibration(cal: Calibration, path: str | os.PathLike[str]) -> Path:
    """Write ``cal`` to a NEW file (atomically); an existing file is never overwritten."""
    p = Path(path)
    if p.exists():
        raise ConfigError(f"{p} exists; a calibration never overwrites another: choose a new file name "
                          "(or use a calibration folder, which keeps every calibration)", source=str(p))
    _check_writable(cal)
    atomic_write_text(p, "# SiLVIA calibration (docs/calibration.md). Written by `silvia calibrate`.\n"
                      + dump_yaml(calibration_to_dict(cal)))
    logger.info("calibration written to %s", p)
    return p


class CalibrationStore:
    """A folder of timestamped calibrations of one robot plus the ``in_use.yaml`` pointer."""

    def __init__(self, folder: str | os.PathLike[str]):
        self.folder = Path(folder)

    def files(self) -> list[Path]:
        """Every calibration file of the folder, oldest first (by name: the names are timestamps)."""
        if not self.folder.is_dir():
            return []
        return sorted(p for p in self.folder.glob("*.yaml") if p.name != IN_USE_FILE)

    def in_use_path(self) -> Path | None:
        if not (self.folder / IN_USE_FILE).exists():
            return None
        return _read_in_use(self.folder)

    def load_in_use(self, *, robot: Any = None, max_age_days: float | None = DEFAULT_MAX_AGE_DAYS,
                    now: _dt.datetime | None = None) -> Calibration | None:
        """The calibration in use, or None when the folder has none yet."""
        p = self.in_use_path()
        return None if p is None else load_calibration(p, robot=robot, max_age_days=max_age_days, now=now)

    def add(self, cal: Calibration, *, use: bool = True) -> Path:
        """Write ``cal`` as a new file ``<robot>-<UTC date>.yaml`` and (``use``) make it the one in use."""
        self.folder.mkdir(parents=True, exist_ok=True)
        stem = f"{cal.robot_name}-{cal.date.astimezone(_dt.timezone.utc):%Y%m%dT%H%M%SZ}"
        path = self.folder / f"{stem}.yaml"
        n = 2
        while path.exists():
            path = self.folder / f"{stem}-{n}.yaml"
            n += 1
        write_calibration(cal, path)
        if use:
            self.use(path.name, robot_name=cal.robot_name)
        return path

    def use(self, file_name: str, *, robot_name: str | None = None) -> Path:
        """Point ``in_use.yaml`` at one of the folder's calibrations (atomically)."""
        path = self.folder / file_name
        if Path(file_name).name != file_name or not path.is_file():
            raise ConfigError(f"no calibration {file_name!r} in {self.folder}; files: {[p.name for p in self.files()]}",
                              source=str(self.folder))
        if robot_name is None:
            robot_name = load_calibration(path, max_age_days=None).robot_name
        text = dump_yaml({"schema": IN_USE_SCHEMA, "robot": robot_name, "in_use": file_name,
                          "since": _now().strftime("%Y-%m-%dT%H:%M:%SZ")})
        atomic_write_text(self.folder / IN_USE_FILE, "# which calibration of this folder is in use\n" + text)
        logger.info("calibration in use: %s", path)
        return path
