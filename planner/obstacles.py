"""Obstacle volumes in the NLP: a separating plane per leg, round and obstacle, smooth and exact.

A convex polytope ``{x : a_k·x <= b_k}`` (unit outward normals) and a set of points are apart
(no point in its interior) iff some plane separates them; by Farkas' lemma every such plane is a
convex combination of the faces: ``l(x) = sum_k w_k (a_k·x - b_k)`` with ``w >= 0``,
``sum_k w = 1``. So per (round j, leg i, obstacle o) the NLP has face weights ``w`` (variables
``obstacle_w``) and the rows

    sum_k w_k (a_k·x - b_k) >= 0   for x = hip-pitch joint, knee and toe of leg i in round j
    sum_k w_k = 1

Bilinear (smooth), no big-M, no max: ``l <= max_k (a_k·x - b_k)``, so the rows hold only where
every point is outside or on the boundary. One plane for the three points keeps the triangle
hip-pitch/knee/toe out (femur and tibia, and the space between them: slightly conservative; a
plane per link doubles the weights). With the sphere reach model (no joint angles) only the toes
are constrained. Not constrained: the coxa and the body, and the swing path between rounds (a
straight line from the ground onto a brick's top always cuts the brick's edge, so it cannot stand
for the lifted path the executor follows); ``silvia verify`` checks toes, femurs and tibias.

Weights exist only where a leg can get near an obstacle: its toe within ``j`` foot steps of the
initial toe and ``M - j`` of the goal, the leg within its chain length of the toe.
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np

from silvia.obstacles import Obstacle
from silvia.scenario import Scenario, chain_reach

__all__ = ["ObstacleTerms", "pin_still_legs"]

log = logging.getLogger(__name__)


class ObstacleTerms:
    """The obstacle rows of one problem: which (round, leg, obstacle) get a separating plane."""

    def __init__(self, scenario: Scenario, rounds: int, legs: list[str], kinematics: bool, goal_fixed: bool):
        self.obstacles: list[Obstacle] = list(scenario.obstacles)
        self.faces = [o.halfspaces for o in self.obstacles]
        self.kmax = max((len(b) for _, b in self.faces), default=0)
        self.kinematics = kinematics
        self.items: list[tuple[int, int, int]] = []  # (round, leg index, obstacle index)
        sl = scenario.planner.step_limits
        for j in range(0 if kinematics else 1, rounds + 1):
            for i, leg in enumerate(legs):
                reach = chain_reach(scenario.robot.leg(leg))
                p0, pg = np.asarray(scenario.initial_feet[leg].p), np.asarray(scenario.goal_feet[leg].p)
                for o, obs in enumerate(self.obstacles):
                    near = obs.lower_bound_distance(p0) <= reach + j * sl.foot_of(leg) + 1e-9
                    if goal_fixed:
                        near = near and obs.lower_bound_distance(pg) <= reach + (rounds - j) * sl.foot_of(leg) + 1e-9
                    if near:
                        self.items.append((j, i, o))
        self.index: np.ndarray | None = None

    def allocate(self, var: Any) -> "ObstacleTerms":
        """Add the face weights to the variable allocator (before the symbol vector is made)."""
        if self.items:
            self.index = var.add("obstacle_w", (len(self.items), self.kmax))
        return self

    def _points(self, j: int, i: int, leg: str, p: Any, q: Any, com: Any, rot: Any, kin: Any, com_b: Any) -> list[Any]:
        import casadi as ca

        pts = [p[j][i]]
        if self.kinematics:
            chain = kin[leg].chain_points_casadi(q[j][i])  # joint origins..., toe (body frame)
            pts += [com[j] + ca.mtimes(rot[j], c - com_b) for c in chain[1:-1]]  # hip pitch, knee
        return pts

    def rows(self, x: Any, legs: list[str], p: Any, q: Any, com: Any, rot: Any, kin: Any,
             com_b: Any) -> list[tuple[Any, int, str, str, str]]:
        """(expression, round, leg, detail, bound kind) rows for the problem's ``add``."""
        import casadi as ca

        out: list[tuple[Any, int, str, str, str]] = []
        if self.index is None:
            return out
        for n, (j, i, o) in enumerate(self.items):
            a, b = self.faces[o]
            w = [x[int(self.index[n, k])] for k in range(len(b))]
            name = self.obstacles[o].name
            for pi, pt in enumerate(self._points(j, i, legs[i], p, q, com, rot, kin, com_b)):
                lin = sum(w[k] * (ca.dot(ca.DM(a[k]), pt) - float(b[k])) for k in range(len(b)))
                out.append((lin, j, legs[i], f"{name}: {('toe', 'hip pitch', 'knee')[pi]} outside", "nonneg"))
            out.append((sum(w) - 1.0, j, legs[i], f"{name}: face weights sum to 1", "zero"))
        return out

    def bounds(self, lbx: np.ndarray, ubx: np.ndarray) -> None:
        """Weights in [0, 1]; the unused slots of obstacles with fewer faces fixed at 0."""
        if self.index is None:
            return
        lbx[self.index] = 0.0
        ubx[self.index] = 1.0
        for n, (_, _, o) in enumerate(self.items):
            ubx[self.index[n, len(self.faces[o][1]):]] = 0.0

    def guess(self, problem: Any, x: np.ndarray) -> None:
        """Weights of a primal guess ``x`` (in place): all on the face that best separates the
        guessed points of that leg and round."""
        if self.index is None:
            return
        from silvia.kinematics import toe_world

        sc = problem.scenario
        v = problem.unpack(x)
        com = np.vstack([sc.initial_com, v["com"]])
        rpy = np.vstack([sc.initial_rpy, v["rpy"]])
        p = np.concatenate([np.array([sc.initial_feet[leg].p for leg in problem.legs])[None], v["p"]])
        for n, (j, i, o) in enumerate(self.items):
            pts = [p[j, i]]
            if self.kinematics:
                leg = problem.legs[i]
                chain = problem.kin[leg].chain_points(v["q"][j, i, : problem.nq[i]])
                pts += list(toe_world(com[j], rpy[j], problem.robot.com, chain[2:-1]))
            a, b = self.faces[o]
            sep = np.min(np.array(pts) @ a.T - b, axis=0)  # per face: the worst point's separation
            x[self.index[n]] = 0.0
            x[self.index[n, int(np.argmax(sep))]] = 1.0


