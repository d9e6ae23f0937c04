"""One start: presolve of the guessed sequence, the complementarity homotopy, the polish; and
several starts in parallel processes.

Per start: the start's guessed sequence (screened by :mod:`planner.screen`; with switchability
each leg is loaded only in alternate rounds) is first solved with its contacts fixed
(:mod:`planner.fixed`); if that is feasible, its solution is the starting point and the homotopy
begins at a penalty that keeps it complementary, each stage capped at ``PRESOLVED_MAX_ITER``
iterations: a stage that wanders off and does not settle within the cap leaves the start with its
presolved mode (feasible and complementary by construction), which is then polished. Which stage
runs there depends on M (:func:`post_presolve_kind`: from IPOPT's default point at M = 2, from the
presolved point itself at M = 3 and 4, none beyond). Otherwise the complementarity schedule of the
settings runs from the guess (for M >= 3 from ``RAW_GUESS_PENALTY`` x its first penalty) (by default a penalty rho·sum(F·d) with rho growing tenfold per stage;
optionally the Scholtes relaxation F·d <= sigma), each stage warm-started from the previous primal
solution. The solver is built once; rho and sigma are parameters. A start counts as converged only
if its largest complementarity product is below the schedule's tolerance; its contact mode is then
fixed and solved once more (the polish). Starts run in separate processes (fork: the children
inherit the built solver).
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import os
import time
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor
from typing import Any

import numpy as np

from planner.fixed import fixed_sequence_bounds, run_stages, solve_move_rounds
from planner.guess import initial_guess, start_load_pattern, start_move_rounds
from planner.problem import SETTLE_ROUNDS, TransitionProblem
from planner.results import StartResult, to_candidate
from planner.screen import guess_steps, screen_sequence
from planner.stepped import solve_stone_routed
from planner.stepping_starts import stone_presolve, stone_sequences
from silvia.scenario import PlannerSettings

__all__ = ["post_presolve_kind", "run_starts", "solve_from", "solve_start", "warm_kinds"]

log = logging.getLogger(__name__)

PRESOLVED_PENALTY = 1000.0  # after a feasible presolve the homotopy starts at this x the first penalty
REUSE_PRESOLVE = True  # skip a polish whose NLP is the presolve's own (False: the old path, for comparison)
POST_PRESOLVE_BY_ROUNDS = True  # False: the capped "presolved" stage at every M (the session-2 path, for comparison)
# warm-started starts (``previous``) from the previous point itself, as "settle" does: measured and
# not adopted (more iterations and other minima, docs/planner.md lever table); kept for reruns
WARM_SETTLE = False  # True: their penalty stage with bound push 1e-6, mu_init 1e-4 ("warm_settle")
WARM_POLISH_SETTLED = False  # True: their polish from the stage's point itself ("polish_settled")


def solve_start(problem: TransitionProblem, settings: PlannerSettings, start: int, *,
                relax: frozenset[str] = frozenset(), x0: np.ndarray | None = None,
                bounds: tuple[np.ndarray, ...] | None = None,
                stages: list[tuple[float, float]] | None = None, polish: bool = True,
                previous: np.ndarray | None = None) -> StartResult:
    """Run the complementarity homotopy from one initial guess, then polish its contact mode.

    ``x0``, ``bounds`` and ``stages`` replace the start's guess, the settings' bounds and the
    (sigma, rho) schedule. ``previous``: this start's solution under other limits (S_mu, S_tau),
    tried first as a presolved point; the start runs as usual if that fails.
    """
    t0 = time.perf_counter()
    bounds = bounds if bounds is not None else problem.bounds(settings, relax=relax)
    pre_iters = 0
    if previous is not None and x0 is None:
        warm = _solve_warm(problem, settings, start, previous, bounds, relax, polish)
        if warm.success:
            warm.time_s = time.perf_counter() - t0
            return warm
        pre_iters = warm.iterations
    kind, presolved = "homotopy", None
    if x0 is None:
        x0, n, informed = _sequence_informed_guess(problem, settings, start, relax)
        pre_iters += n
        if informed and stages is None:
            stages, kind, presolved = _after_presolve(settings), post_presolve_kind(problem.M), x0
            if kind is None and _complementary(problem, settings, x0):
                res = _keep_presolved(problem, settings, start, x0, pre_iters, relax, polish)
                res.time_s = time.perf_counter() - t0
                return res
            kind = kind or "presolved"
    res = run_stages(problem, settings, start, x0, bounds,
                     stages if stages is not None else _from_guess(settings, problem.M), check_goal=not polish,
                     kind=kind)
    res.iterations += pre_iters
    fallback = presolved is not None and _complementary(problem, settings, presolved)
    if not res.success and fallback:
        # the penalty stage left the presolved mode and did not settle within its cap: keep the
        # presolved point (feasible, complementary)
        log.debug("start %d: %s from the presolved point; keeping the presolved mode", start, res.status)
        res = _keep_presolved(problem, settings, start, presolved, res.iterations, relax, polish)
    elif res.success and polish and fallback and REUSE_PRESOLVE and _polish_is_presolve(problem, settings, start,
                                                                                          res.x, relax):
        res = StartResult(start, True, "presolved mode confirmed", res.iterations, 0.0, presolved)
    elif res.success and polish:
        res = _polished(problem, settings, start, res.x, res.iterations, relax, _polish_kind(problem))
        if not res.success and fallback:
            # IPOPT is local: the polish of the stage's point can fail (it declared one such polish
            # infeasible); the presolved mode is still a feasible, complementary answer
            log.debug("start %d: %s; keeping the presolved mode", start, res.status)
            res = _keep_presolved(problem, settings, start, presolved, res.iterations, relax, polish)
    res.time_s = time.perf_counter() - t0
    return res


def _solve_warm(problem: TransitionProblem, settings: PlannerSettings, start: int, previous: np.ndarray,
                bounds: tuple[np.ndarray, ...], relax: frozenset[str], polish: bool) -> StartResult:
    """A start from its solution under other limits: the penalty stages after a presolve, then the
    polish. From IPOPT's default initial point unless ``WARM_SETTLE`` / ``WARM_POLISH_SETTLED``:
    unlike a presolved point, a neighbour's solution violates the tighter limits of the next cell,
    and restoring feasibility from 1e-6 off the bounds took 1.6 to 2.9x the stage's iterations."""
    if not (WARM_SETTLE or WARM_POLISH_SETTLED):
        return solve_start(problem, settings, start, relax=relax, x0=previous, bounds=bounds,
                           stages=_after_presolve(settings), polish=polish)
    res = run_stages(problem, settings, start, previous, bounds, _after_presolve(settings), check_goal=not polish,
                     kind="warm_settle" if WARM_SETTLE else "homotopy")
    if res.success and polish:
        kind = "polish_settled" if WARM_POLISH_SETTLED else _polish_kind(problem)
        res = _polished(problem, settings, start, res.x, res.iterations, relax, kind)
    return res


