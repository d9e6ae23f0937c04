"""Feasibility of one given contact sequence (for threshold studies and tests).

With the sequence fixed, every foot position is known: a leg stands at its initial position until
the round in which it moves, then at its goal. Forces are allowed only on the surface a foot
stands on and nowhere in the round it moves, so every complementarity product is zero by
construction and the problem left is a smooth NLP (equilibrium, friction, torque, kinematics,
step limits). This answers "is sequence X feasible at these safety factors?" far more reliably
than hoping a free multi-start run lands on X.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence

import numpy as np

from planner.guess import initial_guess
from planner.problem import ProblemStructure, TransitionProblem, build_problem
from planner.results import FAMILIES, Diagnosis, PlanResult, StartResult, to_candidate
from planner.screen import load_pattern, step_fraction
from silvia.scenario import PlannerSettings, Scenario

__all__ = ["base_cycle", "fixed_sequence_bounds", "move_rounds", "move_rounds_start", "parse_sequence", "plan_sequence",
           "run_stages", "solve_fixed_sequence", "solve_move_rounds"]

log = logging.getLogger(__name__)


def run_stages(problem: TransitionProblem, settings: PlannerSettings, start: int, x0: np.ndarray,
               bounds: tuple[np.ndarray, ...], stages: list[tuple[float, float]], *,
               check_goal: bool = True, kind: str = "homotopy") -> StartResult:
    """IPOPT once per (sigma, rho) stage, each warm-started from the last, stopping at the first
    penalised stage that is complementary; then the complementarity (and, optionally, goal) check.
    A smooth solve with the contacts imposed is the one-stage case [(1, 0)]."""
    t0 = time.perf_counter()
    iters, status, x, P = 0, "not run", np.clip(x0, bounds[0], bounds[1]), None
    for sigma, rho in stages:
        P = problem.parameters(settings, sigma, rho)
        out = problem.solve_nlp(x, P, bounds, kind=kind)
        iters += out.iterations
        status = out.status
        if not out.ok:
            log.debug("start %d: stage sigma=%g rho=%g ended with %s", start, sigma, rho, status)
            return StartResult(start, False, status, iters, time.perf_counter() - t0, None, (sigma, rho))
        x = problem.landing_terms.canonical(problem, settings, out.x)  # its least products (planner.landing)
        if rho > 0 and problem.max_complementarity(x, P) <= settings.complementarity.tolerance:
            break  # complementary already: larger penalties would only cost iterations
    worst = problem.max_complementarity(x, P)
    if worst > settings.complementarity.tolerance:
        return StartResult(start, False, f"complementarity not reached ({worst:.2e})", iters,
                           time.perf_counter() - t0, None)
    if check_goal:
        miss = problem.goal_error(x)
        if miss > settings.goal_tolerance:
            return StartResult(start, False, f"goal not reached ({miss * 1000:.1f} mm off)", iters,
                               time.perf_counter() - t0, None)
    return StartResult(start, True, status, iters, time.perf_counter() - t0, x)


def base_cycle(lifted: Sequence[Sequence[str]]) -> tuple[list[list[str]], int]:
    """(base, k): ``lifted`` is its first M/k rounds repeated k times (k = 1: no repeat). A
    sequence in which a leg moves more than once is imposable when it repeats a cycle that moves
    every leg once: each move then covers 1/k of the leg's way to its goal (the guesses' walking
    cycles, :func:`planner.screen.step_fraction`), e.g. ground-walk-tripod's 3-3-3-3."""
    rounds = [sorted(r) for r in lifted]
    m = len(rounds)
    for period in range(1, m + 1):
        if m % period == 0 and all(rounds[j] == rounds[j % period] for j in range(m)):
            return [list(r) for r in lifted[:period]], m // period
    return [list(r) for r in lifted], 1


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
                          relax: frozenset[str] = frozenset(), loaded: np.ndarray | None = None,
                          steps: int = 1) -> tuple[np.ndarray, ...]:
    """(lbx, ubx, lbg, ubg) that impose the sequence given as move rounds ``mr`` (N,); ``loaded``
    (M+1, N) bool, when given, also fixes to zero the force of a leg in the rounds it marks False
    (a guess consistent with switchability, :func:`planner.screen.load_pattern`)."""
    sc = problem.scenario
    lbx, ubx, lbg, ubg = problem.bounds(settings, relax=relax)
    frac, moving = step_fraction(mr, problem.M, steps)  # steps > 1: mr is a base-cycle round, repeated
    for i, leg in enumerate(problem.legs):
        p0, pg = np.array(sc.initial_feet[leg].p), np.array(sc.goal_feet[leg].p)
        s0, sg = sc.initial_feet[leg].surface, sc.goal_feet[leg].surface
        for j in range(1, problem.M + 1):
            f = frac[j, i]
            p = p0 + f * (pg - p0)
            allowed = None if moving[j, i] else (s0 if f == 0 or (f < 1 and s0 == sg) else sg if f == 1 else None)
            if loaded is not None and not loaded[j, i]:
                allowed = None
            pin_toe(problem, lbx, ubx, j, i, p, allowed)
    problem.landing_terms.freeze(lbx, ubx)  # each leg moves once: the landing memory has nothing to do
    return lbx, ubx, lbg, ubg


