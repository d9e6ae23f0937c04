"""Stepping-stone guesses: a leg whose goal is beyond its foot step limit lands on the way.

The starts' guesses move each leg once, straight from its initial toe to its goal. When that move
is longer than the leg's foot step limit (``step_limits.foot_per_leg``), no such guess is feasible
and the homotopy has to discover an intermediate foothold by itself, which it did not in the
steps scenario (8 of 8 starts failed). This module picks, per such leg, the point of a contact
surface (inside its polygon, outside every obstacle) that shortens the path most while keeping
both legs of it within the limit, and routes the guess through it: first move in round 1, loaded
there in round 2, second move in the round the guess gave (at least round 3). It is a guess only;
the NLP decides where the feet go and whether they land at all.
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np

__all__ = ["route_through_stones", "stepping_stone", "stepping_stones"]

log = logging.getLogger(__name__)


def _into_polygon(surf: Any, pt: np.ndarray) -> np.ndarray:
    """pt (in the surface plane) moved towards the polygon's centre until it is inside."""
    if surf.contains(pt, tol=1e-9):
        return pt
    centre = np.asarray(surf.bounds).mean(axis=0)
    lo, hi = 0.0, 1.0  # fraction of the way to the centre
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if surf.contains(pt + mid * (centre - pt), tol=1e-9):
            hi = mid
        else:
            lo = mid
    return pt + hi * (centre - pt)


def stepping_stone(scenario: Any, leg: str) -> np.ndarray | None:
    """The foothold on the way from ``leg``'s initial toe to its goal, or None when the direct move
    is within its step limit (or no surface point keeps both moves within it)."""
    stones = stepping_stones(scenario, leg)
    return stones[0] if stones else None


def stepping_stones(scenario: Any, leg: str) -> list[np.ndarray]:
    """Every surface's foothold on the way from ``leg``'s initial toe to its goal (the point of the
    surface nearest the midpoint, inside its polygon, outside every obstacle) that keeps both moves
    within the leg's step limit, the shortest path first; [] when the direct move is within it."""
    p0, g = np.asarray(scenario.initial_feet[leg].p), np.asarray(scenario.goal_feet[leg].p)
    limit = scenario.planner.step_limits.foot_of(leg)
    if np.linalg.norm(g - p0) <= limit:
        return []
    mid = 0.5 * (p0 + g)
    found = []
    for s in scenario.surfaces:
        w = mid - float(s.distance(mid)) * np.asarray(s.normal)
        if s.bounds is not None:
            w = _into_polygon(s, w)
        if any(float(o.depth(w)) > 1e-6 for o in scenario.obstacles):
            continue
        if any(float(x.distance(w)) < -1e-6 for x in scenario.surfaces if x.bounds is None):
            continue
        a, b = np.linalg.norm(w - p0), np.linalg.norm(g - w)
        if a <= limit and b <= limit:
            found.append((a + b, len(found), w))
    return [w for _, _, w in sorted(found, key=lambda t: t[:2])]


def route_through_stones(problem: Any, p: np.ndarray, frac: np.ndarray) -> np.ndarray:
    """The guessed toe path ``p`` (M+1, N, 3) with each leg that needs a stepping stone routed
    through it (needs M >= 3: move, load, move)."""
    M = p.shape[0] - 1
    if M < 3:
        return p
    stones = problem.memo.get("stepping_stones")
    if stones is None:
        stones = {leg: stepping_stone(problem.scenario, leg) for leg in problem.legs}
        problem.memo["stepping_stones"] = stones
    out = p.copy()
    for i, leg in enumerate(problem.legs):
        w = stones[leg]
        if w is None:
            continue
        arrived = np.nonzero(frac[:, i] >= 1.0 - 1e-12)[0]
        second = max(int(arrived[0]) if arrived.size else M, 3)
        out[1:second, i] = w
        out[second:, i] = p[-1, i]
    return out