# -- landing between moves (``planner.land_between_moves``; the rule itself: planner.landing) ---------


def pin_still_legs(problem: Any, settings: Any, x: np.ndarray, lbx: np.ndarray, ubx: np.ndarray) -> None:
    """For the polish (which drops the penalty): a leg that did not move in a round at ``x`` stays
    where it was, so the landing rule the homotopy reached still holds after it."""
    pix = problem.var.index["p"]
    sc = problem.scenario
    p = np.concatenate([np.array([sc.initial_feet[leg].p for leg in problem.legs])[None], np.asarray(x)[pix]])
    for i in range(problem.N):
        for j in range(1, problem.M + 1):
            if np.linalg.norm(p[j, i] - p[j - 1, i]) > settings.move_threshold:
                continue
            now = pix[j - 1, i]
            before = pix[j - 2, i] if j >= 2 else None
            pinned_before = before is None or bool(np.all(lbx[before] == ubx[before]))
            if np.all(lbx[now] == ubx[now]):  # already pinned (the goal or a loaded foot)
                if not pinned_before and np.linalg.norm(lbx[now] - p[j - 1, i]) <= settings.move_threshold:
                    lbx[before], ubx[before] = lbx[now], ubx[now]
                continue
            val = p[0, i] if before is None else (lbx[before] if pinned_before else p[j - 1, i])
            lbx[now], ubx[now] = val, val
            if not pinned_before:
                lbx[before], ubx[before] = val, val
