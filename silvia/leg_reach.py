"""A leg's own reach sphere: its toe within a radius of its hip in every round (core).

The paper (Section III-B, "The Parallel Wall with Steps") lowers Delta_FK of its sphere reach
constraint ||p_i - (c + R(Theta) v_i)|| <= Delta_FK for the legs on the left side only, "until the
leg is unable to reach the desired positions on the wall in one step". That is this constraint:
``planner.reach_radius_per_leg: {LF: r, LM: r, LR: r}`` in a scenario, on top of whichever reach
model the planner uses (full kinematics or the common sphere). The centre is the leg's housing,
``mount_xyz`` in the body frame (the common sphere model's centre too), placed by the round's
body pose. The scenario loader, the planner (planner/leg_reach.py), the guess screen and
``silvia verify`` all use :func:`hip_world` and :func:`reach_violations` from here, so that the
three agree on what "within reach" means.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from silvia.kinematics import rpy_to_matrix

__all__ = ["LegReachViolation", "hip_world", "reach_violations"]


@dataclass(frozen=True)
class LegReachViolation:
    leg: str
    distance: float  # m, toe to hip
    radius: float  # m, the leg's reach radius

    def describe(self) -> str:
        return (f"{self.leg} toe is {self.distance:.4f} m from its hip, beyond its reach radius {self.radius:.4f} m "
                f"(planner.reach_radius_per_leg.{self.leg}) by {(self.distance - self.radius) * 1000:.1f} mm")


def hip_world(robot: Any, leg: str, com: Any, rpy: Any) -> np.ndarray:
    """World position [m] of ``leg``'s housing (its mount) at body pose (com, rpy)."""
    rot = rpy_to_matrix(np.asarray(rpy, dtype=float))
    return np.asarray(com, dtype=float) + np.asarray(rot) @ (np.asarray(robot.leg(leg).mount_xyz, dtype=float)
                                                              - np.asarray(robot.com, dtype=float))


def reach_violations(robot: Any, radii: Mapping[str, float], com: Any, rpy: Any, toes: Mapping[str, Any],
                     tol: float = 0.0) -> list[LegReachViolation]:
    """Legs of ``radii`` whose toe (``toes[leg]``, world) is farther than radius + tol from the hip."""
    out = []
    for leg, r in radii.items():
        if leg not in toes:
            continue
        d = float(np.linalg.norm(np.asarray(toes[leg], dtype=float) - hip_world(robot, leg, com, rpy)))
        if d > float(r) + tol:
            out.append(LegReachViolation(leg, d, float(r)))
    return out
