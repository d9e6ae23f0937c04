"""Indirect force control by the Virtual Joint Method (paper, Section II-F; docs/execution.md).

Each position-controlled joint is a linear spring of stiffness k around its goal. For a loaded
leg at its planned posture theta with planned contact force f (world, ON the toe) the servo
springs balance the contact when

    k (theta_goal - theta) + J(theta)^T f = 0   =>   theta_goal = theta - k^-1 J^T f

with J = d toe_world / d theta. That is exact for linear springs (nothing is linearised: J is
taken at the planned posture), so the planned posture with the planned forces is an equilibrium
of the compliant robot; the body sits at its planned pose (delta_com = 0).

In the paper's Cartesian terms: the leg's stiffness K = (J k^-1 J^T)^-1, the commanded toe
(the rigid robot at the goal angles, body at its planned pose) lies delta_wall = -K^-1 f from the
contact point, i.e. into the surface, and f = -K (delta_wall + delta_com) with delta_com the toe's
displacement caused by a body displacement (zero here). :func:`vjm_report` gives delta_wall per
leg and round, exact (FK of the goals) and linearised, and the body sag the offsets compensate.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from silvia.bartoe import bar_toe_of
from silvia.kinematics import RobotKinematics, rpy_to_matrix
from silvia.plan import Plan
from silvia.robot import Robot

from .stiffness import JointStiffness

__all__ = ["LegVjm", "RoundVjm", "VjmReport", "body_stiffness", "vjm_goals", "vjm_offsets", "vjm_report"]

log = logging.getLogger(__name__)


def _joint_slices(robot: Robot) -> dict[str, slice]:
    out, i = {}, 0
    for leg in robot.legs:
        out[leg.name] = slice(i, i + len(leg.joints))
        i += len(leg.joints)
    return out


def vjm_offsets(kin: RobotKinematics, rpy: np.ndarray, q: np.ndarray, forces: Mapping[str, np.ndarray],
                k: np.ndarray, torques: Mapping[str, np.ndarray] | None = None) -> np.ndarray:
    """Goal minus posture [rad] (n,) that makes ``q`` an equilibrium with ``forces`` (world, on the toes).

    ``q`` and ``k`` in the robot's joint order; a leg missing from ``forces`` (or with zero force)
    gets no offset. ``torques``: the contact torques of bar toes (world, on the toe, about it): the
    springs then also hold J_w^T tau, theta_goal = theta - k^-1 (J^T f + J_w^T tau), so the bar,
    passive, meets its planned torque at the planned posture.
    """
    rot = rpy_to_matrix(np.asarray(rpy, dtype=float))
    out = np.zeros_like(np.asarray(q, dtype=float))
    for leg, sl in _joint_slices(kin.robot).items():
        f = forces.get(leg)
        if f is None or not np.any(f):
            continue
        jw = rot @ kin[leg].jacobian(q[sl])
        held = jw.T @ np.asarray(f, dtype=float)
        t = None if torques is None else torques.get(leg)
        if t is not None and np.any(t):
            held = held + (rot @ kin[leg].tip_frame(q[sl])[1]).T @ np.asarray(t, dtype=float)
        out[sl] = -held / k[sl]
    return out


def vjm_goals(plan: Plan, round_index: int, stiffness: JointStiffness,
              kin: RobotKinematics | None = None) -> np.ndarray:
    """Joint goals [rad] (n,) of a plan round: the planned angles plus the VJM offsets."""
    kin = kin or RobotKinematics(plan.robot)
    r = plan.rounds[round_index]
    q = np.concatenate([r.legs[leg].q for leg in plan.robot.leg_names])
    forces = {leg: lr.f for leg, lr in r.legs.items() if lr.state == "stance"}
    torques = {leg: lr.tau for leg, lr in r.legs.items() if lr.state == "stance" and bar_toe_of(plan.robot, leg)}
    return q + vjm_offsets(kin, r.rpy, q, forces, stiffness.k, torques)


@dataclass(frozen=True)
class LegVjm:
    """One loaded leg in one round."""

    leg: str
    force_n: np.ndarray  # (3,) planned force on the toe, world
    delta_wall_m: np.ndarray  # (3,) commanded toe minus contact point (FK of the goals), world
    delta_wall_linear_m: np.ndarray  # (3,) -J k^-1 J^T f, the paper's linear delta_wall
    penetration_m: float  # component of delta_wall into the surface (along -n)
    cartesian_stiffness: np.ndarray | None  # (3, 3) N/m, (J k^-1 J^T)^-1; None when J is singular
    sigma_min_m: float  # smallest singular value of J
    joint_torque_nm: np.ndarray  # (3,) J^T f (+ J_w^T tau_c on a bar toe): what the springs must hold

    @property
    def delta_wall_mm(self) -> float:
        return float(np.linalg.norm(self.delta_wall_m) * 1000.0)


@dataclass(frozen=True)
class RoundVjm:
    round: int
    legs: dict[str, LegVjm]
    body_stiffness_min_eig: float  # smallest eigenvalue of the 6x6 body stiffness (see body_stiffness)
    sag_without_offsets_m: np.ndarray | None  # (6,) body twist (m, rad) if the planned angles were sent as goals


@dataclass(frozen=True)
class VjmReport:
    stiffness_source: str
    rounds: list[RoundVjm]

    def delta_wall_mm(self) -> list[dict[str, float]]:
        """Per round, per loaded leg: |delta_wall| in mm (for the run summary)."""
        return [{leg: lv.delta_wall_mm for leg, lv in r.legs.items()} for r in self.rounds]

    def table(self) -> str:
        rows = ["round  leg  |f| N   delta_wall mm  into surface mm  sigma_min mm"]
        for r in self.rounds:
            for leg, lv in r.legs.items():
                rows.append(f"{r.round:5d}  {leg:3s} {np.linalg.norm(lv.force_n):6.1f}  {lv.delta_wall_mm:13.2f}  "
                            f"{lv.penetration_m * 1000:15.2f}  {lv.sigma_min_m * 1000:12.1f}")
        return "\n".join(rows)


def _skew(r: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])


def body_stiffness(points: Mapping[str, np.ndarray], stiff: Mapping[str, np.ndarray], com: np.ndarray) -> np.ndarray:
    """6x6 stiffness of the body on its loaded legs: wrench about the COM per body twist (d, w).

    A body twist moves each toe relative to the body by -(d + w x r_i), r_i = p_i - com; the leg
    answers f_i = -K_i (d + w x r_i). Singular when the legs do not hold the body in every
    direction (two point contacts: rotation about their line).
    """
    h = np.zeros((6, 6))
    for leg, p in points.items():
        kk = stiff[leg]
        s = _skew(np.asarray(p) - com)
        g = np.hstack([np.eye(3), -s])  # toe displacement per twist: d + w x r = d - [r]x w
        h += g.T @ kk @ g  # G^T = [I; [r]x]: force and moment about the COM
    return h


def vjm_report(plan: Plan, stiffness: JointStiffness, kin: RobotKinematics | None = None) -> VjmReport:
    """delta_wall per loaded leg per round, and the body sag the offsets compensate."""
    robot = plan.robot
    kin = kin or RobotKinematics(robot)
    sl = _joint_slices(robot)
    rounds = []
    for r in plan.rounds:
        rot = rpy_to_matrix(r.rpy)
        q = np.concatenate([r.legs[leg].q for leg in robot.leg_names])
        forces = {leg: lr.f for leg, lr in r.legs.items() if lr.state == "stance"}
        torques = {leg: lr.tau for leg, lr in r.legs.items() if lr.state == "stance" and bar_toe_of(robot, leg)}
        goal = q + vjm_offsets(kin, r.rpy, q, forces, stiffness.k, torques)
        legs, stiff, points = {}, {}, {}
        for leg, f in forces.items():
            qs = q[sl[leg]]
            jw = rot @ kin[leg].jacobian(qs)
            c = jw @ np.diag(1.0 / stiffness.k[sl[leg]]) @ jw.T
            sv = np.linalg.svd(jw, compute_uv=False)
            kc = np.linalg.inv(c) if sv[-1] > 1e-9 else None
            dw = kin.fk_world(leg, r.com, r.rpy, goal[sl[leg]]) - kin.fk_world(leg, r.com, r.rpy, qs)
            n = plan.surface(r.legs[leg].surface).normal
            held = jw.T @ f
            if leg in torques:  # a bar toe's contact torque: the springs hold J_w^T tau_c too
                held = held + (rot @ kin[leg].tip_frame(qs)[1]).T @ np.asarray(torques[leg], dtype=float)
            legs[leg] = LegVjm(leg, np.array(f, dtype=float), dw, -c @ f, float(-np.dot(n, dw)), kc, float(sv[-1]), held)
            if kc is not None:
                stiff[leg], points[leg] = kc, r.legs[leg].p
        min_eig, sag = 0.0, None
        if stiff:
            h = body_stiffness(points, stiff, r.com)
            hs = 0.5 * (h + h.T)
            min_eig = float(np.linalg.eigvalsh(hs)[0])
            if min_eig > 1e-9 * float(np.linalg.eigvalsh(hs)[-1]):
                sag = np.linalg.solve(h, np.array([0.0, 0.0, -robot.weight, 0.0, 0.0, 0.0]))
        rounds.append(RoundVjm(r.index, legs, min_eig, sag))
    return VjmReport(stiffness.source, rounds)
