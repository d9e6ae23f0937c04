"""The bar toes' contact torque in the NLP (silvia.bartoe has the model; docs/planner.md "Bar toes").

For every bar leg i, round j and surface s it may touch, a decision variable D (3, in the surface's
frame t1, t2, n, units of m·g): half the difference of the forces at the bar's two ends, which are
F/2 + D and F/2 - D. The contact torque on the toe about the toe point is

    tau_c = L · a(q, rpy) × R_s D          (units of m·g·m; a: the bar's axis on the surface plane)

so its limits are linear in (F, D): both end forces inside the friction pyramid (16 rows). With
F_n = 0 both ends carry nothing, so D = 0 and tau_c = 0: the torque inherits the force's contact
complementarity (F_n·d = 0) and gets no product of its own. One row more: a loaded bar lies flat,
F_n·((n·a)^2 - sin^2(max_tilt)) <= 0 (like contact_region, not a complementarity). tau_c enters the
moment balance (equilibrium_moment) and the joint torques (J_p^T f + J_w^T tau_c).

``a`` is the bar's axis minus its normal component, not renormalised: a bar tilted by t acts as one
of length L·cos(t) here (at most 0.4 % shorter at 5°), so the planner's set is inside the
verifier's, which uses the full length.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from silvia.errors import ConfigError
from silvia.kinematics import rpy_to_matrix

__all__ = ["allocate", "bounds", "candidate_torques", "contact_torques", "joint_torque"]

_FACETS = 8  # the planner's friction pyramid
_BIG = 5.0  # bound on D's components, m·g (as the forces')


def _bar_legs(problem: Any) -> list[int]:
    return [i for i, leg in enumerate(problem.legs) if leg in problem.robot.toe_contact.bar_legs()]


def allocate(problem: Any, var: Any) -> None:
    """Add the variable ``D`` (M+1, N, S, 3) when the robot has bar toes (none otherwise)."""
    if not problem.robot.toe_contact.bar_legs():
        return
    if not problem.structure.kinematics:
        raise ConfigError("bar toes (robot toe_contact model: bar) need the joint angles as variables: use "
                          "torque_model: full or reach_model: full", field="planner.torque_model")
    var.add("D", (problem.M + 1, problem.N, problem.S, 3))


def _axis_world(problem: Any, rot: Any, q: Any, i: int) -> Any:
    bar = problem.robot.toe_contact.bar
    rot_tip, _ = problem.kin[problem.legs[i]].tip_frame(q)
    return ca.mtimes(rot, ca.mtimes(rot_tip, ca.DM(list(bar.axis))))


def contact_torques(problem: Any, X: Any, Par: Any, F: Any, Fn: Any, q: Any, rot: Any, add: Any) -> list[list[Any]]:
    """Rows of the bar family; returns tau_c[j][i] (world, m·g·m), zero for point toes."""
    M, N, S = problem.M, problem.N, problem.S
    zero = ca.DM.zeros(3)
    tau = [[zero for _ in range(N)] for _ in range(M + 1)]
    legs = _bar_legs(problem)
    if not legs:
        return tau
    bar = problem.robot.toe_contact.bar
    cand = problem.contacts
    cone, flat = [], []
    sin2 = float(np.sin(bar.max_tilt)) ** 2
    for j in range(M + 1):
        for i in legs:
            leg = problem.legs[i]
            a_w = _axis_world(problem, rot[j], q[j][i], i)
            total = zero
            for s, surf in enumerate(problem.surfaces):
                if s not in cand[j][i]:
                    continue  # D fixed at zero by its bounds
                n = ca.DM(surf.normal)
                D = X("D", j, i, s)
                a_s = a_w - ca.dot(n, a_w) * n
                total = total + bar.length * ca.cross(a_s, ca.mtimes(ca.DM(surf.rotation), D))
                mu = Par("mu_eff", s)
                for sign, end in ((1.0, "end +"), (-1.0, "end -")):
                    fe = 0.5 * F[j][i][s] + sign * D
                    for k in range(_FACETS):
                        th = (k + 0.5) * 2 * np.pi / _FACETS
                        expr = np.cos(th) * fe[0] + np.sin(th) * fe[1] - mu * np.cos(np.pi / _FACETS) * fe[2]
                        cone.append((expr, j, leg, f"{surf.name} bar {end} facet {k}", "nonpos"))
                flat.append((Fn[j][i][s] * (ca.dot(n, a_w) ** 2 - sin2), j, leg, f"{surf.name} bar flat", "nonpos"))
            tau[j][i] = total
    add("bar_friction", "friction", cone)
    add("bar_flat", "contact", flat)
    return tau


def joint_torque(problem: Any, q: Any, rot: Any, tau_world: Any, i: int) -> Any:
    """J_w(q)^T tau_c in the body frame (per unit of m·g·m): what the joints hold for the contact torque."""
    if i not in _bar_legs(problem):
        return ca.DM.zeros(problem.nq[i])
    _, jw = problem.kin[problem.legs[i]].tip_frame(q)
    return ca.mtimes(jw.T, ca.mtimes(rot.T, tau_world))


def bounds(problem: Any, lbx: np.ndarray, ubx: np.ndarray, ubg: np.ndarray, relax: frozenset[str]) -> None:
    """D is free (within +-_BIG) where the force is; fixed at zero elsewhere (IPOPT removes it)."""
    if "D" not in problem.var.index:
        return
    Di = problem.var.index["D"]
    lbx[Di], ubx[Di] = 0.0, 0.0
    for j, row in enumerate(problem.contacts):
        for i in _bar_legs(problem):
            for s in row[i]:
                lbx[Di[j, i, s]], ubx[Di[j, i, s]] = -_BIG, _BIG
    if "friction" in relax:
        try:
            grp = problem.group("bar_friction")
        except KeyError:
            return
        ubg[grp.start:grp.stop] = np.inf


def candidate_torques(problem: Any, x: np.ndarray, q: np.ndarray, rpy: np.ndarray,
                      keep: list[list[str | None]]) -> np.ndarray:
    """Contact torques (M+1, N, 3) [N·m, world] of a solution; zero for point toes and unloaded legs."""
    out = np.zeros((problem.M + 1, problem.N, 3))
    if "D" not in problem.var.index:
        return out
    bar = problem.robot.toe_contact.bar
    D = np.asarray(x)[problem.var.index["D"]]
    names = [s.name for s in problem.surfaces]
    for j in range(problem.M + 1):
        for i in _bar_legs(problem):
            if keep[j][i] is None:
                continue
            s = names.index(keep[j][i])
            surf = problem.surfaces[s]
            rot_tip, _ = problem.kin[problem.legs[i]].tip_frame(q[j, i, : problem.nq[i]])
            a_w = rpy_to_matrix(rpy[j]) @ rot_tip @ np.asarray(bar.axis)
            n = np.asarray(surf.normal)
            a_s = a_w - np.dot(n, a_w) * n
            out[j, i] = bar.length * np.cross(a_s, surf.rotation @ D[j, i, s]) * problem.robot.weight
    return out
