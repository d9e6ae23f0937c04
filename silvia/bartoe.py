"""Bar toes: the contact torque a straight bar toe can carry, and its exact check.

Model (docs/planner.md, "Bar toes"; the robot description's ``toe_contact: {model: bar, bar: ...}``,
:class:`silvia.robot.BarToe`). A bar of length L, rigid on the leg's last link along ``axis``,
centred on the toe point p. Lying flat on a surface (its axis within ``max_tilt`` of the surface
plane) it touches along a segment; by Coulomb's law at every point of that segment, the wrenches
it can carry about p are exactly those of two point contacts at its ends p ± (L/2)·a (a: the
axis projected onto the surface plane), each force inside its own friction cone: the wrench of a
force at an inner point is a convex combination of the same force at the two ends. With the end
forces f/2 ± D the contact torque (ON the toe, about p, world) is tau = L·a × D, so

- nothing about the bar's own axis (tau·a = 0: it rolls),
- across the bar |tau·b| <= (L/2)·f_n, b = n × a (the centre of pressure stays on the bar),
- about the normal the torsion that friction at the two ends can give, shared with the force's
  own friction (the end forces, not f and tau separately, are in the cones).

An unloaded bar (f_n = 0) has both end forces zero, so its torque is zero: the contact torque
inherits the force's complementarity and needs no product of its own.

The joints hold tau_joint = J_p(q)^T f + J_w(q)^T tau (J_w: the joint axes in world, the angular
part of the leg's 6-D Jacobian).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import scipy.optimize as so

from silvia.kinematics import RobotKinematics, rpy_to_matrix
from silvia.robot import BarToe, Robot

__all__ = ["BarCheck", "BarFrame", "angular_jacobian_world", "bar_axis_world", "bar_frame", "bar_toe_of",
           "check_bar_contact", "end_forces"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class BarFrame:
    """A bar on a surface: its axis projected on the surface plane, and how far it tilts out of it."""

    axis: np.ndarray  # (3,) unit, world, in the surface plane (a)
    across: np.ndarray  # (3,) unit, world, n × a (b)
    normal: np.ndarray  # (3,) the surface normal (n)
    tilt: float  # rad, angle between the bar and the surface plane


@dataclass(frozen=True)
class BarCheck:
    """One broken limit of a bar contact (empty list: it holds)."""

    check: str
    detail: str
    amount: float


def bar_axis_world(kin: RobotKinematics, bar: BarToe, leg: str, rpy: np.ndarray, q: np.ndarray) -> np.ndarray:
    """The bar's axis in world for a body orientation and joint angles."""
    rot_tip, _ = kin[leg].tip_frame(np.asarray(q, dtype=float))
    return rpy_to_matrix(np.asarray(rpy, dtype=float)) @ rot_tip @ np.asarray(bar.axis, dtype=float)


def angular_jacobian_world(kin: RobotKinematics, leg: str, rpy: np.ndarray, q: np.ndarray) -> np.ndarray:
    """d omega_world / d q (3, n) of the leg's last link, body pose fixed."""
    return rpy_to_matrix(np.asarray(rpy, dtype=float)) @ kin[leg].tip_frame(np.asarray(q, dtype=float))[1]


def bar_frame(axis_world: np.ndarray, normal: np.ndarray) -> BarFrame:
    """Project the bar's axis on the surface plane (normal n)."""
    n = np.asarray(normal, dtype=float)
    a = np.asarray(axis_world, dtype=float)
    along_n = float(np.dot(a, n))
    ap = a - along_n * n
    norm = float(np.linalg.norm(ap))
    if norm < 1e-9:  # the bar stands on its end: no line contact
        t = np.cross(n, [1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.cross(n, [0.0, 1.0, 0.0])
        ap, norm = t / np.linalg.norm(t), 1.0
    ap = ap / norm
    return BarFrame(ap, np.cross(n, ap), n, float(np.arcsin(min(1.0, abs(along_n)))))


def _cone_violation(x: np.ndarray, rot: np.ndarray, mu: float) -> float:
    c = rot.T @ x
    return max(float(np.hypot(c[0], c[1]) - mu * c[2]), float(-c[2]))


def end_forces(f: np.ndarray, tau: np.ndarray, frame: BarFrame, length: float, rotation: np.ndarray,
               mu: float) -> tuple[np.ndarray, np.ndarray, float]:
    """The end forces (f1, f2) that carry (f, tau) with the least friction violation, and that violation [N].

    tau's component along the bar is ignored here (check it separately): the split fixes D's part
    across the axis, D = (tau/L) × a; its part along the axis is free and is chosen by a convex
    1-D search (the largest cone violation of the two ends is convex in it)."""
    d_perp = np.cross(np.asarray(tau, dtype=float) / length, frame.axis)
    half = 0.5 * np.asarray(f, dtype=float)

    def worst(s: float) -> float:
        d = d_perp + s * frame.axis
        return max(_cone_violation(half + d, rotation, mu), _cone_violation(half - d, rotation, mu))

    span = float(np.linalg.norm(f) + np.linalg.norm(d_perp) + 1.0)
    res = so.minimize_scalar(worst, bounds=(-span, span), method="bounded", options={"xatol": 1e-10})
    s = float(res.x) if worst(float(res.x)) <= worst(0.0) else 0.0
    d = d_perp + s * frame.axis
    return half + d, half - d, worst(s)


def check_bar_contact(f: np.ndarray, tau: np.ndarray, frame: BarFrame, bar: BarToe, rotation: np.ndarray, mu: float,
                      *, torque_tol: float, force_tol: float) -> list[BarCheck]:
    """Every limit of the bar model (module docstring) that the contact (f, tau) breaks."""
    out = []
    if frame.tilt > bar.max_tilt + 1e-9:
        out.append(BarCheck("bar tilt", f"the bar is {np.degrees(frame.tilt):.2f} deg out of the surface plane "
                            f"(max_tilt {np.degrees(bar.max_tilt):.2f} deg): it stands on one end", frame.tilt - bar.max_tilt))
    tau = np.asarray(tau, dtype=float)
    roll = float(np.dot(tau, frame.axis))
    if abs(roll) > torque_tol:
        out.append(BarCheck("contact torque", f"{roll:+.3f} N·m about the bar's own axis, which it cannot resist (it rolls)",
                            abs(roll) - torque_tol))
    fn = float(np.dot(f, frame.normal))
    tip, tip_lim = float(np.dot(tau, frame.across)), 0.5 * bar.length * max(fn, 0.0)
    if abs(tip) > tip_lim + torque_tol:
        out.append(BarCheck("contact torque", f"{tip:+.3f} N·m across the bar exceeds (L/2)·f_n = {tip_lim:.3f} N·m "
                            f"(L = {bar.length:g} m, f_n = {fn:.2f} N): the centre of pressure leaves the bar",
                            abs(tip) - tip_lim))
    else:
        _, _, viol = end_forces(f, tau - roll * frame.axis, frame, bar.length, rotation, mu)
        if viol > force_tol:
            out.append(BarCheck("contact torque", f"no split of the force and torsion {np.dot(tau, frame.normal):+.3f} N·m "
                                f"between the bar's two ends stays inside the friction cone (mu/S_mu = {mu:.3f}); "
                                f"the best one is {viol:.3f} N outside", viol))
    return out


def bar_toe_of(robot: Robot, leg: str) -> BarToe | None:
    """The leg's bar, or None for a point toe."""
    bar = robot.toe_contact.bar
    return bar if bar is not None and leg in bar.legs else None
