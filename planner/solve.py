"""Solve the transition NLP: relaxation homotopy per start, several starts, distinct minima.

Per start: the start's guessed sequence is first solved with its contacts fixed (planner.fixed);
if that is feasible, its solution is the starting point and the homotopy begins at a penalty that
keeps it complementary. Otherwise: a first stage without complementarity (the warm start), then the complementarity
schedule of the settings (by default a penalty rho·sum(F·d) with rho growing tenfold per stage;
optionally the Scholtes relaxation F·d <= sigma), each stage warm-started from the previous primal
solution. The solver is built once; rho and sigma are parameters. A start counts as converged only
if its largest complementarity product is below the schedule's tolerance. Starts run in
separate processes (fork: the children inherit the built solver). Every start that converges is
reduced to its contact sequence; distinct sequences are returned best first. When no start
converges, :mod:`planner.diagnose` finds which constraint family stopped it.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import os
import time
from concurrent.futures import ProcessPoolExecutor
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from planner.guess import initial_guess, start_move_rounds
from planner.problem import ProblemStructure, TransitionProblem, build_problem
from planner.sequence import ContactSequence, contact_sequence
from silvia.errors import KinematicsError
from silvia.scenario import PlannerSettings, Scenario

__all__ = ["Candidate", "PlanResult", "Progress", "StartResult", "plan_transition", "solve_start"]

log = logging.getLogger(__name__)

_OK = {"Solve_Succeeded", "Solved_To_Acceptable_Level"}


@dataclass
class StartResult:
    start: int
    success: bool
    status: str  # IPOPT return status of the last stage run
    iterations: int  # summed over the homotopy stages
    time_s: float
    x: np.ndarray | None = None
    failed_stage: tuple[float, float] | None = None  # (sigma, rho) of the stage that failed


@dataclass
class Candidate:
    """A converged start, reduced to physical quantities (SI) and its contact sequence."""

    start: int
    sequence: ContactSequence
    cost: float
    cost_terms: dict[str, float]
    iterations: int
    com: np.ndarray  # (M+1, 3) m
    rpy: np.ndarray  # (M+1, 3) rad
    p: np.ndarray  # (M+1, N, 3) m
    f: np.ndarray  # (M+1, N, 3) N, world frame
    f_contact: np.ndarray  # (M+1, N, S, 3) N, per surface, contact frame (t1, t2, n)
    q: np.ndarray  # (M+1, N, n) rad
    max_friction_use: float  # max |f_t| / ((mu/S_mu) f_n) over loaded feet
    max_torque_use: float  # max |tau| / (tau_max/S_tau), exact Jacobian
    max_force_bound_use: float  # max |f|_inf / (tau_max/(S_tau max||J^T||))


@dataclass
class PlanResult:
    status: str  # "solved" | "infeasible"
    candidates: list[Candidate]  # distinct sequences, best first
    starts: list[StartResult]
    settings: PlannerSettings
    structure: ProblemStructure
    solve_time_s: float
    build_time_s: float
    diagnosis: Any = None  # planner.diagnose.Diagnosis when infeasible

    @property
    def best(self) -> Candidate | None:
        return self.candidates[0] if self.candidates else None


def solve_start(problem: TransitionProblem, settings: PlannerSettings, start: int, *,
                relax: frozenset[str] = frozenset(), x0: np.ndarray | None = None,
                bounds: tuple[np.ndarray, ...] | None = None,
                stages: list[tuple[float, float]] | None = None, polish: bool = True) -> StartResult:
    """Run the complementarity homotopy from one initial guess, then polish its contact mode.

    ``bounds`` and ``stages`` replace the settings' bounds and (sigma, rho) schedule (used by
    :mod:`planner.fixed`).
    """
    t0 = time.perf_counter()
    solver = problem.solver()
    lbx, ubx, lbg, ubg = bounds if bounds is not None else problem.bounds(settings, relax=relax)
    iters, status = 0, "not run"
    if x0 is None:
        x0, pre_iters, informed = _sequence_informed_guess(problem, settings, start, relax)
        iters += pre_iters
        if informed and stages is None:
            stages = _after_presolve(settings)
    x = np.clip(x0, lbx, ubx)
    for sigma, rho in stages if stages is not None else settings.complementarity.stages():
        P = problem.parameters(settings, sigma, rho)
        sol = solver(x0=x, p=P, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        stats = solver.stats()
        iters += int(stats.get("iter_count", 0))
        status = str(stats.get("return_status", "unknown"))
        if status not in _OK:
            log.debug("start %d: stage sigma=%g rho=%g ended with %s", start, sigma, rho, status)
            return StartResult(start, False, status, iters, time.perf_counter() - t0, None, (sigma, rho))
        x = np.asarray(sol["x"]).ravel()
        if rho > 0 and problem.max_complementarity(x, P) <= settings.complementarity.tolerance:
            break  # complementary already: larger penalties would only cost iterations
    worst = problem.max_complementarity(x, P)
    if worst > settings.complementarity.tolerance:
        return StartResult(start, False, f"complementarity not reached ({worst:.2e})", iters,
                           time.perf_counter() - t0, None)
    if polish:
        x, n, status = _polish(problem, settings, x, relax)
        iters += n
        if x is None:
            return StartResult(start, False, f"polish failed: {status}", iters, time.perf_counter() - t0, None)
    miss = problem.goal_error(x)
    if miss > settings.goal_tolerance:
        return StartResult(start, False, f"goal not reached ({miss * 1000:.1f} mm off)", iters,
                           time.perf_counter() - t0, None)
    return StartResult(start, True, status, iters, time.perf_counter() - t0, x)


def _sequence_informed_guess(problem: TransitionProblem, settings: PlannerSettings, start: int,
                             relax: frozenset[str]) -> tuple[np.ndarray, int, bool]:
    """Start k's guess; when its guessed sequence is feasible with the contacts fixed (a smooth NLP,
    about 20 iterations), that feasible point instead. Returns (x0, iterations, informed)."""
    from planner.fixed import solve_move_rounds

    mr = start_move_rounds(problem, settings, start)
    if mr is None:
        return initial_guess(problem, settings, start), 0, False
    pre = solve_move_rounds(problem, settings, mr, start, jitter=False, relax=relax)
    if pre.success and pre.x is not None:
        return pre.x, pre.iterations, True
    return initial_guess(problem, settings, start), pre.iterations, False


def _polish(problem: TransitionProblem, settings: PlannerSettings, x: np.ndarray,
            relax: frozenset[str]) -> tuple[np.ndarray | None, int, str]:
    """Fix the contact mode the homotopy found and solve once more without complementarity, so that
    unloaded feet carry exactly no force and loaded feet sit exactly on their surface, unmoved."""
    v = problem.unpack(x)
    loaded = v["F"][..., 2] > settings.force_threshold  # (M+1, N, S)
    lbx, ubx, lbg, ubg = problem.polish_bounds(settings, loaded, relax=relax)
    solver = problem.solver()
    sol = solver(x0=np.clip(x, lbx, ubx), p=problem.parameters(settings, 1.0, 0.0), lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    stats = solver.stats()
    status = str(stats.get("return_status", "unknown"))
    if status not in _OK:
        return None, int(stats.get("iter_count", 0)), status
    return np.asarray(sol["x"]).ravel(), int(stats.get("iter_count", 0)), status


def _after_presolve(settings: PlannerSettings) -> list[tuple[float, float]]:
    """From a complementary feasible point, skip the stages that would relax complementarity away."""
    stages = settings.complementarity.stages()
    if settings.complementarity.method == "penalty":
        kept = [st for st in stages if st[1] >= 10 * settings.complementarity.start]
        return kept or stages[-1:]
    return stages[-2:]


def to_candidate(problem: TransitionProblem, settings: PlannerSettings, res: StartResult) -> Candidate:
    """Physical quantities of a converged start; unloaded feet get exactly zero force."""
    if res.x is None:
        raise ValueError(f"start {res.start} did not converge ({res.status}); it has no solution to export")
    sc, robot = problem.scenario, problem.robot
    v = problem.unpack(res.x)
    M, N = problem.M, problem.N
    mg = robot.weight
    com = np.vstack([np.array(sc.initial_com)[None], v["com"]])
    rpy = np.vstack([np.array(sc.initial_rpy)[None], v["rpy"]])
    p = np.concatenate([np.array([sc.initial_feet[leg].p for leg in problem.legs])[None], v["p"]], axis=0)
    Fc = v["F"].copy()  # (M+1, N, S, 3), units of m·g
    names = [s.name for s in problem.surfaces]
    seq = contact_sequence(problem.legs, names, p, Fc[..., 2], force_threshold=settings.force_threshold,
                           move_threshold=settings.move_threshold)
    for j in range(M + 1):
        for i in range(N):
            keep = seq.surfaces[j][i]
            for s, name in enumerate(names):
                if name != keep:
                    Fc[j, i, s] = 0.0
    Fc *= mg
    f = np.einsum("sab,jisb->jia", np.stack([s.rotation for s in problem.surfaces]), Fc)
    if "q" in v:
        q = v["q"].copy()
    else:
        q = np.zeros((M + 1, N, max(problem.nq)))
        for j in range(M + 1):
            for i, leg in enumerate(problem.legs):
                try:
                    q[j, i, : problem.nq[i]] = problem.kin.ik_world(leg, com[j], rpy[j], p[j, i])
                except KinematicsError:
                    q[j, i] = np.nan  # unreachable: the sphere model allowed it; verify will say so
    fric, torque, fbound = 0.0, 0.0, 0.0
    tau_lim = robot.tau_max / settings.s_tau
    f_lim = robot.tau_max / (settings.s_tau * problem.max_jt(settings))
    for j in range(M + 1):
        for i, leg in enumerate(problem.legs):
            s_name = seq.surfaces[j][i]
            if s_name is None:
                continue
            s = names.index(s_name)
            fn = Fc[j, i, s, 2]
            mu_eff = problem.surfaces[s].mu / settings.s_mu
            fric = max(fric, float(np.hypot(Fc[j, i, s, 0], Fc[j, i, s, 1]) / (mu_eff * fn)))
            fbound = max(fbound, float(np.max(np.abs(f[j, i])) / f_lim))
            if np.all(np.isfinite(q[j, i])):
                jac = problem.kin.jacobian_world(leg, rpy[j], q[j, i, : problem.nq[i]])
                torque = max(torque, float(np.max(np.abs(jac.T @ f[j, i])) / tau_lim))
    ev = problem.evaluate(res.x, problem.parameters(settings, 1.0, 0.0))
    terms = {k: ev[k] for k in problem.cost_terms}
    return Candidate(res.start, seq, ev["cost"], terms, res.iterations, com, rpy, p, f, Fc, q, fric, torque, fbound)


# -- parallel starts ------------------------------------------------------------------------------
_WORKER: dict[str, Any] = {}  # per worker process: the problem inherited through fork


def _init_worker(problem: TransitionProblem, settings: PlannerSettings, relax: frozenset[str]) -> None:
    _WORKER.update(problem=problem, settings=settings, relax=relax)


def _run_start(start: int) -> StartResult:
    return solve_start(_WORKER["problem"], _WORKER["settings"], start, relax=_WORKER["relax"])


def run_starts(problem: TransitionProblem, settings: PlannerSettings, starts: list[int], *,
               relax: frozenset[str] = frozenset(), workers: int | None = None,
               on_result: Callable[[StartResult], None] | None = None) -> list[StartResult]:
    """Solve several starts, in parallel processes when there is more than one.

    ``on_result`` is called in this process with each result, in start order, as it arrives."""
    workers = min(len(starts), workers or os.cpu_count() or 1)
    done: list[StartResult] = []
    if workers <= 1 or "fork" not in mp.get_all_start_methods():
        for k in starts:
            done.append(solve_start(problem, settings, k, relax=relax))
            if on_result is not None:
                on_result(done[-1])
        return done
    problem.solver()  # build before forking, so every child inherits it
    ctx = mp.get_context("fork")
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_init_worker,
                             initargs=(problem, settings, relax)) as pool:
        for res in pool.map(_run_start, starts):
            done.append(res)
            if on_result is not None:
                on_result(res)
    return done


@dataclass(frozen=True)
class Progress:
    """What a long solve reports as it goes (``plan_transition(progress=...)``)."""

    done: int
    total: int
    converged: int
    best_cost: float | None  # lowest cost among converged starts so far


def plan_transition(scenario: Scenario, *, workers: int | None = None, diagnose: bool = True,
                    problem: TransitionProblem | None = None,
                    progress: Callable[[Progress], None] | None = None) -> PlanResult:
    """Plan with the scenario's settings. Returns every distinct sequence found, best first."""
    settings = scenario.planner
    structure = ProblemStructure.from_settings(settings)
    t0 = time.perf_counter()
    if problem is None or problem.structure != structure or problem.scenario is not scenario:
        problem = build_problem(scenario, structure)
        problem.solver()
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

    results = run_starts(problem, settings, list(range(settings.starts)), workers=workers,
                         on_result=report if progress is not None else None)
    candidates = [to_candidate(problem, settings, r) for r in results if r.success]
    candidates.sort(key=lambda c: c.cost)
    distinct: dict[tuple[tuple[str, ...], ...], Candidate] = {}
    for c in candidates:
        distinct.setdefault(c.sequence.lifted, c)
    out = PlanResult("solved" if distinct else "infeasible", list(distinct.values()), results, settings,
                     structure, 0.0, build_time)
    if not distinct and diagnose:
        from planner.diagnose import diagnose_infeasible

        out.diagnosis = diagnose_infeasible(problem, settings, workers=workers)
    out.solve_time_s = time.perf_counter() - t1
    return out
