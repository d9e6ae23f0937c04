"""Contact force distributions the executor commands that no plan round contains: ONE linear program.

The robot on three or more toes is statically indeterminate: the plan picks one distribution per
round, and the executor, which commands forces through the VJM offsets (:mod:`.vjm`), may command
another with the same body pose. It does so twice:

- :func:`spread_forces`, after the last round: the load over every contacting leg with the least
  peak joint torque use (``spread`` phase, :mod:`.trajectory`).
- :func:`press_forces`, when toes have come down onto their surfaces (``press`` after a ``place``,
  ``touch press`` after an idle toe's ``touch``, :mod:`.phases`): each of them takes a small normal
  load (executor.yaml ``swing.place_force_n``) so that it is in contact for certain (one count of
  goal rounding moves a toe 0.3 m out by 0.46 mm: a toe placed with zero force can stop short of a
  wall), and the other toes take its reaction, each inside its friction cone mu/S_mu and every joint
  within tau_max/S_tau, as near as possible to the forces they carry (least total change, L1).
  Commanding the press as a position (the toe 0.5 mm into its surface, before) left its reaction
  to the joint stiffness: on the steps 3-1-2-2 it took LM from 0.91 to 1.00 of mu.

Both solve the same linear program (scipy HiGHS): force and moment equilibrium about the COM, an
octagonal pyramid inscribed in each cone mu/S_mu (a vertex along each leg's reference tangential
force, so the plan's own distribution stays feasible), |J^T f| <= t tau_max/S_tau per joint with J
at the given posture. A bar toe that carries a contact torque keeps it; its force is free with the
bar's two end forces each in its cone (the bar's every limit, :mod:`silvia.bartoe`), and its joints
hold J_w^T tau too.
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog

from silvia.bartoe import BarFrame, bar_axis_world, bar_frame, bar_toe_of, end_forces
from silvia.kinematics import RobotKinematics, rpy_to_matrix
from silvia.plan import Plan
from silvia.scenario import Surface

__all__ = ["NoDistribution", "Pose", "friction_use", "press_forces", "spread_forces"]

_FACETS = 8


@dataclass(frozen=True)
class Pose:
    """The body pose, toe points and joint angles (leg order) a distribution is computed at."""

    com: np.ndarray
    rpy: np.ndarray
    points: Mapping[str, np.ndarray]     # leg -> toe point (world)
    q: Mapping[str, np.ndarray]          # leg -> joint angles (the J of the torque limit)


class NoDistribution(Exception):
    """No force distribution within the limits; ``why`` says which limit (friction or torque) binds and where."""

    def __init__(self, why: str):
        super().__init__(why)
        self.why = why


def friction_use(f: np.ndarray, srf: Surface) -> float:
    """|f_t| / (mu f_n) of a force ON a toe on ``srf`` (inf when it does not press)."""
    n = np.asarray(srf.normal, dtype=float)
    fn = float(f @ n)
    ft = float(np.linalg.norm(f - fn * n))
    return ft / (srf.mu * fn) if fn > 1e-9 else (0.0 if ft <= 1e-9 else math.inf)


class _Program:
    """The rows of the linear program. Variables: the contacting legs' forces (3 each), for each bar toe
    that carries a contact torque the free part s of its end forces along the bar, then t (peak
    torque use). A bar's torque stays as given (``torques``): its end forces f/2 +- (D + s a), D =
    (tau/L) x a, must each be in the cone (:mod:`silvia.bartoe`: that is the bar's every limit)."""

    def __init__(self, plan: Plan, kin: RobotKinematics, pose: Pose, contacts: Mapping[str, Surface],
                 reference: np.ndarray, torques: np.ndarray, *, friction_scale: float = 1.0,
                 friction_tol_n: float = 0.0):
        robot, prm = plan.robot, plan.parameters
        self.names = list(robot.leg_names)
        self.legs = [leg for leg in self.names if leg in contacts]
        self.tau_lim = prm.tau_max / prm.s_tau
        self.s_mu = prm.s_mu
        rot = rpy_to_matrix(np.asarray(pose.rpy, dtype=float))
        bars: dict[str, tuple[BarFrame, float, np.ndarray, np.ndarray]] = {}
        for leg in self.legs:
            bar = bar_toe_of(robot, leg)
            tau = torques[self.names.index(leg)]
            if bar is not None and np.any(tau):
                frame = bar_frame(bar_axis_world(kin, bar, leg, pose.rpy, np.asarray(pose.q[leg], dtype=float)),
                                  contacts[leg].normal)
                tau_nr = tau - float(tau @ frame.axis) * frame.axis      # the roll part is checked apart
                bars[leg] = (frame, bar.length, np.cross(tau_nr / bar.length, frame.axis), tau_nr)
        self.bar_col = {leg: 3 * len(self.legs) + b for b, leg in enumerate(bars)}
        self.nv = 3 * len(self.legs) + len(bars) + 1
        com = np.asarray(pose.com, dtype=float)
        a_eq, b_eq = np.zeros((6, self.nv)), np.zeros(6)
        b_eq[2] = robot.weight
        b_eq[3:] -= torques.sum(axis=0)
        rows, rhs = [], []
        self.normals = np.zeros((len(self.legs), self.nv))
        self.torque_rows: list[tuple[str, int, np.ndarray, float]] = []
        for k, leg in enumerate(self.legs):
            cols = slice(3 * k, 3 * k + 3)
            rx = np.asarray(pose.points[leg]) - com
            a_eq[:3, cols] = np.eye(3)
            a_eq[3:, cols] = np.array([[0.0, -rx[2], rx[1]], [rx[2], 0.0, -rx[0]], [-rx[1], rx[0], 0.0]])
            srf = contacts[leg]
            n = np.asarray(srf.normal, dtype=float)
            self.normals[k, cols] = n
            f_ref = reference[self.names.index(leg)]
            if leg in bars:                    # the bar's two end forces, each in its cone
                frame, length, d, tau_nr = bars[leg]
                e1, e2, _ = end_forces(f_ref, tau_nr, frame, length, srf.rotation, srf.mu / prm.s_mu)
                for sign, e_ref in ((1.0, e1), (-1.0, e2)):
                    for row_f, row_s, c in self._cone(srf, e_ref, friction_scale):
                        row = np.zeros(self.nv)
                        row[cols] = 0.5 * row_f
                        row[self.bar_col[leg]] = sign * float(row_s @ frame.axis)
                        rows.append(row)
                        rhs.append((friction_tol_n if c else 0.0) - sign * float(row_f @ d))
            else:
                for row_f, _, c in self._cone(srf, f_ref, friction_scale):
                    row = np.zeros(self.nv)
                    row[cols] = row_f
                    rows.append(row)
                    rhs.append(friction_tol_n if c else 0.0)
            q = np.asarray(pose.q[leg], dtype=float)
            jw = rot @ kin[leg].jacobian(q)
            held = np.zeros(jw.shape[1])
            tau = torques[self.names.index(leg)]
            if leg in bars:                    # J_w^T tau: the joints hold the bar's torque too
                held = (rot @ kin[leg].tip_frame(q)[1]).T @ tau
            for jj, name in enumerate(robot.leg(leg).joint_names):
                for sign in (1.0, -1.0):
                    row = np.zeros(self.nv)
                    row[cols] = sign * jw[:, jj]
                    row[-1] = -self.tau_lim
                    rows.append(row)
                    rhs.append(-sign * float(held[jj]))
                self.torque_rows.append((name, k, jw[:, jj], float(held[jj])))
        self.a_eq, self.b_eq = a_eq, b_eq
        self.a_ub, self.b_ub = np.array(rows), np.array(rhs)

    def _cone(self, srf: Surface, f_ref: np.ndarray, scale: float):
        """(row on the force, the same row (for a bar's s), is-a-facet) of the octagonal pyramid inscribed in
        scale * mu/S_mu, a vertex along ``f_ref``'s tangential part (none: facets along t1, t2, as the spread's
        always were), and the unilateral row."""
        n = np.asarray(srf.normal, dtype=float)
        t1, t2 = srf.tangents
        ft = f_ref - (f_ref @ n) * n
        phase = (math.atan2(float(ft @ t2), float(ft @ t1)) if np.linalg.norm(ft) > 1e-9
                 else -math.pi / _FACETS)
        apothem = scale * srf.mu / self.s_mu * math.cos(math.pi / _FACETS)
        out = []
        for m in range(_FACETS):               # facet normals half a facet from the vertices: one vertex along ft
            a = phase + (m + 0.5) * 2.0 * math.pi / _FACETS
            r = math.cos(a) * t1 + math.sin(a) * t2 - apothem * n
            out.append((r, r, True))
        out.append((-n, -n, False))
        return out

    def forces(self, x: np.ndarray, reference: np.ndarray) -> np.ndarray:
        out = np.array(reference, dtype=float, copy=True)
        for k, leg in enumerate(self.legs):
            out[self.names.index(leg)] = x[3 * k:3 * k + 3]
        return out


def _solve(c, a_ub, b_ub, a_eq, b_eq, bounds):
    return linprog(c, A_ub=a_ub, b_ub=b_ub, A_eq=a_eq, b_eq=b_eq, bounds=bounds, method="highs")


def spread_forces(plan: Plan, kin: RobotKinematics, pose: Pose, contacts: Mapping[str, Surface]) -> np.ndarray:
    """Forces (L, 3) over every contacting leg that balance gravity with the least peak torque use:
    minimise t, then, at t <= 1.02 t*, the least total normal force (no needless squeeze)."""
    zero = np.zeros((len(plan.robot.leg_names), 3))
    prog = _Program(plan, kin, pose, contacts, zero, zero)
    bounds = [(None, None)] * (prog.nv - 1) + [(0.0, None)]
    cost = np.zeros(prog.nv)
    cost[-1] = 1.0
    first = _solve(cost, prog.a_ub, prog.b_ub, prog.a_eq, prog.b_eq, bounds)
    if first.status != 0:
        raise NoDistribution(f"no force distribution over {' '.join(prog.legs)} within the friction and torque "
                             f"limits ({first.message})")
    bounds[-1] = (0.0, 1.02 * first.x[-1] + 1e-9)
    second = _solve(prog.normals.sum(axis=0), prog.a_ub, prog.b_ub, prog.a_eq, prog.b_eq, bounds)
    return prog.forces(second.x if second.status == 0 else first.x, zero)


def press_forces(plan: Plan, kin: RobotKinematics, pose: Pose, contacts: Mapping[str, Surface], reference: np.ndarray,
                 torques: np.ndarray, pressed: Sequence[str], force_n: float, *, torque_tol_nm: float = 1e-3,
                 friction_tol_n: float = 1e-3) -> np.ndarray:
    """Forces (L, 3): ``reference`` (the forces carried now, zero on ``pressed``) changed as little as
    possible (least sum of |change|, N) so that each leg of ``pressed`` presses on its surface with
    ``force_n`` (its friction free within its cone), every contacting toe inside mu/S_mu and every
    joint within tau_max/S_tau. ``friction_tol_n``, ``torque_tol_nm``: the tolerances the checks allow
    (as silvia verify); the program uses half of each, so that the plan's own forces (on a limit to
    solver precision) stay feasible and its result passes the checks (a pyramid vertex lies 1.08 x
    its facets' tolerance out).

    ``torques``: the contact torques (L, 3) the bar toes keep (their end forces stay in their cones).
    Raises :class:`NoDistribution` naming the limit that binds: the friction use the stance toes
    would need (with the torques unlimited) or the torque use (within the friction limit).
    """
    names = list(plan.robot.leg_names)
    friction_tol_n, torque_tol_nm = 0.5 * friction_tol_n, 0.5 * torque_tol_nm
    prog = _Program(plan, kin, pose, contacts, reference, torques, friction_tol_n=friction_tol_n)
    a_eq, b_eq = _with_press(prog, contacts, pressed, force_n)
    nf, nx = 3 * len(prog.legs), prog.nv - 3 * len(prog.legs)       # forces; bars' s and t
    # least L1 change: variables [f, s, t, e], e >= |f - f_ref|
    ref = np.concatenate([reference[names.index(leg)] for leg in prog.legs]) if prog.legs else np.zeros(0)
    eye = np.eye(nf)
    a_ub = np.vstack([np.hstack([prog.a_ub, np.zeros((prog.a_ub.shape[0], nf))]),
                      np.hstack([eye, np.zeros((nf, nx)), -eye]),
                      np.hstack([-eye, np.zeros((nf, nx)), -eye])])
    b_ub = np.concatenate([prog.b_ub, ref, -ref])
    a_eq = np.hstack([a_eq, np.zeros((a_eq.shape[0], nf))])
    cost = np.concatenate([np.zeros(prog.nv), np.ones(nf)])
    t_max = 1.0 + torque_tol_nm / prog.tau_lim
    bounds = [(None, None)] * (prog.nv - 1) + [(0.0, t_max)] + [(0.0, None)] * nf
    res = _solve(cost, a_ub, b_ub, a_eq, b_eq, bounds)
    if res.status == 0:
        return prog.forces(res.x[:prog.nv], reference)
    raise NoDistribution(_why(plan, kin, pose, contacts, reference, torques, pressed, force_n, friction_tol_n))


def _with_press(prog: _Program, contacts: Mapping[str, Surface], pressed: Sequence[str],
                force_n: float) -> tuple[np.ndarray, np.ndarray]:
    rows, rhs = [prog.a_eq], [prog.b_eq]
    for leg in pressed:
        k = prog.legs.index(leg)
        row = np.zeros((1, prog.nv))
        row[0, 3 * k:3 * k + 3] = np.asarray(contacts[leg].normal, dtype=float)
        rows.append(row)
        rhs.append(np.array([force_n]))
    return np.vstack(rows), np.concatenate(rhs)


def _why(plan: Plan, kin: RobotKinematics, pose: Pose, contacts: Mapping[str, Surface], reference: np.ndarray,
         torques: np.ndarray, pressed: Sequence[str], force_n: float, friction_tol_n: float) -> str:
    """What the press would need: the least friction use with the torques unlimited (bisection on a
    common scale of the cones), and the least torque use within the friction limit; the largest
    press force that fits."""
    def feasible(scale: float, f_press: float, torque_free: bool) -> tuple[bool, np.ndarray | None, float]:
        prog = _Program(plan, kin, pose, contacts, reference, torques, friction_scale=scale,
                        friction_tol_n=friction_tol_n)
        a_eq, b_eq = _with_press(prog, contacts, pressed, f_press)
        cost = np.zeros(prog.nv)
        cost[-1] = 1.0
        bounds = [(None, None)] * (prog.nv - 1) + [(0.0, None)]
        res = _solve(cost, prog.a_ub, prog.b_ub, a_eq, b_eq, bounds)
        if res.status != 0:
            return False, None, math.inf
        ok = torque_free or res.x[-1] <= 1.0 + 1e-6
        return ok, prog.forces(res.x, reference), float(res.x[-1])

    parts = []
    ok, f_t, t_use = feasible(1.0, force_n, True)
    if ok and f_t is not None:            # the friction limit holds: the torques bind
        prog = _Program(plan, kin, pose, contacts, reference, torques)
        name = max(prog.torque_rows, key=lambda r: abs(float(r[2] @ f_t[prog.names.index(prog.legs[r[1]])]) + r[3]))[0]
        parts.append(f"{name} would need {t_use:.2f} of tau_max/S_tau (the least peak torque use within the friction "
                     f"limit)")
    else:
        lo, hi = 1.0, 4.0
        if feasible(hi, force_n, True)[0]:
            for _ in range(20):
                mid = 0.5 * (lo + hi)
                lo, hi = (lo, mid) if feasible(mid, force_n, True)[0] else (mid, hi)
            _, f_hi, _ = feasible(hi, force_n, True)
            uses = {leg: friction_use(f_hi[plan.robot.leg_names.index(leg)], contacts[leg])
                    for leg in contacts if leg not in pressed and f_hi is not None}
            worst = max(uses, key=uses.get) if uses else "?"
            parts.append(f"the stance toes would need {hi / plan.parameters.s_mu:.2f} of mu ({worst}: "
                         f"{uses.get(worst, math.nan):.2f}), above the plan's limit 1/S_mu = "
                         f"{1 / plan.parameters.s_mu:.2f}, even with the joint torques unlimited")
        else:
            parts.append("no distribution with every toe pressing on its surface balances the body, even with four "
                         "times the friction (4 x mu/S_mu) and the torques unlimited: the press alone would tip it")
    lo, hi = 0.0, force_n
    if feasible(1.0, 0.0, False)[0]:
        for _ in range(14):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if feasible(1.0, mid, False)[0] else (lo, mid)
        parts.append(f"at most {lo:.2f} N would fit")
    else:                                  # the reference itself is outside the program: a defect, say so
        parts.append("no press fits, not even 0 N: the forces carried now are outside the program's limits "
                     "(silvia.execution.distribution), which should not happen for a plan that silvia verify passes")
    return "; ".join(parts)
