"""Plan a transition: several starts, distinct local minima, a diagnosis when none converges.

Every start that converges (:mod:`planner.homotopy`) is reduced to its contact sequence
(:mod:`planner.results`); distinct sequences are returned best first. When no start converges,
:mod:`planner.diagnose` finds which constraint family stopped it.
"""

from __future__ import annotations

import time

from planner.diagnose import diagnose_infeasible
from planner.homotopy import run_starts, solve_start
from planner.problem import ProblemStructure, TransitionProblem, build_problem, fits
from planner.results import Candidate, PlanResult, StartResult, to_candidate
from silvia.scenario import Scenario

__all__ = ["Candidate", "PlanResult", "StartResult", "plan_transition", "run_starts", "solve_start", "to_candidate"]


def plan_transition(scenario: Scenario, *, workers: int | None = None, diagnose: bool = True,
                    problem: TransitionProblem | None = None) -> PlanResult:
    """Plan with the scenario's settings. Returns every distinct sequence found, best first."""
    settings = scenario.planner
    structure = ProblemStructure.from_settings(settings)
    t0 = time.perf_counter()
    if problem is None or not fits(problem, scenario):
        problem = build_problem(scenario, structure)
        problem.prepare()
    build_time = time.perf_counter() - t0
    t1 = time.perf_counter()
    results = run_starts(problem, settings, list(range(settings.starts)), workers=workers)
    candidates = [to_candidate(problem, settings, r) for r in results if r.success]
    candidates.sort(key=lambda c: c.cost)
    distinct: dict[tuple[tuple[str, ...], ...], Candidate] = {}
    for c in candidates:
        distinct.setdefault(c.sequence.lifted, c)
    out = PlanResult("solved" if distinct else "infeasible", list(distinct.values()), results, settings,
                     structure, 0.0, build_time)
    if not distinct and diagnose:
        out.diagnosis = diagnose_infeasible(problem, settings, workers=workers)
    out.solve_time_s = time.perf_counter() - t1
    return out
