"""The best cost of one imposed contact sequence, split into its terms (for the sequence map).

`silvia sweep` says which sequence wins where; this says why. For a sequence given as the legs
that move in each round it solves the smooth NLP with those contacts imposed (as
:mod:`planner.fixed` does) and returns the weighted cost terms, how much of the torque and
friction limits the plan uses, and how hard the wall toes squeeze (their summed normal force).
Unlike :func:`planner.fixed.solve_fixed_sequence` a leg may move in several rounds ("4-4": a leg
that is unloaded in rounds 1 and 2 may step in both): the toe is then free, and unloaded, in every
move round but its last, and at its goal from its last move on.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from planner.fixed import pin_toe, run_stages
from planner.guess import initial_guess
from planner.problem import TransitionProblem
from planner.results import to_candidate
from silvia.scenario import PlannerSettings

__all__ = ["SequenceCost", "multi_move_bounds", "sequence_cost"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SequenceCost:
    """One imposed sequence at one (S_mu, S_tau); costs already multiplied by their weights."""

    feasible: bool
    status: str
    cost: float = float("nan")
    terms: dict[str, float] | None = None  # weighted: body_step, rotation_step, foot_step, force_l1, ...
    torque_use: float = float("nan")  # max |tau| / (tau_max/S_tau)
    friction_use: float = float("nan")  # max |f_t| / ((mu/S_mu) f_n)
    wall_normal: float = float("nan")  # largest summed wall normal force of a round, units of m·g
    found: str = ""  # the sequence name read off the solution (what actually moved)
    iterations: int = 0
    force_rounds: tuple[float, ...] = ()  # per round 0..M: sum of F_n + |F_t| over the toes, units of m·g
    torque_rounds: tuple[float, ...] = ()  # per round 0..M: max |tau| / (tau_max/S_tau) over the legs
    com_last: tuple[float, float, float] = (float("nan"),) * 3  # m, the body's last position


def multi_move_bounds(problem: TransitionProblem, settings: PlannerSettings,
                      lifted: Sequence[Sequence[str]]) -> tuple[tuple[np.ndarray, ...], np.ndarray]:
    """Bounds imposing ``lifted`` (legs moving per round, a leg may appear in several rounds) and
    the (N,) round of each leg's last move (for the initial guess)."""
    if len(lifted) != problem.M:
        raise ValueError(f"{len(lifted)} rounds given, the problem has {problem.M}")
    sc = problem.scenario
    moves = {leg: [j for j, r in enumerate(lifted, start=1) if leg in r] for leg in problem.legs}
    missing = [leg for leg, m in moves.items() if not m]
    if missing:
        raise ValueError(f"legs {missing} never move in {list(map(list, lifted))}")
    lbx, ubx, lbg, ubg = problem.bounds(settings)
    F = problem.var.index["F"]
    for i, leg in enumerate(problem.legs):
        p0, pg = np.array(sc.initial_feet[leg].p), np.array(sc.goal_feet[leg].p)
        first, last = moves[leg][0], moves[leg][-1]
        for j in range(1, problem.M + 1):
            if j < first:
                pin_toe(problem, lbx, ubx, j, i, p0, sc.initial_feet[leg].surface)
            elif j > last:
                pin_toe(problem, lbx, ubx, j, i, pg, sc.goal_feet[leg].surface)
            elif j == last:
                pin_toe(problem, lbx, ubx, j, i, pg, None)
            else:  # an earlier move of a leg that moves again: toe free, no load
                lbx[F[j, i]] = 0.0
                ubx[F[j, i]] = 0.0
    return (lbx, ubx, lbg, ubg), np.array([moves[leg][-1] for leg in problem.legs])


def sequence_cost(problem: TransitionProblem, settings: PlannerSettings, lifted: Sequence[Sequence[str]], *,
                  retries: int = 2) -> SequenceCost:
    """Solve ``lifted`` imposed (from the deterministic guess, then ``retries`` perturbed ones)
    and report its cost terms; infeasible means no attempt converged (local search, no proof)."""
    bounds, mr = multi_move_bounds(problem, settings, lifted)
    res = None
    for k in range(1 + retries):
        x0 = np.clip(initial_guess(problem, settings, 1 + k, mr, jitter=k > 0), bounds[0], bounds[1])
        res = run_stages(problem, settings, 1 + k, x0, bounds, [(1.0, 0.0)], kind="smooth")
        if res.success:
            break
    assert res is not None
    if not res.success:
        return SequenceCost(False, res.status, iterations=res.iterations)
    cand = to_candidate(problem, settings, res)
    w = settings.weights
    weight = {"terminal": w.terminal, "body_step": w.body_step, "rotation_step": w.rotation_step,
              "foot_step": w.foot_step, "force_l1": w.force_l1, "force_l2": w.force_l2}
    terms = {k: float(v) * weight[k] for k, v in cand.cost_terms.items()}
    mg = problem.robot.weight
    walls = [s for s, surf in enumerate(problem.surfaces) if abs(float(surf.normal[2])) < 0.5]
    wall_normal = float(np.max(cand.f_contact[:, :, walls, 2].sum(axis=(1, 2)))) / mg if walls else 0.0
    Fc = cand.f_contact / mg
    force_rounds = tuple(float(np.sum(Fc[j, ..., 2] + np.hypot(Fc[j, ..., 0], Fc[j, ..., 1])))
                         for j in range(problem.M + 1))
    return SequenceCost(True, res.status, cand.cost, terms, cand.max_torque_use, cand.max_friction_use,
                        wall_normal, cand.sequence.name, res.iterations, force_rounds,
                        _torque_rounds(problem, settings, cand), tuple(float(v) for v in cand.com[-1]))


def _torque_rounds(problem: TransitionProblem, settings: PlannerSettings, cand) -> tuple[float, ...]:  # type: ignore[no-untyped-def]
    """Per round, the largest joint torque of a loaded leg as a fraction of tau_max/S_tau."""
    lim = problem.robot.tau_max / settings.s_tau
    out = []
    for j in range(problem.M + 1):
        worst = 0.0
        for i, leg in enumerate(problem.legs):
            if cand.sequence.surfaces[j][i] is None:
                continue
            q = cand.q[j, i, : problem.nq[i]]
            jac = problem.kin.jacobian_world(leg, cand.rpy[j], q)
            worst = max(worst, float(np.max(np.abs(jac.T @ cand.f[j, i]))) / lim)
        out.append(worst)
    return tuple(out)