def solve_from(problem: TransitionProblem, settings: PlannerSettings, start: int, x: np.ndarray) -> StartResult:
    """A start from ``x``, a solution of the same task under other limits (a sweep's neighbour cell),
    run as a warm-started start runs it (:func:`_solve_warm`) but with no fallback to the start's
    own guess: the caller has run that search already and only asks whether ``x``'s basin holds here."""
    t0 = time.perf_counter()
    res = _solve_warm(problem, settings, start, x, problem.bounds(settings), frozenset(), True)
    res.time_s = time.perf_counter() - t0
    return res


def warm_kinds() -> tuple[str, ...]:
    """The solver kinds a warm-started start uses beyond those ``TransitionProblem.prepare`` builds."""
    return (("warm_settle",) if WARM_SETTLE else ()) + (("polish_settled",) if WARM_POLISH_SETTLED else ())


def post_presolve_kind(rounds: int) -> str | None:
    """The solver kind of the penalty stage run from a presolved point, or None: no stage, the
    presolved mode is kept (docs/planner.md, Speed, session 3).

    M = 2: "presolved", started 1e-4 off its bounds and capped at 20 iterations (it settles within
    that and finds the nominal plan's modes; planner.problem.PRESOLVED_BOUND_PUSH). M = 3 and 4 (``SETTLE_ROUNDS``): "settle", which starts
    from the presolved point itself (bound_push 1e-6, mu_init 1e-4) and settled in 8 of 8 (M = 3)
    and 15 of 15 starts (M = 4), 7 to 51 iterations, at or below the presolved cost, in a better
    mode in 7 of them; the default initial point settled in 2 of 8 and 0 of 15 within the cap
    (measured before the offset-free force cost of planner.problem._smooth_norm; with it, 4 of
    starts 1..6 settle at M = 4 and the others keep their presolved mode).
    M > 4: none. At M = 8 the default stage never settled (so its result was always dropped) and
    "settle" took 14 to 130 iterations at 20 to 50 ms each, 1 to 2 s CPU per start, for a cost
    0.2 to 0.4 % lower than the presolved mode's."""
    if not POST_PRESOLVE_BY_ROUNDS or rounds < SETTLE_ROUNDS[0]:
        return "presolved"
    return "settle" if rounds <= SETTLE_ROUNDS[1] else None


