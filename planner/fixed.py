"""Feasibility of one given contact sequence (for threshold studies and tests).

With the sequence fixed, every foot position is known: a leg stands at its initial position until
the round in which it moves, then at its goal. Forces are allowed only on the surface a foot
stands on and nowhere in the round it moves, so every complementarity product is zero by
construction and the problem left is a smooth NLP (equilibrium, friction, torque, kinematics,
step limits). This answers "is sequence X feasible at these safety factors?" far more reliably
than hoping a free multi-start run lands on X.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from planner.guess import initial_guess
from planner.problem import TransitionProblem
from planner.solve import StartResult, solve_start
from silvia.scenario import PlannerSettings

__all__ = ["fixed_sequence_bounds", "move_rounds", "solve_fixed_sequence"]


def move_rounds(problem: TransitionProblem, lifted: Sequence[Sequence[str]]) -> np.ndarray:
    """(N,) round in which each leg moves, from ``lifted`` per round (each leg exactly once)."""
    out = np.zeros(problem.N, dtype=int)
    for j, legs in enumerate(lifted, start=1):
        for leg in legs:
            i = problem.legs.index(leg)
            if out[i]:
                raise ValueError(f"leg {leg} moves twice in {list(map(list, lifted))}")
            out[i] = j
    missing = [leg for leg, r in zip(problem.legs, out) if r == 0]
    if missing:
        raise ValueError(f"legs {missing} never move in {list(map(list, lifted))}")
    if len(lifted) != problem.M:
        raise ValueError(f"{len(lifted)} rounds given, the problem has {problem.M}")
    return out


def fixed_sequence_bounds(problem: TransitionProblem, settings: PlannerSettings, mr: np.ndarray, *,
                          relax: frozenset[str] = frozenset()) -> tuple[np.ndarray, ...]:
    """(lbx, ubx, lbg, ubg) that impose the sequence given as move rounds ``mr`` (N,)."""
    sc = problem.scenario
    lbx, ubx, lbg, ubg = problem.bounds(settings, relax=relax)
    ix = problem.var.index
    names = [s.name for s in problem.surfaces]
    for i, leg in enumerate(problem.legs):
        p0, pg = np.array(sc.initial_feet[leg].p), np.array(sc.goal_feet[leg].p)
        for j in range(1, problem.M + 1):
            p = p0 if j < mr[i] else pg
            lbx[ix["p"][j - 1, i]] = p
            ubx[ix["p"][j - 1, i]] = p
            allowed = None if j == mr[i] else (sc.initial_feet[leg].surface if j < mr[i] else sc.goal_feet[leg].surface)
            for s, name in enumerate(names):
                if name != allowed:
                    lbx[ix["F"][j, i, s]] = 0.0
                    ubx[ix["F"][j, i, s]] = 0.0
    return lbx, ubx, lbg, ubg


def solve_fixed_sequence(problem: TransitionProblem, settings: PlannerSettings,
                         lifted: Sequence[Sequence[str]], *, retries: int = 2) -> StartResult:
    """Solve with the sequence ``lifted`` (legs moving in each round) imposed through bounds;
    ``retries`` more attempts from perturbed guesses before the sequence is called infeasible."""
    if settings.switchability and problem.M >= 3:
        raise ValueError("fixed-sequence checks load every standing leg, which switchability forbids for M >= 3; "
                         "turn switchability off for this check")
    mr = move_rounds(problem, lifted)
    bounds = fixed_sequence_bounds(problem, settings, mr)
    def attempt(k: int) -> StartResult:
        x0 = np.clip(initial_guess(problem, settings, 1 + k, mr, jitter=k > 0), bounds[0], bounds[1])
        return solve_start(problem, settings, 1 + k, x0=x0, bounds=bounds, stages=[(1.0, 0.0)], polish=False)

    res = attempt(0)
    for k in range(1, 1 + retries):  # IPOPT is local: a failure from one guess proves little
        if res.success:
            break
        res = attempt(k)
    return res