def pin_toe(problem: TransitionProblem, lbx: np.ndarray, ubx: np.ndarray, j: int, i: int, p: np.ndarray,
            allowed: str | None) -> None:
    """Pin leg ``i``'s toe of round ``j`` at ``p`` and let it load only the surface ``allowed``
    (None: no surface, the leg swings). Every imposed-sequence solve builds its bounds from this."""
    ix = problem.var.index
    lbx[ix["p"][j - 1, i]] = p
    ubx[ix["p"][j - 1, i]] = p
    for s, surface in enumerate(problem.surfaces):
        if surface.name != allowed:
            lbx[ix["F"][j, i, s]] = 0.0
            ubx[ix["F"][j, i, s]] = 0.0


def solve_fixed_sequence(problem: TransitionProblem, settings: PlannerSettings,
                         lifted: Sequence[Sequence[str]], *, retries: int = 2,
                         relax: frozenset[str] = frozenset()) -> StartResult:
    """Solve with the sequence ``lifted`` (legs moving in each round) imposed through bounds;
    ``retries`` more attempts from perturbed guesses before the sequence is called infeasible."""
    base, steps = base_cycle(lifted)
    if len(lifted) != problem.M:
        raise ValueError(f"{len(lifted)} rounds given, the problem has {problem.M}")
    # a repeated cycle: move rounds of its first cycle, each leg moving 1/steps of the way per cycle
    mr = move_rounds(problem, base) if steps == 1 else _cycle_move_rounds(problem, base)
    # with switchability for M >= 3 a standing leg could stay loaded in consecutive rounds: impose the
    # alternating loads of the screened guesses (a leg loaded only an odd number of rounds from its move)
    loaded = (load_pattern(mr, problem.M, alternate=True, steps=steps)
              if settings.switchability and problem.M >= 3 else None)
    res = solve_move_rounds(problem, settings, mr, 1, jitter=False, relax=relax, loaded=loaded, steps=steps)
    for k in range(1, 1 + retries):  # IPOPT is local: a failure from one guess proves little
        if res.success:
            break
        res = solve_move_rounds(problem, settings, mr, 1 + k, jitter=True, relax=relax, loaded=loaded, steps=steps)
    return res


def _cycle_move_rounds(problem: TransitionProblem, base: Sequence[Sequence[str]]) -> np.ndarray:
    """(N,) round of the base cycle (1..len(base)) in which each leg moves (each exactly once)."""
    out = np.zeros(problem.N, dtype=int)
    for j, legs in enumerate(base, start=1):
        for leg in legs:
            out[problem.legs.index(leg)] = j
    missing = [leg for leg, r in zip(problem.legs, out) if r == 0]
    if missing:
        raise ValueError(f"legs {missing} never move in the repeated cycle {list(map(list, base))}")
    return out