def _polished(problem: TransitionProblem, settings: PlannerSettings, start: int, x: np.ndarray, iters: int,
              relax: frozenset[str], kind: str = "smooth") -> StartResult:
    """The polish of a complementary point, checked against the goal."""
    xp, n, status = _polish(problem, settings, x, relax, kind)
    iters += n
    if xp is None:
        return StartResult(start, False, f"polish failed: {status}", iters, 0.0, None)
    miss = problem.goal_error(xp)
    ok = miss <= settings.goal_tolerance
    return StartResult(start, ok, status if ok else f"goal not reached ({miss * 1000:.1f} mm off)", iters, 0.0,
                       xp if ok else None)


def _polish_is_presolve(problem: TransitionProblem, settings: PlannerSettings, start: int, x: np.ndarray,
                        relax: frozenset[str]) -> bool:
    """Would the polish of the stage's point ``x`` solve the very NLP the presolve solved? True when
    the stage came back to the presolved contact mode and the polish's bounds (which loads are
    zero, where each toe is pinned) equal the presolve's, element for element. The presolved point
    is then a converged solution of that NLP and the polish would only repeat it (at M = 2 every
    nominal start that settles does: the same sequence and cost to 1e-5, 16 to 48 iterations
    spent, docs/planner.md)."""
    mr = start_move_rounds(problem, settings, start)
    if mr is None:
        return False
    loaded = problem.unpack(x)["F"][..., 2] > settings.force_threshold
    mine = problem.polish_bounds(settings, loaded, x, relax=relax)
    theirs = fixed_sequence_bounds(problem, settings, mr, relax=relax,
                                   loaded=start_load_pattern(problem, settings, start), steps=guess_steps(problem))
    return all(np.array_equal(a, b) for a, b in zip(mine, theirs))


def _keep_presolved(problem: TransitionProblem, settings: PlannerSettings, start: int, x: np.ndarray, iters: int,
                    relax: frozenset[str], polish: bool) -> StartResult:
    """A start's answer from its presolved point: the point itself when it is its own polish."""
    if not polish or _already_polished(problem, settings, x):
        return StartResult(start, True, "presolved mode kept", iters, 0.0, x)
    return _polished(problem, settings, start, x, iters, relax, _polish_kind(problem))


def _polish_kind(problem: TransitionProblem) -> str:
    """M >= 3: the polish starts from the complementary point itself ("polish_settled")."""
    return "polish_settled" if POST_PRESOLVE_BY_ROUNDS and problem.M >= SETTLE_ROUNDS[0] else "smooth"


