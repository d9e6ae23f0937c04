"""Swing paths over obstacles: how high a swing toe lifts so that its carry clears every obstacle.

The executor's swing is lift (along the start surface's normal), carry (a straight line) and
place (along the target's normal), at ``motion.swing_clearance_m`` from both surfaces. The planner
has rounds, not swing paths, so nothing in the plan keeps that straight carry out of the scenario's
obstacle volumes: a toe stepping from the ground onto a brick's top can cut the brick's edge. Here
the lift and place heights are raised together, in steps, until the carry segment stays at least
the clearance from every obstacle (the exact segment depth of :mod:`silvia.obstacles`: a depth
<= -c means every point of the segment is at least c outside the polytope's face planes, so at
least c from the polytope). The sampled spline, toe and leg links, is then checked against the
obstacles like everything else (:func:`silvia.execution.checks.check_path`).
"""
from __future__ import annotations

import logging

import numpy as np

from silvia.obstacles import Obstacle

from .gate import PlanRejected
from .path import TrajectoryOptions

__all__ = ["swing_lift"]

log = logging.getLogger(__name__)


def swing_lift(where: str, leg: str, p0: np.ndarray, n0: np.ndarray | None, p1: np.ndarray, n1: np.ndarray | None,
               h: float, obstacles: tuple[Obstacle, ...], opt: TrajectoryOptions,
               source: str | None = None) -> tuple[np.ndarray, np.ndarray, float]:
    """(lift point, point above the target, lift height) for one swing toe.

    ``n0``/``n1``: the unit normals of the start and target surfaces (None: the toe is not on a
    surface there and does not lift or place). The height is ``h`` unless the carry from
    p0 + h n0 to p1 + h n1 passes closer than ``opt.obstacle_clearance_m`` to an obstacle; then it
    is the smallest h + k ``opt.swing_lift_step_m`` (up to ``opt.max_swing_lift_m``) whose carry
    clears every obstacle by that much while the longer lift and place (straight along the normals)
    enter none. Raises :class:`PlanRejected` naming the leg, the obstacle
    and the depth when no height does.
    """
    z0 = np.zeros(3) if n0 is None else np.asarray(n0, dtype=float)
    z1 = np.zeros(3) if n1 is None else np.asarray(n1, dtype=float)
    if not obstacles or (n0 is None and n1 is None):
        return p0 + h * z0, p1 + h * z1, h
    heights = np.arange(h, max(h, opt.max_swing_lift_m) + 0.5 * opt.swing_lift_step_m, opt.swing_lift_step_m)
    if _clears(p0, z0, p1, z1, heights[:1], obstacles, opt)[0]:
        return p0 + h * z0, p1 + h * z1, h  # the nominal swing clears: no search
    good, carry, ends = _clears(p0, z0, p1, z1, heights, obstacles, opt)
    ok = np.nonzero(good)[0]
    if ok.size == 0:
        k = int(np.argmax(np.maximum(carry[:, 0] + opt.obstacle_clearance_m, ends[:, 0])))
        o, dc, de = obstacles[k], float(carry[k, 0]), float(ends[k, 0])
        what = (f"its lift or place passes {de * 1000:.1f} mm deep through" if de > opt.contact_tol_m else
                f"its carry passes {dc * 1000:.1f} mm deep through" if dc > 0 else
                f"its carry passes {-dc * 1000:.1f} mm from")
        raise PlanRejected([f"{where}: {leg}'s swing is refused before motion: at the {h * 1000:.0f} mm lift {what} "
                            f"obstacle {o.name!r}, and no lift up to {opt.max_swing_lift_m * 1000:.0f} mm keeps its "
                            f"carry {opt.obstacle_clearance_m * 1000:.0f} mm clear (executor.yaml "
                            "swing.obstacle_clearance_m) with its lift and place outside every obstacle; plan the "
                            "step differently (another landing point, or an intermediate round)"], source=source)
    hk = float(heights[ok[0]])
    if hk > h + 1e-12:
        log.info("%s: %s lifts %.0f mm (not %.0f mm) so that its carry clears the obstacles by %.0f mm",
                 where, leg, hk * 1000, h * 1000, opt.obstacle_clearance_m * 1000)
    return p0 + hk * z0, p1 + hk * z1, hk


def _clears(p0: np.ndarray, z0: np.ndarray, p1: np.ndarray, z1: np.ndarray, heights: np.ndarray,
            obstacles: tuple[Obstacle, ...], opt: TrajectoryOptions) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per height: (clears?, carry depth per obstacle, lift/place depth per obstacle)."""
    a = p0[None, :] + heights[:, None] * z0
    b = p1[None, :] + heights[:, None] * z1
    p0s, p1s = np.broadcast_to(p0, a.shape), np.broadcast_to(p1, b.shape)
    carry = np.array([o.segment_depths(a, b) for o in obstacles])
    ends = np.array([np.maximum(o.segment_depths(p0s, a), o.segment_depths(b, p1s)) for o in obstacles])
    return np.all(carry <= -opt.obstacle_clearance_m, axis=0) & np.all(ends <= opt.contact_tol_m, axis=0), carry, ends
