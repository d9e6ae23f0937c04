"""Why is a task infeasible? Relax one constraint family at a time and see which one frees it.

Called only when every start failed. For each family (torque, friction, reach) the problem is
solved again from a few starts with that family's limit loosened a thousandfold; a family whose
relaxation yields a plan is named, with how far the relaxed plan exceeds the real limit.
"""

from __future__ import annotations

from planner.homotopy import run_starts
from planner.problem import TransitionProblem
from planner.results import FAMILIES, Candidate, Diagnosis, to_candidate
from silvia.scenario import PlannerSettings

__all__ = ["Diagnosis", "FAMILIES", "diagnose_infeasible"]


def _use_of(family: str, cand: Candidate, torque_model: str) -> float:
    if family == "torque":
        return cand.max_torque_use if torque_model == "full" else cand.max_force_bound_use
    if family == "friction":
        return cand.max_friction_use
    return float("nan")


def diagnose_infeasible(problem: TransitionProblem, settings: PlannerSettings, *, workers: int | None = None,
                        starts: int = 2) -> Diagnosis:
    ks = list(range(min(starts, settings.starts)))
    blocking, needs = [], {}
    limit_name = {"torque": "joint torque limit" if problem.structure.torque_model == "full"
                  else "force bound tau_max/(S_tau·max||J^T||)", "friction": "friction cone",
                  "reach": "reach (joint limits / reach radius)"}
    for fam in FAMILIES:
        res = [r for r in run_starts(problem, settings, ks, relax=frozenset({fam}), workers=workers) if r.success]
        if res:
            blocking.append(fam)
            best = min((to_candidate(problem, settings, r) for r in res), key=lambda c: c.cost)
            needs[fam] = _use_of(fam, best, problem.structure.torque_model)
    if blocking:
        parts = []
        for fam in blocking:
            use = needs.get(fam, float("nan"))
            tail = f"; the plan found without it needs {use:.2f}x that limit" if use == use else ""
            parts.append(f"the {limit_name[fam]} (relaxing it alone makes the task feasible{tail})")
        return Diagnosis(blocking, needs, False, "stopped by " + "; or by ".join(parts))
    res = [r for r in run_starts(problem, settings, ks, relax=frozenset(FAMILIES), workers=workers) if r.success]
    if res:
        return Diagnosis(list(FAMILIES), {}, True,
                         "no single family is to blame: only relaxing torque, friction and reach together "
                         "yields a plan")
    return Diagnosis([], {}, False,
                     "still infeasible with torque, friction and reach relaxed: check the step limits, "
                     "the number of rounds (--rounds) and whether the goal can be reached at all")