def _sequence_informed_guess(problem: TransitionProblem, settings: PlannerSettings, start: int,
                             relax: frozenset[str]) -> tuple[np.ndarray, int, bool]:
    """Start k's guess; when its guessed sequence is feasible with the contacts fixed (a smooth NLP,
    about 20 iterations), that feasible point instead. Returns (x0, iterations, informed)."""
    stone = stone_presolve(problem, settings, start, relax)  # a leg must land on the way (planner.stepping_starts)
    if stone is not None:
        return stone
    mr = start_move_rounds(problem, settings, start)
    if mr is None:
        return initial_guess(problem, settings, start), 0, False
    routed = solve_stone_routed(problem, settings, mr, start, relax=relax)  # a leg lands on the way
    if routed is not None:
        ok = routed.success and routed.x is not None
        return (routed.x if ok else initial_guess(problem, settings, start)), routed.iterations, ok
    # with switchability the guess loads each leg only in alternate rounds (planner.screen.
    # load_pattern), so that its feasible point is complementary for M >= 3 too
    loaded = start_load_pattern(problem, settings, start)
    steps = guess_steps(problem)  # > 1 when a leg cannot reach its goal in one step: mr is a base cycle
    if not screen_sequence(problem, settings, mr, loaded, relax=relax, steps=steps).ok:
        # only when no guess of any type passes the screen: its presolve cannot be feasible
        return initial_guess(problem, settings, start), 0, False
    pre = solve_move_rounds(problem, settings, mr, start, jitter=False, relax=relax, quick=True, loaded=loaded,
                            steps=steps)
    if pre.success and pre.x is not None:
        return pre.x, pre.iterations, True
    return initial_guess(problem, settings, start), pre.iterations, False


def _polish(problem: TransitionProblem, settings: PlannerSettings, x: np.ndarray,
            relax: frozenset[str], kind: str = "smooth") -> tuple[np.ndarray | None, int, str]:
    """Fix the contact mode the homotopy found and solve once more without complementarity, so that
    unloaded feet carry exactly no force and loaded feet sit exactly on their surface, unmoved."""
    v = problem.unpack(x)
    loaded = v["F"][..., 2] > settings.force_threshold  # (M+1, N, S)
    lbx, ubx, lbg, ubg = problem.polish_bounds(settings, loaded, x, relax=relax)
    out = problem.solve_nlp(x, problem.parameters(settings, 1.0, 0.0), (lbx, ubx, lbg, ubg), kind=kind)
    return (problem.landing_terms.canonical(problem, settings, out.x) if out.ok else None), out.iterations, out.status


NUMERICALLY_UNLOADED = 1e-6  # of m·g: a force this small is zero for the polish (about 0.1 mN on SiLVIA)


def _already_polished(problem: TransitionProblem, settings: PlannerSettings, x: np.ndarray) -> bool:
    """A presolved point is its own polish (the presolve already solved with the contact mode
    imposed and every toe pinned) unless a foot carries a load between numerical zero and the
    force threshold, which the polish would set to zero and re-balance."""
    fn = problem.unpack(x)["F"][..., 2]
    return not bool(np.any((fn > NUMERICALLY_UNLOADED) & (fn <= settings.force_threshold)))


def _complementary(problem: TransitionProblem, settings: PlannerSettings, x: np.ndarray) -> bool:
    P = problem.parameters(settings, 1.0, 1.0)
    return problem.max_complementarity(x, P) <= settings.complementarity.tolerance


RAW_GUESS_PENALTY = 10.0  # M >= 3: the homotopy from a raw guess starts at this x the first penalty


def _from_guess(settings: PlannerSettings, rounds: int) -> list[tuple[float, float]]:
    """The stages run from a raw guess (start 0's interpolation, a failed presolve).

    M >= 3 (penalty): from ``RAW_GUESS_PENALTY`` x the first penalty. Start 0, measured: M = 3
    351 -> 212 iterations (cost 1.9396 -> 1.9406), M = 4 261 -> 238 (2.0372 -> 2.0361), M = 8 776
    -> 305 (its first stage, rho = 1, had run 490 iterations); M = 2 keeps the whole schedule."""
    stages = settings.complementarity.stages()
    if not POST_PRESOLVE_BY_ROUNDS or rounds < SETTLE_ROUNDS[0] or settings.complementarity.method != "penalty":
        return stages
    kept = [st for st in stages if st[1] >= RAW_GUESS_PENALTY * settings.complementarity.start]
    return kept or stages[-1:]


def _after_presolve(settings: PlannerSettings) -> list[tuple[float, float]]:
    """From a complementary feasible point, skip the stages that would relax complementarity away.

    Penalty: start at 1000 x the first penalty. Measured on the nominal case (9 presolved starts):
    starting at 10x took 474 iterations and drifted into modes that move a leg twice (4-4);
    100x took 311 and 1000x 266, both finding the same best sequences plus 2-4 (docs/planner.md)."""
    stages = settings.complementarity.stages()
    if settings.complementarity.method == "penalty":
        kept = [st for st in stages if st[1] >= PRESOLVED_PENALTY * settings.complementarity.start]
        return kept or stages[-1:]
    return stages[-2:]