def solve_move_rounds(problem: TransitionProblem, settings: PlannerSettings, mr: np.ndarray, start: int, *,
                      jitter: bool, relax: frozenset[str] = frozenset(), quick: bool = False,
                      loaded: np.ndarray | None = None, steps: int = 1) -> StartResult:
    """One smooth solve of the sequence ``mr`` (round in which each leg moves), contacts imposed
    (``quick``: with the presolve's iteration cap; ``loaded``: see :func:`fixed_sequence_bounds`)."""
    x0, bounds = move_rounds_start(problem, settings, mr, start, jitter=jitter, relax=relax, loaded=loaded, steps=steps)
    return run_stages(problem, settings, start, x0, bounds, [(1.0, 0.0)], kind="quick" if quick else "smooth")


def move_rounds_start(problem: TransitionProblem, settings: PlannerSettings, mr: np.ndarray, start: int, *,
                      jitter: bool, relax: frozenset[str] = frozenset(), loaded: np.ndarray | None = None,
                      steps: int = 1) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
    """(x0, bounds) of :func:`solve_move_rounds`: start ``start``'s guess for the sequence ``mr``,
    clipped into the bounds that impose its contacts (also what scripts/fatrop_stage.py solves)."""
    bounds = fixed_sequence_bounds(problem, settings, mr, relax=relax, loaded=loaded, steps=steps)
    x0 = np.clip(initial_guess(problem, settings, start, mr, jitter=jitter, loaded=loaded, steps=steps), bounds[0], bounds[1])
    return x0, bounds


def parse_sequence(text: str, legs: Sequence[str]) -> list[list[str]]:
    """``"LF LR RM / LM RF RR"`` -> [["LF", "LR", "RM"], ["LM", "RF", "RR"]] (rounds split by / or |)."""
    rounds = [r.replace(",", " ").split() for r in text.replace("|", "/").split("/")]
    for r in rounds:
        unknown = [x for x in r if x not in legs]
        if unknown:
            raise ValueError(f"unknown leg(s) {unknown} in sequence {text!r}; legs are {list(legs)}")
    base, k = base_cycle(rounds)  # a cycle repeated k times: each leg moves k times, 1/k of the way
    seen = [x for r in base for x in r]
    twice = sorted({x for x in seen if seen.count(x) > 1})
    missing = [x for x in legs if x not in seen]
    if twice or missing or any(not r for r in rounds):
        raise ValueError(f"sequence {text!r}: every leg must move in exactly one round and every round must move "
                         f"a leg (moves twice: {twice or 'none'}, never moves: {missing or 'none'}), or the sequence "
                         "must repeat such a cycle (each leg then moves 1/k of its way per cycle, e.g. "
                         "'LF LR RM / LM RF RR / LF LR RM / LM RF RR'); write the legs of each round, rounds separated "
                         "by '/', e.g. 'LF LR RM / LM RF RR'")
    return rounds


def plan_sequence(scenario: Scenario, lifted: Sequence[Sequence[str]]) -> PlanResult:
    """Plan with the contact sequence given (the rounds follow from it): a PlanResult like
    :func:`planner.solve.plan_transition`'s, with one candidate or a diagnosis."""
    t0 = time.perf_counter()
    sc = scenario.with_settings(rounds=len(lifted), starts=1)
    structure = ProblemStructure.from_settings(sc.planner)
    problem = build_problem(sc, structure)
    problem.solver(kind="smooth")
    build = time.perf_counter() - t0
    t1 = time.perf_counter()
    res = solve_fixed_sequence(problem, sc.planner, lifted)
    cands = [to_candidate(problem, sc.planner, res)] if res.success else []
    out = PlanResult("solved" if cands else "infeasible", cands, [res], sc.planner, structure, 0.0, build)
    if not cands:
        blocking = [fam for fam in FAMILIES
                    if solve_fixed_sequence(problem, sc.planner, lifted, retries=0, relax=frozenset({fam})).success]
        names = " / ".join(" ".join(r) for r in lifted)
        out.diagnosis = Diagnosis(blocking, {}, False,
                                  f"sequence {names} is infeasible here" + (
                                      f"; relaxing the {' or the '.join(blocking)} limit alone makes it feasible"
                                      if blocking else "; relaxing torque, friction or reach alone does not help"))
    out.solve_time_s = time.perf_counter() - t1
    return out
