"""Support margin of a stance: how large a disturbance the loaded feet can still balance.

Definition (docs/planner.md, "Support margin"). The contact positions, the body pose and the
joint angles of a round are fixed. Each loaded foot may carry any force f_i inside its friction
cone (mu/S_mu, as an inscribed polyhedral pyramid with ``FACETS`` sides, vertices on the cone)
with joint torques |J_i(q)^T f_i| <= tau_max/S_tau. The margin is the largest t such that, for
*every* disturbance wrench (F, M) applied at the centre of mass with

    (|F_x| + |F_y| + |F_z|) / (m g) + (|M_x| + |M_y| + |M_z|) / (m g L) <= t,

some such forces balance gravity plus the disturbance. The disturbance set is the 6-D
cross-polytope (an L1 ball) of radius t in units of m·g and m·g·L; because the set of wrenches
the feet can balance is convex, it is enough to check its 12 vertices (a force of t·m·g along
each world axis, and a moment of t·m·g·L about each world axis). So one LP with 12 copies of the
forces answers it exactly (scipy ``linprog``, HiGHS, a few ms). In words: the robot resists a
push of t·m·g along any axis (at least t·m·g/sqrt(3) in any direction), or a twist of t·m·g·L
about any axis, or any mix of the two whose weighted sum is below t.

Two point supports, or three on one line, cannot resist a moment about their line: the wrench
set is flat there and the margin is exactly zero, however well they balance gravity.

Bar toes (:mod:`silvia.bartoe`, ``toe_contact: {model: bar}``): a loaded bar lying flat is its
two ends, each with its own cone (the exact wrench set of a rigid line contact), so it resists a
moment across the bar up to (length/2)·f_n and two bars can resist a tip about their line.

``L`` (:func:`characteristic_length`) is the largest distance of a leg mount (hip) from the
centre of mass: a push of force F anywhere on the body frame makes at most F·L of moment about
the COM, so a unit of force margin and a unit of moment margin are "the same push, at the
centre or at the rim of the body". It comes from the robot's geometry, not from a constant.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.optimize as so
import scipy.sparse as sp

from silvia.bartoe import angular_jacobian_world, bar_axis_world, bar_frame, bar_toe_of

__all__ = ["FACETS", "Contact", "MarginResult", "characteristic_length", "round_margin", "support_margin"]

log = logging.getLogger(__name__)

FACETS = 8  # sides of the inscribed friction pyramid (the planner's cone uses the same)
_T_CAP = 10.0  # margins above this (10 m·g) are reported as this: beyond any meaning here
DIRECTION_NAMES = ("+Fx", "-Fx", "+Fy", "-Fy", "+Fz", "-Fz", "+Mx", "-Mx", "+My", "-My", "+Mz", "-Mz")


@dataclass(frozen=True)
class Contact:
    """A loaded point foot: position, contact frame, friction and (optionally) its leg's torque limit."""

    p: np.ndarray  # (3,) toe, world, m
    rotation: np.ndarray  # (3, 3) columns t1, t2, n (n out of the surface), world
    mu: float  # effective friction coefficient, mu / S_mu
    jacobian: np.ndarray | None = None  # (3, n) d toe_world / d q; None: no torque limit
    tau_limit: float = np.inf  # N·m per joint, tau_max / S_tau
    # a bar toe (silvia.bartoe): half the bar, (L/2)·a in the surface plane, world; None: a point.
    # The bar is two point contacts at p ± bar_half, each in its own cone (its exact wrench set).
    bar_half: np.ndarray | None = None
    angular_jacobian: np.ndarray | None = None  # (3, n) d omega_world / d q of the bar's link


@dataclass(frozen=True)
class MarginResult:
    margin: float  # the largest t above (0 when gravity alone cannot be balanced)
    balanced: bool  # gravity alone can be balanced
    weakest: str | None  # the disturbance direction that limits t ("+Mx", ...), None if none

    def __float__(self) -> float:
        return self.margin