# -- parallel starts ------------------------------------------------------------------------------
_WORKER: dict[str, Any] = {}  # per worker process: the problem inherited through fork
OVERLAP_GUESSES = True  # rank the starts' guesses while the first start runs (False: the old path, rank then fork)


def _init_worker(problem: TransitionProblem, settings: PlannerSettings, relax: frozenset[str],
                 previous: dict[int, np.ndarray], candidates: bool = False) -> None:
    _WORKER.update(problem=problem, settings=settings, relax=relax, previous=previous, candidates=candidates)


def _run_start(start: int, memo: dict[Any, Any] | None = None) -> StartResult:
    """One start in a worker; ``memo``: the guesses the parent ranked after forking (planner.guess),
    the same values this process would compute itself."""
    problem = _WORKER["problem"]
    if memo:
        problem.memo.update(memo)
    return _solved(problem, _WORKER["settings"], start, _WORKER["relax"], _WORKER["previous"].get(start),
                   _WORKER["candidates"])


def _solved(problem: TransitionProblem, settings: PlannerSettings, start: int, relax: frozenset[str],
            previous: np.ndarray | None, candidates: bool) -> StartResult:
    res = solve_start(problem, settings, start, relax=relax, previous=previous)
    if candidates and res.success:  # in the worker, so that it overlaps the other starts
        res.candidate = to_candidate(problem, settings, res)
    return res


def _submit(pool: ProcessPoolExecutor, problem: TransitionProblem, settings: PlannerSettings,
            starts: list[int]) -> list[Future[StartResult]]:
    """Submit every start, in start order. With ``OVERLAP_GUESSES`` the starts that guess no sequence
    (start 0) go first, and the parent ranks and screens the others' guesses (about 0.08 s at M = 2)
    while they run; the ranked guesses travel with the remaining tasks."""
    if not OVERLAP_GUESSES:
        return [pool.submit(_run_start, k) for k in starts]
    futures: dict[int, Future[StartResult]] = {}
    for k in starts:
        if k == 0:  # start_move_rounds(problem, settings, 0) is None: nothing to rank
            futures[k] = pool.submit(_run_start, k)
    before = set(problem.memo)
    for k in starts:
        start_move_rounds(problem, settings, k)
    memo = {key: val for key, val in problem.memo.items() if key not in before}
    for k in starts:
        if k not in futures:
            futures[k] = pool.submit(_run_start, k, memo)
    return [futures[k] for k in starts]


def run_starts(problem: TransitionProblem, settings: PlannerSettings, starts: list[int], *,
               relax: frozenset[str] = frozenset(), workers: int | None = None,
               on_result: Callable[[StartResult], None] | None = None,
               previous: dict[int, np.ndarray] | None = None, candidates: bool = False) -> list[StartResult]:
    """Solve several starts, in parallel processes when there is more than one.

    ``on_result`` is called in this process with each result, in start order, as it arrives.
    ``previous`` maps a start to its solution of the same task under other limits (a warm start).
    ``candidates``: also reduce each converged start to its Candidate (``StartResult.candidate``),
    in the start's own process."""
    workers = min(len(starts), workers or os.cpu_count() or 1)
    previous = previous or {}
    done: list[StartResult] = []
    if workers <= 1 or "fork" not in mp.get_all_start_methods():
        for k in starts:
            done.append(_solved(problem, settings, k, relax, previous.get(k), candidates))
            if on_result is not None:
                on_result(done[-1])
        return done
    problem.prepare()  # build before forking, so every child inherits the solvers
    stone_sequences(problem, settings)  # the stepping-stone guesses, ranked once (problem.memo; empty if off)
    for kind in warm_kinds() if previous else ():
        problem.solver(kind=kind)
    if not OVERLAP_GUESSES:
        for k in starts:
            start_move_rounds(problem, settings, k)  # and the ranked guesses (problem.memo)
    ctx = mp.get_context("fork")
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_init_worker,
                             initargs=(problem, settings, relax, previous, candidates)) as pool:
        for fut in _submit(pool, problem, settings, starts):
            res = fut.result()
            done.append(res)
            if on_result is not None:
                on_result(res)
    return done
