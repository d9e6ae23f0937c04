"""Before anything moves: the checks a plan must pass before a single byte goes to the bus.

:func:`check_plan_for_execution` collects every reason (never the first only) and raises
:class:`PlanRejected`, a :class:`~silvia.errors.ConfigError` (exit code 2), listing them. It is
the same for a plan read from a file and for a freshly solved one.

A plan embeds the robot description it was made for (``robot.description``). The robot in use is
compared with it by a fingerprint of the canonical data (numbers as floats, keys sorted), not by
the file's sha256, so a copied description and a reformatted or commented file compare equal,
while any changed number (a link length, a limit, a servo id, a zero offset) does not.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
from collections.abc import Mapping
from dataclasses import asdict
from typing import Any

import numpy as np

from drivers.servo_map import ServoMap, parse_servo_map
from silvia.bartoe import bar_axis_world, bar_frame, bar_toe_of, check_bar_contact
from silvia.errors import ConfigError
from silvia.kinematics import RobotKinematics
from silvia.plan import Plan
from silvia.robot import Robot
from silvia.verify import verify_plan

from .config import load_executor_config

__all__ = [
    "PlanRejected",
    "canonical_sha256",
    "check_plan_for_execution",
    "robot_fingerprint",
    "servo_map_fingerprint",
]

log = logging.getLogger(__name__)


class PlanRejected(ConfigError):
    """A plan that must not be executed. ``reasons`` lists every problem found (exit code 2)."""

    exit_code = 2

    def __init__(self, reasons: list[str], *, source: str | None = None):
        self.reasons = list(reasons)
        lines = "\n".join(f"  - {r}" for r in self.reasons)
        super().__init__(f"plan rejected, nothing was sent to the servos ({len(self.reasons)} "
                         f"reason{'s' if len(self.reasons) != 1 else ''}):\n{lines}", source=source)


def _canonical(x: Any) -> Any:
    if isinstance(x, bool) or x is None or isinstance(x, str):
        return x
    if isinstance(x, (int, float, np.integer, np.floating)):
        return float(x)
    if isinstance(x, Mapping):
        return {str(k): _canonical(v) for k, v in x.items()}
    if isinstance(x, (list, tuple, np.ndarray)):
        return [_canonical(v) for v in x]
    return str(x)


def canonical_sha256(data: Any) -> str:
    """sha256 of ``data`` as sorted-key JSON with every number a float (YAML formatting ignored)."""
    text = json.dumps(_canonical(data), sort_keys=True, separators=(",", ":"), allow_nan=True)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def robot_fingerprint(robot: Robot) -> str:
    """Fingerprint of a robot description without its ``servos:`` section (see :func:`servo_map_fingerprint`)."""
    return canonical_sha256({k: v for k, v in robot.data.items() if k != "servos"})


def servo_map_fingerprint(servo_map: ServoMap) -> str:
    """Fingerprint of a parsed servo map: ids, directions, bus settings, gains, nominal constants.

    Its source path and the calibrated values (zero offsets, per-servo torque constants, which a
    calibration file applies, silvia.calibration_data) are left out: calibrating does not change
    what a plan was made for. The calibration in use is recorded separately by its sha256.
    """
    d = asdict(servo_map)
    d.pop("source", None)
    for j in d["joints"]:
        j.pop("zero_offsets_rad", None)
        j.pop("torque_constants_nm_per_a", None)
    return canonical_sha256(d)


def _nan_reasons(plan: Plan) -> list[str]:
    out = []
    for r in plan.rounds:
        for name, arr in (("com", r.com), ("rpy", r.rpy)):
            if not np.all(np.isfinite(arr)):
                out.append(f"round {r.index}: {name} is not finite ({np.asarray(arr).tolist()})")
        for leg, lr in r.legs.items():
            for name in ("p", "f", "q"):
                arr = np.asarray(getattr(lr, name), dtype=float)
                if not np.all(np.isfinite(arr)):
                    out.append(f"round {r.index} {leg}: {name} is not finite ({arr.tolist()})")
    return out


def _limit_reasons(plan: Plan, robot: Robot) -> list[str]:
    out = []
    for r in plan.rounds:
        for leg in robot.legs:
            lr = r.legs.get(leg.name)
            if lr is None:
                out.append(f"round {r.index}: no entry for leg {leg.name}")
                continue
            q = np.asarray(lr.q, dtype=float)
            if q.shape != (len(leg.joints),):
                out.append(f"round {r.index} {leg.name}: {q.size} joint angles, the robot's leg has {len(leg.joints)}")
                continue
            for k, j in enumerate(leg.joints):
                lo, hi = j.limits
                if np.isfinite(q[k]) and not (lo <= q[k] <= hi):
                    out.append(f"round {r.index} {leg.name}: {j.name} = {math.degrees(q[k]):.2f} deg is outside "
                               f"the robot's limits [{math.degrees(lo):.1f}, {math.degrees(hi):.1f}] deg")
    return out


def _toe_text(robot: Robot) -> str:
    legs = robot.toe_contact.bar_legs()
    if not legs:
        return "point toes on every leg"
    rest = [x for x in robot.leg_names if x not in legs]
    return f"bar toes on {' '.join(legs)}" + (f" and point toes on {' '.join(rest)}" if rest else "")


def _toe_reasons(plan: Plan, robot: Robot, tol_nm: float) -> list[str]:
    """Toe models must agree (a bar-toe plan relies on moments point toes cannot give, and a plan for
    point toes was not checked for a bar's flatness); contact torques only where a bar gives them."""
    out = []
    mine, theirs = robot.toe_contact, plan.robot.toe_contact
    if (mine.model, mine.bar) != (theirs.model, theirs.bar):
        out.append(f"made for other toes: the plan's robot has {_toe_text(plan.robot)} (toe_contact model "
                   f"{theirs.model}), the robot in use has {_toe_text(robot)} (model {mine.model}); plan again for this robot, "
                   f"or use the robot it was made for (silvia run --robot {plan.robot.name})")
    return out + _contact_torque_reasons(plan, robot, tol_nm)


def _contact_torque_reasons(plan: Plan, robot: Robot, tol_nm: float) -> list[str]:
    """A planned contact torque runs only where a bar gives it passively (the executor commands joint
    angles; the VJM offsets add J_w^T tau_c, and the bar's two end contacts resist the rest). Refused:
    a torque above ``tol_nm`` on a point toe or a swing foot, about a bar's own axis, or beyond what the
    bar can give ((L/2)·f_n across it, friction at its ends about the normal)."""
    out = []
    kin = RobotKinematics(robot)
    prm = plan.parameters
    for r in plan.rounds:
        for leg, lr in r.legs.items():
            tau = np.asarray(lr.tau, dtype=float)
            size = float(np.linalg.norm(tau))
            bar = bar_toe_of(robot, leg) if leg in robot.leg_names else None
            if bar is None or lr.state != "stance":
                if size > tol_nm:
                    what = "a swing foot" if lr.state != "stance" else "a point toe"
                    out.append(f"round {r.index} {leg}: the plan needs a contact torque of {size:.2f} N·m on {what}, "
                               f"which cannot give one (contact_torque.tolerance_nm {tol_nm:g} N·m): only a bar toe "
                               "resists a moment, passively")
                continue
            if lr.surface is None or not np.all(np.isfinite(lr.q)) or not np.all(np.isfinite(tau)):
                continue  # reported by the NaN check and silvia verify
            srf = plan.surface(lr.surface)
            frame = bar_frame(bar_axis_world(kin, bar, leg, r.rpy, lr.q), srf.normal)
            for c in check_bar_contact(lr.f, tau, frame, bar, srf.rotation, srf.mu / prm.s_mu,
                                       torque_tol=tol_nm, force_tol=tol_nm / bar.length):
                out.append(f"round {r.index} {leg}: the plan needs a contact torque of {size:.2f} N·m that its bar "
                           f"cannot give passively: {c.detail} (contact_torque.tolerance_nm {tol_nm:g} N·m)")
    return out


def _between_rounds_reasons(plan: Plan, robot: Robot, *, skip: bool, obstacle_clearance_m: float | None,
                            idle_standoff_m: float | None = None, place_force_n: float | None = None) -> list[str]:
    """The postures the trajectory commands between the rounds (:mod:`.transfer`), checked with the
    robot in use; skipped when the plan is already refused for another robot or has NaNs."""
    if skip:
        return []
    from .path import TrajectoryOptions
    from .transfer import transfer_reasons

    if obstacle_clearance_m is None:
        obstacle_clearance_m = load_executor_config().swing.obstacle_clearance_m
    if idle_standoff_m is None:
        idle_standoff_m = load_executor_config().swing.idle_standoff_m
    if place_force_n is None:
        place_force_n = load_executor_config().swing.place_force_n
    opt = TrajectoryOptions(obstacle_clearance_m=obstacle_clearance_m, idle_standoff_m=idle_standoff_m,
                            place_force_n=place_force_n)
    try:
        return transfer_reasons(plan, robot, opt)
    except Exception as e:  # a malformed in-memory plan must still be refused, not crash the gate
        return [f"the postures between the rounds could not be checked: {type(e).__name__}: {e}"]


def check_plan_for_execution(plan: Plan, robot: Robot, servo_map: ServoMap, *,
                             contact_torque_tol_nm: float | None = None,
                             obstacle_clearance_m: float | None = None,
                             idle_standoff_m: float | None = None, place_force_n: float | None = None) -> None:
    """Raise :class:`PlanRejected` listing every reason this plan must not run on ``robot``.

    Checks: the plan was made for this robot description and this servo map (fingerprints of
    the canonical data); the servo map's joints are the robot's joints in order; the plan's torque
    limit is not above the robot's; no NaN or infinity anywhere; every joint angle within the
    robot's limits; contact torques only where a bar toe gives them passively, within
    ``contact_torque_tol_nm`` (None: the bundled executor config's ``contact_torque.tolerance_nm``);
    ``silvia verify`` (exact physics, :func:`silvia.verify.verify_plan`) finds no violation; and
    the postures the trajectory commands between the rounds, which no round contains (a leg that
    is about to swing still on its old toe at the new body pose, :mod:`.transfer`), are within reach,
    joint limits, torque limit and outside the obstacles (swing lifts raised for
    ``obstacle_clearance_m``; None: the bundled executor config's ``swing.obstacle_clearance_m``),
    idle toes' hover postures included (``idle_standoff_m``; None: its ``swing.idle_standoff_m``), and
    the press of the toes put down (``place_force_n``; None: its ``swing.place_force_n``): a force
    distribution within the friction and torque limits must exist for it, and the spread after the
    last round (its idle toes' touch included).
    """
    if contact_torque_tol_nm is None:
        contact_torque_tol_nm = load_executor_config().contact_torque.tolerance_nm
    reasons: list[str] = []
    where = plan.source or "the plan"
    mine, theirs = robot_fingerprint(robot), robot_fingerprint(plan.robot)
    if mine != theirs:
        reasons.append(
            f"made for another robot description: the plan's robot (from {plan.robot_source.get('source')}, "
            f"file sha256 {str(plan.robot_source.get('sha256'))[:12]}…, data {theirs[:12]}…) differs from the robot "
            f"in use ({robot.source}, data {mine[:12]}…); plan again for this robot")
    reasons += _toe_reasons(plan, robot, contact_torque_tol_nm)
    plan_servos = plan.robot.data.get("servos")
    if plan_servos is None:
        reasons.append("the plan's robot description has no servos: section, so its servo map cannot be compared")
    else:
        try:
            theirs_map = parse_servo_map(plan_servos, source=f"{where} (robot.description)")
            if servo_map_fingerprint(theirs_map) != servo_map_fingerprint(servo_map):
                reasons.append(
                    f"made for another servo map: the plan's servos: section (data {servo_map_fingerprint(theirs_map)[:12]}…) "
                    f"differs from the servo map in use ({servo_map.source}, data {servo_map_fingerprint(servo_map)[:12]}…); "
                    "plan again with this robot description")
        except ConfigError as e:
            reasons.append(f"the plan's servo map is invalid: {e}")
    joint_order = tuple(j.name for leg in robot.legs for j in leg.joints)
    if tuple(servo_map.joint_names) != joint_order:
        reasons.append(f"the servo map's joints {list(servo_map.joint_names)} are not the robot's joints in leg order "
                       f"{list(joint_order)}")
    if plan.parameters.tau_max > robot.tau_max:
        reasons.append(f"the plan allows {plan.parameters.tau_max:g} N·m per joint (parameters.tau_max), more than the "
                       f"robot description's limits.tau_max {robot.tau_max:g} N·m")
    nan = _nan_reasons(plan)
    reasons += nan
    reasons += _limit_reasons(plan, robot)
    reasons += _between_rounds_reasons(plan, robot, skip=bool(nan) or mine != theirs,
                                       obstacle_clearance_m=obstacle_clearance_m, idle_standoff_m=idle_standoff_m,
                                       place_force_n=place_force_n)
    try:
        with np.errstate(invalid="ignore", over="ignore"):  # NaNs are reported above
            reasons += [f"silvia verify: {v}" for v in verify_plan(plan)]
    except Exception as e:  # a malformed in-memory plan must still be refused, not crash the gate
        reasons.append(f"silvia verify could not check the plan: {type(e).__name__}: {e}")
    if reasons:
        log.warning("plan %s rejected: %d reasons", where, len(reasons))
        raise PlanRejected(reasons, source=plan.source)
