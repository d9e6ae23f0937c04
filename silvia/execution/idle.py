"""Idle toes: a leg the plan leaves unloaded at its surface through a round waits clear of it.

A plan round gives every leg a point and a force. A leg that landed with zero force at the end of
round j-1 and is still unloaded (``state: swing``) at the end of round j, without being carried to
a new point, is *idle* in round j: the plan has it out of contact and round j's equilibrium does
not count on it. Left touching its surface while the body moves, its spring turns every error of
the compliant body's pose into an unplanned contact force. In the steps 3-1-2-2 (RM on the right
wall, idle in round 2 while the body moves 22 mm towards that wall) that is 0.5 N in the lockstep
emulation and 0 to 3.6 N with +-1 deg joint zero-offset errors (docs/execution.md, "Idle toes";
the 13.6 N and the round-3 fall seen on main 1364ed9 were the body sim's slide model, fixed on
branch ``slide``).

So the executor holds an idle toe ``standoff`` off its surface along the surface normal: it leaves
in a ``clear`` phase before the round's transfer (body still at round j-1's pose), stays at that
point in the world while the body moves, and comes back in a ``touch`` phase at the start of the
first round that loads it (onto its planned point, then pressed on like a placed toe in a ``touch
press``, :mod:`.press`, before its load ramps up in the transfer), or lifts from there if it is
carried next. The plan's forces are
untouched: the leg carries zero force in the plan throughout. ``standoff`` is executor.yaml
``swing.idle_standoff_m``; 0 keeps idle toes on their surfaces (the behaviour before).
"""
from __future__ import annotations

import numpy as np

from silvia.plan import Plan

from .checks import surface_at
from .path import TrajectoryOptions

__all__ = ["carried", "hover_point", "hovering_legs"]


def carried(plan: Plan, j: int, leg: str, tol: float) -> bool:
    """``leg`` is carried to a new toe position in round j (swing there, and its toe changes)."""
    a, b = plan.rounds[j - 1].legs[leg], plan.rounds[j].legs[leg]
    return b.state == "swing" and float(np.linalg.norm(b.p - a.p)) > tol


def hovering_legs(plan: Plan, j: int, opt: TrajectoryOptions) -> tuple[str, ...]:
    """The legs held ``opt.idle_standoff_m`` off their surface during round j (1..M; none outside).

    A leg hovers in round j when it is unloaded at the end of round j-1 and of round j (swing in
    both), is not carried to a new point in round j, and its point is on a surface; unless its hover
    point would lie within ``opt.obstacle_clearance_m`` of an obstacle (a wall toe beside a brick):
    then it stays on its surface, as without a standoff, rather than the plan being refused.
    """
    if opt.idle_standoff_m <= 0.0 or not 1 <= j < len(plan.rounds):
        return ()
    prev, cur = plan.rounds[j - 1], plan.rounds[j]
    tol = opt.contact_tol_m
    idle = [leg for leg in plan.robot.leg_names
            if prev.legs[leg].state == "swing" and cur.legs[leg].state == "swing"
            and not carried(plan, j, leg, tol) and surface_at(plan, cur.legs[leg].p, tol) is not None]
    return tuple(leg for leg in idle if _clear_of_obstacles(plan, hover_point(plan, j, leg, opt), opt))


def _clear_of_obstacles(plan: Plan, p: np.ndarray, opt: TrajectoryOptions) -> bool:
    return all(float(o.depth(p[None, :])[0]) <= -opt.obstacle_clearance_m for o in plan.obstacles)


def hover_point(plan: Plan, j: int, leg: str, opt: TrajectoryOptions) -> np.ndarray:
    """Where ``leg``'s toe waits in round j: its planned point, ``standoff`` out along its surface's normal."""
    p = plan.rounds[j].legs[leg].p
    srf = surface_at(plan, p, opt.contact_tol_m)
    if srf is None:  # pragma: no cover - hovering_legs only names legs on a surface
        return np.asarray(p, dtype=float)
    return p + opt.idle_standoff_m * np.asarray(srf.normal, dtype=float)
