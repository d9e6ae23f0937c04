"""The paper's offline constant max‖J(θ)ᵀ‖∞ over the joint limits (``silvia calibrate jacobian``).

‖Jᵀ‖∞ is the largest absolute row sum of Jᵀ, i.e. the largest L1 norm of a Jacobian column: the
toe velocity per unit speed of one joint, |ẋ| + |ẏ| + |ż|. The search is a dense grid over each
leg's joint box, then a bounded local refinement (scipy, Powell) from the best few grid points.
Expressed in the body frame (the mount frame gives the same value for legs mounted at multiples of
90° of yaw, since a quarter turn about z only swaps |ẋ| and |ẏ|).

Why the shipped robot gives 0.831 m and not the stored 0.9635 m: for a joint at distance ρ from
the toe, the column is a velocity of size ρ perpendicular to the joint axis, and its L1 norm is at
most √3·ρ (velocity along a (±1, ±1, ±1) diagonal). The hip pitch of a yaw-pitch-pitch leg can
point that velocity along a diagonal (hip yaw 45°, the stretched leg pitched so the velocity
has equal vertical and horizontal parts), so the maximum is √3·(femur + tibia) = √3 × 0.48 m =
0.831 m. The paper's 0.9635 m, read the same way, means 0.9635/√3 = 0.556 m from the hip-pitch
axis to the toe: the paper's (unpublished) leg is about 8 cm longer than the chosen geometry, or
its constant was computed another way. :func:`explain` prints this for any robot.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from silvia.kinematics import LegKinematics, RobotKinematics
from silvia.robot import Robot

__all__ = ["JtSearch", "LegJt", "brute_force_max_jt", "explain", "jt_inf", "leg_max_jt", "search_max_jt"]

logger = logging.getLogger(__name__)
_STARTS = 5


def jt_inf(jac: np.ndarray) -> np.ndarray:
    """‖Jᵀ‖∞ for a batch of Jacobians (..., 3, n) -> (...)."""
    return np.abs(jac).sum(axis=-2).max(axis=-1)


@dataclass(frozen=True)
class LegJt:
    leg: str
    value_m: float               # max ‖Jᵀ‖∞ of this leg [m]
    q_rad: tuple[float, ...]     # where
    joint: str                   # the joint whose column is the largest there
    grid_value_m: float          # the best grid point, before refinement


@dataclass(frozen=True)
class JtSearch:
    legs: tuple[LegJt, ...]
    grid: int

    @property
    def best(self) -> LegJt:
        return max(self.legs, key=lambda x: x.value_m)

    @property
    def value_m(self) -> float:
        return self.best.value_m


def _grid(lk: LegKinematics, grid: int) -> np.ndarray:
    axes = [np.linspace(lo, hi, grid) for lo, hi in zip(lk.lower, lk.upper)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, lk.n)


def brute_force_max_jt(lk: LegKinematics, grid: int) -> tuple[float, np.ndarray]:
    """The dense grid alone (no refinement): (max, q). For tests and for the grid stage."""
    qs = _grid(lk, grid)
    vals = jt_inf(lk.jacobian(qs))
    i = int(np.argmax(vals))
    return float(vals[i]), qs[i]


def leg_max_jt(lk: LegKinematics, grid: int = 41, progress=None) -> LegJt:
    """Dense grid, then Powell within the joint box from the best few distinct grid points."""
    qs = _grid(lk, grid)
    vals = jt_inf(lk.jacobian(qs))
    order = np.argsort(vals)[::-1]
    starts: list[np.ndarray] = []
    span = lk.upper - lk.lower
    for i in order:
        if all(np.max(np.abs(qs[i] - s) / span) > 0.1 for s in starts):
            starts.append(qs[i])
        if len(starts) >= _STARTS:
            break
    best_q, best_v = qs[order[0]], float(vals[order[0]])
    bounds = list(zip(lk.lower, lk.upper))
    for k, q0 in enumerate(starts):
        if progress:
            progress(f"[jacobian] {lk.leg.name}: local refinement {k + 1}/{len(starts)}")
        res = minimize(lambda q: -float(jt_inf(lk.jacobian(q))), q0, method="Powell", bounds=bounds,
                       options={"xtol": 1e-9, "ftol": 1e-12})
        q = np.clip(res.x, lk.lower, lk.upper)
        v = float(jt_inf(lk.jacobian(q)))
        if v > best_v:
            best_q, best_v = q, v
    cols = np.abs(lk.jacobian(best_q)).sum(axis=0)
    return LegJt(lk.leg.name, best_v, tuple(float(x) for x in best_q), lk.leg.joints[int(np.argmax(cols))].name,
                 float(vals[order[0]]))


def search_max_jt(robot: Robot, grid: int = 41, legs: Sequence[str] | None = None, progress=None) -> JtSearch:
    """max ‖Jᵀ‖∞ of every leg of ``robot`` (or of ``legs``) over its joint limits."""
    kin = RobotKinematics(robot)
    names = list(legs) if legs is not None else list(robot.leg_names)
    out = []
    for i, n in enumerate(names):
        if progress:
            progress(f"[jacobian] leg {n} ({i + 1}/{len(names)}): grid of {grid}^{kin[n].n} postures")
        out.append(leg_max_jt(kin[n], grid, progress))
    return JtSearch(tuple(out), grid)


def _lever(robot: Robot, leg: str, joint: str, q: Sequence[float]) -> float:
    """Distance from the joint's axis to the toe at q [m]."""
    lk = RobotKinematics(robot)[leg]
    col = lk.jacobian(np.asarray(q))[:, [j.name for j in lk.leg.joints].index(joint)]
    return float(np.linalg.norm(col))


def explain(robot: Robot, result: JtSearch) -> list[str]:
    """Lines comparing the search with the stored constant, and why they differ."""
    b = result.best
    rho = _lever(robot, b.leg, b.joint, b.q_rad)
    stored = robot.max_jt_inf
    lines = [
        f"max ||J^T||_inf = {b.value_m:.4f} m (leg {b.leg}, joint {b.joint}, q = "
        f"{[round(math.degrees(x), 1) for x in b.q_rad]} deg); grid {result.grid} per joint gave {b.grid_value_m:.4f} m",
        f"stored in the robot description (limits.max_jt_inf, the paper's constant): {stored:.4f} m "
        f"(ratio computed/stored {b.value_m / stored:.3f})",
        f"why: the largest column is {b.joint}'s, the toe velocity per rad/s of a joint {rho:.4f} m from the toe; "
        f"its L1 norm is at most sqrt(3) x that distance = {math.sqrt(3) * rho:.4f} m, reached when the velocity "
        "points along a (+-1, +-1, +-1) diagonal",
        f"the stored {stored:.4f} m would need {stored / math.sqrt(3):.4f} m from that joint to the toe "
        f"({stored / math.sqrt(3) - rho:+.4f} m against this geometry): the paper's leg is longer than the chosen "
        "one, or its constant was computed another way; the bound torque model uses the stored value unless "
        "`silvia plan --max-jt` overrides it",
    ]
    return lines
