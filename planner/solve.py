"""Plan a transition: several starts, distinct local minima, a diagnosis when none converges.

Every start that converges (:mod:`planner.homotopy`) is reduced to its contact sequence
(:mod:`planner.results`); distinct sequences are returned best first. When no start converges,
:mod:`planner.diagnose` finds which constraint family stopped it.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from planner.diagnose import diagnose_infeasible
from planner.homotopy import run_starts, solve_start
from planner.problem import ProblemStructure, TransitionProblem, build_problem, fits
from planner.results import Candidate, PlanResult, StartResult, to_candidate
from silvia.scenario import Scenario

__all__ = ["Candidate", "PlanResult", "Progress", "StartResult", "plan_transition", "run_starts", "solve_start",
           "to_candidate"]


@dataclass(frozen=True)
class Progress:
    """What a long solve reports as it goes (``plan_transition(progress=...)``)."""

    done: int
    total: int
    converged: int
    best_cost: float | None  # lowest cost among converged starts so far


def plan_transition(scenario: Scenario, *, workers: int | None = None, diagnose: bool = True,
                    problem: TransitionProblem | None = None,
                    progress: Callable[[Progress], None] | None = None,
                    warm_start: PlanResult | None = None,
                    presolved: dict[int, np.ndarray] | None = None) -> PlanResult:
    """Plan with the scenario's settings. Returns every distinct sequence found, best first.

    ``warm_start``: a result of the same task and problem structure under other limits (what a
    sweep over S_mu or S_tau, or the daemon re-planning, has at hand): each start first tries
    its previous solution as a presolved point (docs/planner.md has the measured gain).
    ``presolved``: start -> a point of this problem to try first in the same way (e.g. a solution
    of one round fewer with a round inserted, :mod:`planner.rounds`); it overrides ``warm_start``."""
    settings = scenario.planner
    structure = ProblemStructure.from_settings(settings)
    t0 = time.perf_counter()
    if problem is None or not fits(problem, scenario):
        problem = build_problem(scenario, structure)
        problem.prepare()
    build_time = time.perf_counter() - t0
    t1 = time.perf_counter()
    tally: dict[str, Any] = {"done": 0, "ok": 0, "best": None}

    def report(res: StartResult) -> None:
        tally["done"] += 1
        if res.success and res.x is not None:
            tally["ok"] += 1
            cost = float(problem.evaluate(res.x, problem.parameters(settings, 1.0, 0.0))["cost"])
            tally["best"] = cost if tally["best"] is None else min(tally["best"], cost)
        progress(Progress(tally["done"], settings.starts, tally["ok"], tally["best"]))  # type: ignore[misc]

    previous = ({r.start: r.x for r in warm_start.starts if r.success and r.x is not None}
                if warm_start is not None and warm_start.structure == structure else None)
    if presolved is not None:
        previous = {**(previous or {}), **presolved}
    results = run_starts(problem, settings, list(range(settings.starts)), workers=workers,
                         on_result=report if progress is not None else None, previous=previous,
                         candidates=True)
    candidates = [r.candidate if r.candidate is not None else to_candidate(problem, settings, r)
                  for r in results if r.success]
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