def characteristic_length(mount_xyz: Sequence[Sequence[float]], com_body: Sequence[float]) -> float:
    """L [m]: the largest distance of a leg mount from the body's centre of mass."""
    d = np.asarray(mount_xyz, dtype=float) - np.asarray(com_body, dtype=float)[None]
    return float(np.max(np.linalg.norm(d, axis=1)))


def _contact_blocks(contacts: Sequence[Contact], com: np.ndarray, weight: float,
                    length: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Equality (6, nf) and inequality (rows, nf) blocks of one copy, in forces scaled by m·g.

    A point contact has 3 columns (its force); a bar contact 6 (the forces at its two ends)."""
    ends = [[(np.asarray(c.p, dtype=float), None)] if c.bar_half is None else
            [(np.asarray(c.p, dtype=float) + c.bar_half, 1.0), (np.asarray(c.p, dtype=float) - c.bar_half, -1.0)]
            for c in contacts]
    nf = 3 * sum(len(e) for e in ends)
    A = np.zeros((6, nf))
    ub_rows, ub_rhs = [], []
    half = np.pi / FACETS
    col = 0
    for c, pts in zip(contacts, ends):
        t1, t2, nn = c.rotation[:, 0], c.rotation[:, 1], c.rotation[:, 2]
        leg_cols = []
        for pt, sign in pts:
            cols = slice(col, col + 3)
            leg_cols.append((cols, sign))
            col += 3
            A[0:3, cols] = np.eye(3)
            r = (pt - com) / length
            A[3:6, cols] = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])  # r x f
            for k in range(FACETS):
                th = (2 * k + 1) * half
                row = np.zeros(nf)
                row[cols] = np.cos(th) * t1 + np.sin(th) * t2 - c.mu * np.cos(half) * nn
                ub_rows.append(row)
                ub_rhs.append(0.0)
        if c.jacobian is not None and np.isfinite(c.tau_limit):
            jt = np.asarray(c.jacobian, dtype=float).T * weight  # tau per unit of f/(m g)
            blocks = []
            for cols, sign in leg_cols:
                b = jt
                if sign is not None and c.angular_jacobian is not None:
                    # the end at p + sign·h: J_p^T f + J_w^T (sign·h x f)
                    hx = _skew(sign * np.asarray(c.bar_half, dtype=float))
                    b = jt + (np.asarray(c.angular_jacobian, dtype=float).T @ hx) * weight
                blocks.append((cols, b))
            for s in (1.0, -1.0):
                for k in range(jt.shape[0]):
                    row = np.zeros(nf)
                    for cols, b in blocks:
                        row[cols] = s * b[k]
                    ub_rows.append(row)
                    ub_rhs.append(c.tau_limit)
    return A, np.array(ub_rows).reshape(-1, nf), np.array(ub_rhs)


def _skew(r: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])


def support_margin(contacts: Sequence[Contact], com: Sequence[float], mass: float, gravity: float,
                   length: float) -> MarginResult:
    """The support margin (module docstring) of loaded ``contacts`` around a COM at ``com``."""
    if length <= 0:
        raise ValueError(f"characteristic length must be > 0, got {length}")
    if len(contacts) == 0:
        return MarginResult(0.0, False, None)
    c0 = np.asarray(com, dtype=float)
    weight = mass * gravity
    A, G, h = _contact_blocks(contacts, c0, weight, length)
    nf = A.shape[1]
    K = len(DIRECTION_NAMES)
    # variables: [f^(1) ... f^(K), t]; copy k: A f^(k) + t d_k = -w_gravity, w_gravity = (0,0,-1,0,0,0)
    D = np.zeros((6, K))
    for k in range(K):
        D[k // 2, k] = 1.0 if k % 2 == 0 else -1.0
    A_eq = sp.hstack([sp.block_diag([A] * K, format="csr"), sp.csr_matrix(D.T.reshape(-1, 1))], format="csr")
    b_eq = np.tile(np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0]), K)
    A_ub = sp.hstack([sp.block_diag([G] * K, format="csr"), sp.csr_matrix((G.shape[0] * K, 1))], format="csr")
    b_ub = np.tile(h, K)
    cost = np.zeros(K * nf + 1)
    cost[-1] = -1.0
    bounds = [(None, None)] * (K * nf) + [(0.0, _T_CAP)]
    res = so.linprog(cost, A_ub=A_ub if A_ub.shape[0] else None, b_ub=b_ub if A_ub.shape[0] else None,
                     A_eq=A_eq, b_eq=b_eq, bounds=bounds, method="highs")
    if res.status == 2:  # infeasible even at t = 0: gravity alone is not balanced
        return MarginResult(0.0, False, None)
    if res.status != 0:
        # HiGHS gave up (iteration limit, numerical trouble): the margin is unknown, so the round
        # counts as fragile (0) rather than crashing the planner or the verifier
        log.warning("support margin LP did not solve (%s); the round is taken as margin 0", res.message)
        return MarginResult(0.0, True, "unknown (LP did not solve)")
    t = float(res.x[-1])
    weakest = None
    if t < _T_CAP * (1 - 1e-9):
        duals = np.abs(np.asarray(res.eqlin.marginals)).reshape(K, 6).sum(axis=1)
        weakest = DIRECTION_NAMES[int(np.argmax(duals))]
    return MarginResult(t if t > 0 else 0.0, True, weakest)


def round_margin(robot, surfaces, rnd, s_mu: float, s_tau: float, kin=None,  # type: ignore[no-untyped-def]
                 length: float | None = None) -> MarginResult:
    """Margin of one plan round (:class:`silvia.plan.Round`): its stance legs are the loaded feet."""
    from silvia.kinematics import RobotKinematics

    kin = kin if kin is not None else RobotKinematics(robot)
    length = length if length is not None else characteristic_length([leg.mount_xyz for leg in robot.legs], robot.com)
    by_name = {s.name: s for s in surfaces}
    if not (np.all(np.isfinite(rnd.com)) and np.all(np.isfinite(rnd.rpy))):
        return MarginResult(0.0, False, None)  # a malformed round: nothing can be said, so nothing is granted
    contacts = []
    for leg, lr in rnd.legs.items():
        if lr.state != "stance":
            continue
        s = by_name[lr.surface]
        if not (np.all(np.isfinite(lr.q)) and np.all(np.isfinite(lr.p))):
            return MarginResult(0.0, False, None)  # no joint angles (or toe): its torques cannot be bounded
        jac = kin.jacobian_world(leg, rnd.rpy, lr.q)
        contacts.append(_bar_or_point(robot, kin, leg, rnd, s, Contact(np.asarray(lr.p, dtype=float), s.rotation,
                                                                       s.mu / s_mu, jac, robot.tau_max / s_tau)))
    return support_margin(contacts, rnd.com, robot.mass, robot.gravity, length)


def _bar_or_point(robot, kin, leg: str, rnd, surface, point: Contact) -> Contact:  # type: ignore[no-untyped-def]
    """A bar toe lying flat on its surface is its two ends (silvia.bartoe); a point toe, or a bar
    tilted beyond max_tilt (it stands on one end), stays a point at the toe: conservative."""
    bar = bar_toe_of(robot, leg)
    if bar is None:
        return point
    q = rnd.legs[leg].q
    frame = bar_frame(bar_axis_world(kin, bar, leg, rnd.rpy, q), surface.normal)
    if frame.tilt > bar.max_tilt + 1e-9:
        return point
    return dataclasses.replace(point, bar_half=0.5 * bar.length * frame.axis,
                               angular_jacobian=angular_jacobian_world(kin, leg, rnd.rpy, q))
