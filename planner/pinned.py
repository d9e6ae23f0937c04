"""Rows that a pinned toe on a sloped surface makes degenerate, and what a solve does with them.

Every smooth solve with the contacts imposed (a start's presolve, :mod:`planner.fixed`,
:mod:`planner.stepped`, and the polish) pins the toes through their bounds. Two row families then
lose their meaning where a toe is pinned on a surface whose plane is not axis-aligned (the
incline's normal (0, -0.52, 0.85)): the toe lies on the plane only up to round-off, a signed
distance d of about +-1e-17 m.

- The side row of a bounded patch, ``-F_n·d <= 0`` (a loaded toe does not cross the patch's
  plane). With p pinned it is linear in F_n with the coefficient -d, about 1e-17: its gradient is
  numerically zero, and when d rounds below zero it admits only F_n = 0. IPOPT answered with
  multipliers near 1e10 on exactly these rows, ``Maximum_Iterations_Exceeded`` or
  ``Infeasible_Problem_Detected``. With p pinned at d >= 0 (to round-off) the row holds for every
  F_n >= 0: it is implied, and dropped here (unbounded in this solve only).
- The separating-plane row of an obstacle for the toe, ``sum_k w_k (a_k·p - b_k) >= 0``, when the
  pinned toe touches the obstacle (the incline's toe on the wedge's sloped face). Then the only
  feasible face weights are the vertex w = e_face of the simplex, and only up to round-off (the
  wedge's face and the incline's plane agree to 2e-7 m): the feasible set has no interior, which an
  interior-point solver needs. Here that row gets a touching tolerance of ``TOUCH_TOL`` (1 µm,
  a hundred times below ``silvia verify``'s position tolerance), which gives it one; the plane
  still passes within 1 µm of the toe, so it still keeps the knee and hip on the toe's side.

Measured (docs/planner.md, "Parallel wall with an incline"): the imposed 3-3-3 and 3-1-2-2 of
the incline under four cost settings went from 3 of 8 solved (128 to 500 iterations,
``Solved_To_Acceptable_Level``) to 8 of 8 (23 to 65 iterations, ``Solve_Succeeded``).
Only these bounds change: the free homotopy, whose toes are variables, is not touched.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["TOUCH_TOL", "pinned_toe_rows"]

TOUCH_TOL = 1e-6  # m: how far a pinned toe's separating plane may pass inside the toe (see above)
_ON_PLANE = 1e-9  # m: a pinned toe this far below a patch's plane still counts as on it (round-off)


def _row_table(problem: Any) -> tuple[list[tuple[int, int, int, int]], list[tuple[int, int, int, int]]]:
    """(side rows: row, round, leg, surface), (obstacle toe rows: row, round, leg, obstacle), once
    per problem."""
    key = "pinned_toe_rows"
    if key not in problem.memo:
        side: list[tuple[int, int, int, int]] = []
        toe: list[tuple[int, int, int, int]] = []
        names = {f"{s.name} side": k for k, s in enumerate(problem.surfaces)}
        obstacles = {f"{o.name}: toe outside": k for k, o in enumerate(problem.scenario.obstacles)}
        for grp in problem.groups:
            if grp.name not in ("contact_region", "obstacle"):
                continue
            for r, (j, leg, detail) in enumerate(grp.rows):
                if j < 1:
                    continue
                if grp.name == "contact_region" and detail in names:
                    side.append((grp.start + r, j, problem.legs.index(leg), names[detail]))
                elif grp.name == "obstacle" and detail in obstacles:
                    toe.append((grp.start + r, j, problem.legs.index(leg), obstacles[detail]))
        problem.memo[key] = (side, toe)
    return problem.memo[key]


def pinned_toe_rows(problem: Any, lbx: np.ndarray, ubx: np.ndarray, lbg: np.ndarray,
                    ubg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """lbg, ubg for one solve: the side rows of toes pinned on their patch's plane dropped, and the
    obstacle rows of pinned toes that touch an obstacle given the touching tolerance."""
    side, toe = _row_table(problem)
    if not side and not toe:
        return lbg, ubg
    pix = problem.var.index["p"]
    lbg, ubg = lbg.copy(), ubg.copy()

    def pinned(j: int, i: int) -> np.ndarray | None:
        ix = pix[j - 1, i]
        return lbx[ix] if bool(np.all(lbx[ix] == ubx[ix])) else None

    for row, j, i, s in side:
        p = pinned(j, i)
        if p is not None and float(problem.surfaces[s].distance(p)) >= -_ON_PLANE:
            lbg[row], ubg[row] = -np.inf, np.inf
    obstacles = list(problem.scenario.obstacles)
    for row, j, i, o in toe:
        p = pinned(j, i)
        if p is not None and abs(float(obstacles[o].depth(p))) <= TOUCH_TOL:  # touching, not apart
            lbg[row] = min(lbg[row], -TOUCH_TOL)
    return lbg, ubg
