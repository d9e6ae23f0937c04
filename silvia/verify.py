"""Check a plan with exact physics and nothing from the solver that made it.

Every check uses only the plan file: the robot description and surfaces copied into it, exact
forward kinematics and Jacobians (:mod:`silvia.kinematics`) and the exact circular friction cone.
Violations are collected, never short-circuited: the report lists every one, with the round, the
leg, what is wrong and by how much.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from silvia.bartoe import angular_jacobian_world, bar_axis_world, bar_frame, bar_toe_of, check_bar_contact
from silvia.errors import KinematicsError
from silvia.kinematics import RobotKinematics, toe_world
from silvia.leg_reach import reach_violations
from silvia.margin import MarginResult, round_margin
from silvia.obstacles import leg_link_segments
from silvia.plan import Plan

__all__ = ["Tolerances", "Violation", "verify_plan", "violations_as_dicts"]


@dataclass(frozen=True)
class Tolerances:
    """Numerical tolerances of the checks (not physical constants).

    The equilibrium residuals allow what the planner calls "no load" (``force_threshold`` of the
    plan, times m·g) on every leg; positions are checked to 0.1 mm.
    """

    position_m: float = 1e-4
    friction_n: float = 1e-3
    torque_nm: float = 1e-3
    joint_rad: float = 1e-6
    swing_force_n: float = 1e-9
    step: float = 1e-6
    margin: float = 1e-3  # recorded and recomputed support margins agree to this (units of m·g)


@dataclass(frozen=True)
class Violation:
    round: int
    leg: str | None
    check: str
    detail: str
    amount: float  # by how much the limit is exceeded, in the check's unit

    def __str__(self) -> str:
        who = f" {self.leg}" if self.leg else ""
        return f"round {self.round}{who}: {self.check}: {self.detail}"


def verify_plan(plan: Plan, tol: Tolerances = Tolerances(), *, kin: RobotKinematics | None = None,
                margins: list[MarginResult] | None = None) -> list[Violation]:
    """Every violation of the plan's physics; an empty list means the plan holds.

    ``kin`` may pass kinematics already built for the plan's robot (it is rebuilt otherwise);
    ``margins`` the rounds' support margins just computed by :func:`silvia.margin.round_margin`
    in this process (the planner's selection does that once; they are recomputed otherwise).
    """
    robot = plan.robot
    kin = kin if kin is not None and kin.robot == robot else RobotKinematics(robot)
    prm = plan.parameters
    mg = robot.mass * robot.gravity
    eq_force_tol = prm.force_threshold * mg * len(robot.legs)
    eq_moment_tol = eq_force_tol * 1.0  # N·m: the same force at 1 m
    tau_lim = prm.tau_max / prm.s_tau
    out: list[Violation] = []

    def bad(j: int, leg: str | None, check: str, detail: str, amount: float) -> None:
        out.append(Violation(j, leg, check, detail, float(amount)))

    gravity = np.array([0.0, 0.0, -mg])
    own_radii = dict(prm.settings.get("reach_radius_per_leg") or {})  # a leg's own reach sphere (silvia.leg_reach)
    for r in plan.rounds:
        j = r.index
        # equilibrium about the centre of mass
        ftot = gravity + sum(lr.f for lr in r.legs.values())
        mtot = sum(np.cross(lr.p - r.com, lr.f) + lr.tau for lr in r.legs.values())  # tau: bar toes' contact torque
        if np.linalg.norm(ftot) > eq_force_tol:
            bad(j, None, "equilibrium", f"force residual {np.linalg.norm(ftot):.4g} N (tolerance {eq_force_tol:.3g} N)",
                np.linalg.norm(ftot) - eq_force_tol)
        if np.linalg.norm(mtot) > eq_moment_tol:
            bad(j, None, "equilibrium", f"moment residual {np.linalg.norm(mtot):.4g} N·m about the COM "
                f"(tolerance {eq_moment_tol:.3g} N·m)", np.linalg.norm(mtot) - eq_moment_tol)
        for leg, lr in r.legs.items():
            lk = kin[leg]
            # reach: the plan's joint angles reproduce the toe, within the joint limits
            if not np.all(np.isfinite(lr.q)):
                try:
                    q = kin.ik_world(leg, r.com, r.rpy, lr.p)
                except KinematicsError as e:
                    bad(j, leg, "reach", str(e), np.nan)
                    q = None
            else:
                q = lr.q
                toe = kin.fk_world(leg, r.com, r.rpy, q)
                err = float(np.linalg.norm(toe - lr.p))
                if err > tol.position_m:
                    bad(j, leg, "kinematics", f"FK(q) is {err * 1000:.3f} mm from the toe position p", err)
                lo = lk.lower - q
                hi = q - lk.upper
                for k, name in enumerate(robot.leg(leg).joint_names):
                    over = max(lo[k], hi[k])
                    if over > tol.joint_rad:
                        bad(j, leg, "joint limit", f"{name} = {np.degrees(q[k]):.2f} deg is {np.degrees(over):.3f} deg "
                            f"outside [{np.degrees(lk.lower[k]):.1f}, {np.degrees(lk.upper[k]):.1f}] deg", over)
            # no foot inside any (unbounded) surface
            for s in plan.surfaces:
                if s.bounds is None:
                    d = float(s.distance(lr.p))
                    if d < -tol.position_m:
                        bad(j, leg, "penetration", f"toe is {-d * 1000:.2f} mm inside {s.name}", -d)
            _check_obstacles(plan, kin, r, leg, q, tol, bad)
            for v in reach_violations(robot, own_radii, r.com, r.rpy, {leg: lr.p}, tol.position_m):
                bad(j, leg, "reach", v.describe(), v.distance - v.radius)
            if lr.state == "stance":
                s = plan.surface(lr.surface)  # type: ignore[arg-type]
                d = float(s.distance(lr.p))
                if abs(d) > tol.position_m:
                    bad(j, leg, "contact", f"stance toe is {d * 1000:.3f} mm off its surface {s.name}", abs(d))
                if not s.contains(lr.p, tol=tol.position_m):
                    bad(j, leg, "contact", f"stance toe lies outside the bounds of {s.name}", np.nan)
                fc = s.rotation.T @ lr.f  # contact frame (t1, t2, n)
                fn, ft = fc[2], float(np.hypot(fc[0], fc[1]))
                if fn < -tol.friction_n:
                    bad(j, leg, "friction", f"pulls on {s.name}: normal force {fn:.3f} N", -fn)
                limit = s.mu / prm.s_mu * max(fn, 0.0)
                if ft > limit + tol.friction_n:
                    bad(j, leg, "friction", f"tangential {ft:.3f} N exceeds (mu/S_mu)·f_n = {limit:.3f} N on {s.name}",
                        ft - limit)
                if q is not None:
                    tau = kin.jacobian_world(leg, r.rpy, q).T @ lr.f + angular_jacobian_world(kin, leg, r.rpy, q).T @ lr.tau
                    for k, name in enumerate(robot.leg(leg).joint_names):
                        if abs(tau[k]) > tau_lim + tol.torque_nm:
                            bad(j, leg, "torque", f"{name} needs {tau[k]:+.3f} N·m, limit tau_max/S_tau = {tau_lim:.3f} N·m",
                                abs(tau[k]) - tau_lim)
            else:
                if np.linalg.norm(lr.f) > tol.swing_force_n:
                    bad(j, leg, "swing force", f"swing foot carries {np.linalg.norm(lr.f):.4g} N", np.linalg.norm(lr.f))

    _contact_torques(plan, kin, tol, bad)

    # between rounds: no slip, step limits, switchability
    sl = prm.step_limits
    for prev, r in zip(plan.rounds, plan.rounds[1:]):
        j = r.index
        dc = np.abs(r.com - prev.com)
        dr = np.abs(r.rpy - prev.rpy)
        for k in range(3):
            if dc[k] > sl["body"][k] + tol.step:
                bad(j, None, "step limit", f"body moves {dc[k]:.4f} m in {'xyz'[k]} (limit {sl['body'][k]} m)", dc[k] - sl["body"][k])
            if dr[k] > sl["rotation"][k] + tol.step:
                bad(j, None, "step limit", f"body turns {dr[k]:.4f} rad in {'rpy'[k]} (limit {sl['rotation'][k]} rad)",
                    dr[k] - sl["rotation"][k])
        for leg, lr in r.legs.items():
            dp = float(np.linalg.norm(lr.p - prev.legs[leg].p))
            foot = float((sl.get("foot_per_leg") or {}).get(leg, sl["foot"]))
            if dp > foot + tol.step:
                bad(j, leg, "step limit", f"toe travels {dp:.4f} m (limit {foot} m)", dp - foot)
            if lr.state == "stance" and dp > tol.position_m:
                bad(j, leg, "slip", f"loaded toe moved {dp * 1000:.3f} mm since round {j - 1}", dp)
            if prm.switchability and j >= 2 and lr.state == "stance" and prev.legs[leg].state == "stance":
                bad(j, leg, "switchability", f"loaded in rounds {j - 1} and {j} with switchability on", np.nan)

    if prm.settings.get("land_between_moves"):
        _check_landing(plan, bad)

    # the support margin of every round, recomputed; at least the limit the plan was made with
    for r in plan.rounds:
        m = (margins[r.index] if margins is not None and len(margins) == len(plan.rounds)
             else round_margin(robot, plan.surfaces, r, prm.s_mu, prm.s_tau, kin, prm.margin_length))
        if r.margin is None:
            bad(r.index, None, "margin", f"support margin not recorded (recomputed: {m.margin:.3f})", np.nan)
        elif abs(r.margin - m.margin) > tol.margin:
            bad(r.index, None, "margin", f"recorded support margin {r.margin:.4f} but it is {m.margin:.4f}",
                abs(r.margin - m.margin))
        if m.margin < prm.min_margin - tol.margin:
            bad(r.index, None, "margin", f"support margin {m.margin:.3f} is below the plan's limit {prm.min_margin:g}"
                f" (weakest against {m.weakest})", prm.min_margin - m.margin)

    # the top-level sequence agrees with the rounds (the executor schedules lifts from it)
    if len(plan.lifted) != len(plan.rounds) - 1:
        bad(0, None, "sequence", f"'lifted' lists {len(plan.lifted)} rounds, the plan has {len(plan.rounds) - 1}",
            np.nan)
    moved_names = []
    for prev, r in zip(plan.rounds, plan.rounds[1:]):
        moved = [leg for leg in robot.leg_names
                 if np.linalg.norm(r.legs[leg].p - prev.legs[leg].p) > prm.move_threshold]
        moved_names.append(str(len(moved)) if moved else "")
        said = plan.lifted[r.index - 1] if r.index - 1 < len(plan.lifted) else []
        for leg in said:
            if leg not in r.legs:
                bad(r.index, leg, "sequence", f"'lifted' names unknown leg {leg!r}", np.nan)
            elif r.legs[leg].state == "stance":
                bad(r.index, leg, "sequence", f"'lifted' says lift {leg} in round {r.index}, but it is a stance "
                    "foot there (support: " + " ".join(k for k, v in r.legs.items() if v.state == "stance") + ")",
                    np.nan)
        if sorted(said) != sorted(moved):
            bad(r.index, None, "sequence", f"'lifted' says {sorted(said)} move in round {r.index}; the toes that move "
                f"more than {prm.move_threshold * 1000:.0f} mm are {sorted(moved)}", np.nan)
    name = "-".join(x for x in moved_names if x) or "0"
    if plan.sequence != name:
        bad(0, None, "sequence", f"'sequence' is {plan.sequence!r}, the rounds give {name!r}", np.nan)

    # round 0 is the scenario's initial stance; the last round reaches the goal
    init_data = plan.scenario_data.get("initial") or {}
    initial = init_data.get("feet") or {}
    first = plan.rounds[0]
    for key, got, unit in (("com", first.com, "m"), ("rpy", first.rpy, "rad")):
        want = init_data.get(key, [0.0, 0.0, 0.0] if key == "rpy" else None)
        if want is None:
            bad(0, None, "initial stance", f"the copied scenario has no initial {key}", np.nan)
            continue
        e = float(np.max(np.abs(got - np.asarray(want, dtype=float))))
        lim = tol.position_m if unit == "m" else tol.joint_rad * 100
        if e > lim:
            bad(0, None, "initial stance", f"round 0 body {key} is {e:.4g} {unit} from the scenario's initial {key}", e)
    for leg, foot in initial.items():
        if leg in first.legs and isinstance(foot, dict) and "p" in foot:
            e = float(np.linalg.norm(first.legs[leg].p - np.asarray(foot["p"], dtype=float)))
            if e > tol.position_m:
                bad(0, leg, "initial stance", f"round 0 toe is {e * 1000:.2f} mm from the scenario's initial stance", e)
    last = plan.rounds[-1]
    for leg, goal in plan.goal.items():
        e = float(np.linalg.norm(last.legs[leg].p - goal))
        if e > prm.goal_tolerance:
            bad(last.index, leg, "goal", f"toe ends {e * 1000:.1f} mm from its goal (tolerance {prm.goal_tolerance * 1000:.1f} mm)",
                e - prm.goal_tolerance)
    return out


def _check_landing(plan: Plan, bad: object) -> None:
    """``land_between_moves``: a leg that moves again has carried load (stood) since its last move."""
    thr = plan.parameters.move_threshold
    for leg in plan.robot.leg_names:
        last, loaded = None, True
        for prev, r in zip(plan.rounds, plan.rounds[1:]):
            if float(np.linalg.norm(r.legs[leg].p - prev.legs[leg].p)) > thr:
                if last is not None and not loaded:
                    bad(r.index, leg, "landing", f"moves in round {last} and again in round {r.index} without carrying "  # type: ignore[operator]
                        "load in between (land_between_moves is on: every move ends on a surface)", np.nan)
                last, loaded = r.index, False
            elif r.legs[leg].state == "stance":
                loaded = True


def _check_obstacles(plan: Plan, kin: RobotKinematics, r: object, leg: str, q: np.ndarray | None,
                     tol: Tolerances, bad: object) -> None:
    """The toe, and with joint angles the femur and tibia, stay out of every obstacle volume."""
    lr = r.legs[leg]  # type: ignore[attr-defined]
    j = r.index  # type: ignore[attr-defined]
    for o in plan.obstacles:
        d = float(o.depth(lr.p))
        if d > tol.position_m:
            bad(j, leg, "obstacle", f"{leg} toe is {d * 1000:.2f} mm inside obstacle {o.name!r}", d)  # type: ignore[operator]
            continue
        if q is None:
            continue
        world = toe_world(r.com, r.rpy, plan.robot.com, kin[leg].chain_points(q))  # type: ignore[attr-defined]
        for link, a, b in leg_link_segments(world, plan.robot.leg(leg).joint_names):
            d = o.segment_depth(a, b)
            if d > tol.position_m:
                bad(j, leg, "obstacle", f"{leg} {link} passes {d * 1000:.2f} mm deep through obstacle {o.name!r}", d)  # type: ignore[operator]
def _contact_torques(plan: Plan, kin: RobotKinematics, tol: Tolerances, bad) -> None:  # type: ignore[no-untyped-def]
    """Contact torques (silvia.bartoe): none on point toes or swing feet; a loaded bar toe lies flat
    (within max_tilt: centred on its surface, a tilted bar would have one end inside it) and (f, tau)
    is what its two ends can carry inside the exact friction cone."""
    prm = plan.parameters
    for r in plan.rounds:
        for leg, lr in r.legs.items():
            tau = np.asarray(lr.tau, dtype=float)
            size = float(np.linalg.norm(tau))
            bar = bar_toe_of(plan.robot, leg)
            if lr.state != "stance":
                if size > tol.torque_nm:
                    bad(r.index, leg, "contact torque", f"swing foot carries a contact torque of {size:.4g} N·m", size)
                continue
            if bar is None:
                if size > tol.torque_nm:
                    bad(r.index, leg, "contact torque", f"{leg} has a point toe (robot.description toe_contact) but the "
                        f"plan gives it a contact torque of {size:.4g} N·m", size)
                continue
            if not np.all(np.isfinite(lr.q)):
                bad(r.index, leg, "contact torque", "no joint angles: the bar's orientation is unknown", np.nan)
                continue
            s = plan.surface(lr.surface)  # type: ignore[arg-type]
            frame = bar_frame(bar_axis_world(kin, bar, leg, r.rpy, lr.q), s.normal)
            for c in check_bar_contact(lr.f, tau, frame, bar, s.rotation, s.mu / prm.s_mu,
                                       torque_tol=tol.torque_nm, force_tol=tol.friction_n):
                bad(r.index, leg, c.check, c.detail, c.amount)


def violations_as_dicts(violations: list[Violation]) -> list[dict[str, object]]:
    return [asdict(v) for v in violations]

