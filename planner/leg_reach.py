"""The per-leg reach spheres in the NLP (``planner.reach_radius_per_leg``, silvia.leg_reach).

One row per (round 1..M, leg with a radius): ||p_ij - c_j - R_j (v_i - com_b)||^2 <= r_i^2, the
paper's sphere reach constraint with the leg's own Delta_FK. Round 0 is the given initial stance
(checked when the scenario loads). The radii are data (bounds): changing one does not rebuild the
NLP; which legs have one is structure (``ProblemStructure.reach_legs``).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from silvia.scenario import PlannerSettings

__all__ = ["GROUP", "bounds", "rows"]

GROUP = "reach_leg"


def rows(problem: Any, p: list, com: list, rot: list, com_b: Any) -> list[tuple[Any, int, str, str, str]]:
    """The rows (expression, round, leg, detail, bound kind) of every leg in ``structure.reach_legs``."""
    out = []
    for j in range(1, problem.M + 1):
        for i, leg in enumerate(problem.legs):
            if leg not in problem.structure.reach_legs:
                continue
            hip = ca.DM(problem.robot.leg(leg).mount_xyz)
            v = p[j][i] - com[j] - ca.mtimes(rot[j], hip - com_b)
            out.append((ca.sumsqr(v), j, leg, "|toe - hip|^2 (own radius)", "free"))
    return out


def bounds(problem: Any, settings: PlannerSettings, ubg: np.ndarray, relax: frozenset[str]) -> None:
    """Upper bounds r_i^2 of those rows (10 r_i with ``reach`` relaxed, as the common sphere)."""
    if not problem.structure.reach_legs:
        return
    radii = dict(settings.reach_radius_per_leg)
    grp = problem.group(GROUP)
    scale = 10.0 if "reach" in relax else 1.0
    ubg[grp.start:grp.stop] = [(radii[leg] * scale) ** 2 for _, leg, _ in grp.rows]
