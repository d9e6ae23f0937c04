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

from silvia.leg_reach import hip_world
from silvia.scenario import PlannerSettings

__all__ = ["GROUP", "bounds", "into_spheres", "rows", "sphere_rows"]

GROUP = "reach_leg"
_DYKSTRA_SWEEPS = 200  # alternating projections onto the spheres (a few legs: microseconds each)


def rows(problem: Any, p: list, com: list, rot: list, com_b: Any) -> list[tuple[Any, int, str, str, str]]:
    """The rows (expression, round, leg, detail, bound kind) of every leg in ``structure.reach_legs``."""
    legs = [leg for leg in problem.legs if leg in problem.structure.reach_legs]
    return sphere_rows(problem, p, com, rot, com_b, legs, "|toe - hip|^2 (own radius)", "free")


def sphere_rows(problem: Any, p: list, com: list, rot: list, com_b: Any, legs: list[str], detail: str,
                kind: str) -> list[tuple[Any, int, str, str, str]]:
    """||p_ij - c_j - R_j (v_i - com_b)||^2 for rounds 1..M and ``legs`` (in the problem's leg
    order): the squared distance of a toe from its hip, the row of the paper's reach sphere. One
    formula for both sphere models, the common ``reach_model: sphere`` (planner.problem) and each
    leg's own radius (:func:`rows`), so that they cannot drift apart; ``detail`` and ``kind`` (the
    bound) tell them apart."""
    out = []
    for j in range(1, problem.M + 1):
        for i, leg in enumerate(problem.legs):
            if leg not in legs:
                continue
            hip = ca.DM(problem.robot.leg(leg).mount_xyz)
            v = p[j][i] - com[j] - ca.mtimes(rot[j], hip - com_b)
            out.append((ca.sumsqr(v), j, leg, detail, kind))
    return out


def bounds(problem: Any, settings: PlannerSettings, ubg: np.ndarray, relax: frozenset[str]) -> None:
    """Upper bounds r_i^2 of those rows (10 r_i with ``reach`` relaxed, as the common sphere)."""
    if not problem.structure.reach_legs:
        return
    radii = dict(settings.reach_radius_per_leg)
    grp = problem.group(GROUP)
    scale = 10.0 if "reach" in relax else 1.0
    ubg[grp.start:grp.stop] = [(radii[leg] * scale) ** 2 for _, leg, _ in grp.rows]


def into_spheres(problem: Any, settings: PlannerSettings, com: np.ndarray, rpy: np.ndarray,
                 p: np.ndarray) -> np.ndarray:
    """The guessed COM of rounds 1..M moved the least distance that puts every leg with its own
    sphere inside it (its projection onto the spheres), the body rotation and toes kept (Dykstra's
    alternating projections onto the balls ||c - (p_ij - R_j (v_i - com_b))|| <= r_i; when they do
    not intersect, a point between them). Why: the guesses put the body at the feet's mean, and
    with the steps scenario's left radii that left the left goals up to 27 mm outside the sphere;
    the presolve from there ran to its cap and the start's homotopy to 500 iterations
    (docs/planner.md, "The left legs' reach sphere"). ``com`` (M+1, 3), ``rpy`` (M+1, 3), ``p``
    (M+1, N, 3); round 0 is the given stance and is left alone."""
    radii = dict(settings.reach_radius_per_leg)
    legs = [(i, leg) for i, leg in enumerate(problem.legs) if leg in radii and leg in problem.structure.reach_legs]
    if not legs:
        return com
    out = np.array(com, dtype=float)
    for j in range(1, out.shape[0]):   # the COM that puts leg i's hip (silvia.leg_reach.hip_world) on p_ij
        centres = np.array([p[j, i] - hip_world(problem.robot, leg, np.zeros(3), rpy[j]) for i, leg in legs])
        r = np.array([radii[leg] for _, leg in legs])
        if np.all(np.linalg.norm(out[j] - centres, axis=1) <= r):
            continue
        c, incr = out[j].copy(), np.zeros_like(centres)
        for _ in range(_DYKSTRA_SWEEPS):
            for k in range(len(legs)):
                y = c + incr[k]
                d = y - centres[k]
                n = float(np.linalg.norm(d))
                proj = y if n <= r[k] else centres[k] + d * (r[k] / n)
                incr[k] = y - proj
                c = proj
        out[j] = c
    return out
