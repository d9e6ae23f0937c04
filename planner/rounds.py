"""``rounds: auto``: the smallest number of rounds M with a safe, verified plan.

The paper leaves M to human experience. This search tries M = 1, 2, ... up to a limit and stops
at the first M for which `silvia plan`'s own selection (:func:`planner.select.select_candidates`:
exact verification, a support margin above the limit in every round, the fallback) recommends a
plan. Each rejected M is recorded with why:

- ``impossible``: no plan with M rounds can exist, by counting (:func:`rounds_lower_bound`), so
  no solve is spent on it;
- ``infeasible``: the multi-start search found no converged plan;
- ``unsafe``: plans exist and verify, but each has a round below the margin limit;
- ``not verified``: every converged plan fails :func:`silvia.verify.verify_plan`.

Warm start: each M tries, on some of its starts, the converged solutions of M - 1 with one round
inserted (:func:`inserted_points`), as presolved points; such a start runs its usual cold path
when that point does not converge. docs/planner.md has what it measured.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import resource
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from planner.problem import ProblemStructure, TransitionProblem, build_problem
from planner.results import PlanResult
from planner.select import Selection, select_candidates
from planner.solve import Progress, plan_transition
from silvia.plan import Plan
from silvia.scenario import Scenario

__all__ = ["RoundsSearch", "RoundsTry", "inserted_points", "min_supports", "rounds_lower_bound", "search_rounds", "warm_points"]

log = logging.getLogger(__name__)

Outcome = Literal["safe", "impossible", "infeasible", "unsafe", "not verified"]
_OK_STATUSES = ("safe",)


@dataclass
class RoundsTry:
    """One M of the search: its outcome, why, and what it cost."""

    rounds: int
    outcome: Outcome
    reason: str
    time_s: float = 0.0  # wall time of this M (solve, selection, fallback)
    cpu_s: float = 0.0  # CPU time, this process and its start processes
    starts: int = 0
    converged: int = 0
    iterations: int = 0  # summed over the starts
    warm_starts: int = 0  # starts given a point from M - 1 with a round inserted (tried before their cold guess)
    sequence: str | None = None  # the recommended sequence (outcome "safe")

    def as_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["time_s"] = round(self.time_s, 3)
        d["cpu_s"] = round(self.cpu_s, 3)
        return d


@dataclass
class RoundsSearch:
    """What ``rounds: auto`` found: the chosen M (None: none up to the limit), every M tried."""

    limit: int
    tried: list[RoundsTry]
    chosen: int | None
    scenario: Scenario  # with rounds = the chosen M (else the last M solved)
    result: PlanResult | None  # of the chosen M (else of the most informative M solved, see ``shown``)
    selection: Selection | None
    warm: bool
    results: dict[int, tuple[PlanResult, Selection]] = field(default_factory=dict, repr=False)

    @property
    def first(self) -> int:
        return self.tried[0].rounds if self.tried else 1

    def record(self) -> dict[str, Any]:
        """Plain data for the plan file's parameters and the JSON output."""
        return {"rounds": "auto", "chosen": self.chosen, "first": self.first, "max_rounds": self.limit,
                "warm_start": self.warm, "tried": [t.as_dict() for t in self.tried]}

    def plan(self) -> Plan:
        """The recommended plan of the chosen M, its parameters holding this search's record."""
        from planner.export import plan_from_candidate

        if self.chosen is None or self.selection is None or self.selection.best is None or self.result is None:
            raise ValueError("no M up to the limit has a safe plan; there is nothing to write")
        plan = plan_from_candidate(self.scenario, self.result, self.selection.best.candidate)
        plan.parameters.settings["rounds_search"] = self.record()
        return plan


def _cpu() -> float:
    a, b = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return a.ru_utime + a.ru_stime + b.ru_utime + b.ru_stime


def min_supports(scenario: Scenario) -> int:
    """Loaded legs every round j >= 1 of a plan `silvia plan` accepts must keep.

    A margin limit above zero needs three point contacts: two supports (or three on a line) cannot
    resist a moment about their line, margin 0 (silvia.margin). With no margin limit, or a toe
    model that resists moments, one support is the bound (gravity needs a force). ``min_support``
    raises it."""
    s = scenario.planner
    k = 3 if (s.margin_limit(scenario.robot) > 1e-9 and scenario.robot.toe_contact.model == "point") else 1
    return max(k, s.min_support_legs)


def rounds_lower_bound(scenario: Scenario) -> tuple[int, str]:
    """The fewest rounds any acceptable plan can have, and why (a necessary condition only).

    A toe moves at most the foot step limit per round, so leg i moves in at least
    n_i = ceil((|goal_i - initial_i| - goal_tolerance) / step) rounds; a foot that moves in a round
    carries no load in it (no slip); every round keeps at least K loaded legs (:func:`min_supports`).
    So M >= max_i n_i and M >= sum_i n_i / (N - K). A leg's own foot step limit is used where the
    scenario sets one; when a leg must land between two moves, n moves take 2n - 1 rounds. With
    switchability see :func:`_switchable_bound`. Returns (bound, explanation); bound is
    ``math.inf``-like (10**9) when no M can work (N <= K legs while some leg must move)."""
    s = scenario.planner
    sl = s.step_limits
    step_of = getattr(sl, "foot_of", lambda leg: sl.foot)  # a leg's own foot step limit, where one is set
    legs = list(scenario.robot.leg_names)
    moves = {}
    for leg in legs:
        d = float(np.linalg.norm(np.subtract(scenario.goal_feet[leg].p, scenario.initial_feet[leg].p)))
        moves[leg] = max(0, math.ceil((d - s.goal_tolerance) / step_of(leg) - 1e-9)) if d > s.goal_tolerance else 0
    step = min(step_of(leg) for leg in legs)
    total = sum(moves.values())
    k = min_supports(scenario)
    free = len(legs) - k
    most = max(moves.values()) if moves else 0
    if getattr(s, "land_between_moves", False):  # a leg never moves in two consecutive rounds
        most = 2 * most - 1 if most else 0
    if total == 0:
        return 1, "no leg has to move: one round"
    if free <= 0:
        return 10**9, (f"every round must keep {k} of the {len(legs)} legs loaded, so no leg can move, "
                       f"and {total} moves are needed")
    per_round = math.ceil(total / free)
    bound = max(1, most, per_round)
    counts = ", ".join(f"{leg} {n}" for leg, n in moves.items())
    steps = sorted({step_of(leg) for leg in legs})
    limit_text = f"{step:g} m" if len(steps) == 1 else "/".join(f"{x:g}" for x in steps) + " m (per leg)"
    why = (f"moves needed at a foot step limit of {limit_text} per round: {counts} ({total} in all); a moving foot "
           f"carries no load and each round keeps {k} loaded legs "
           + ("(a margin above zero needs three point supports)" if k == 3 and s.min_support_legs < 3 else
              f"(min support {k})" if s.min_support_legs >= k else "(gravity needs a support)")
           + f", so at most {free} move per round"
           + (", and a leg lands between two moves" if getattr(s, "land_between_moves", False) else "")
           + f": at least {bound} round{'s' if bound > 1 else ''}")
    if s.switchability and bound >= 2:
        bound, why = _switchable_bound(sorted(moves.values()), len(legs), k, bound, why)
    return bound, why


def _switchable_bound(n: list[int], legs: int, k: int, bound: int, why: str) -> tuple[int, str]:
    """With switchability (no leg loaded in two consecutive rounds from round 1 on) and K loaded
    legs per round, rounds j-1 and j (j >= 2) need 2K distinct legs. 2K > N: no plan of two rounds
    or more. 2K = N: the loaded sets alternate between a set X of K legs (rounds 1, 3, ...) and
    the others (rounds 2, 4, ...), so X's legs can move only in the even rounds (floor(M/2)) and
    the others in the odd ones (ceil(M/2)); X takes the K legs that need the fewest moves."""
    if 2 * k > legs:
        return 10**9, (why + f"; and with switchability two consecutive rounds need 2 x {k} distinct loaded legs, "
                       f"more than {legs}: no plan of two rounds or more")
    if 2 * k < legs:
        return bound, why
    m = bound
    while not (n[k - 1] <= m // 2 and n[-1] <= (m + 1) // 2):
        m += 1
    if m == bound:
        return bound, why
    return m, (why + f"; and with switchability the loaded legs alternate between two sets of {k}, each moving "
               f"only in every other round, and a leg needs {n[-1]} moves (the {k} that need the fewest, "
               f"{n[k - 1]} or fewer): at least {m} rounds")


# -- warm start: a solution of M - 1 rounds with one round inserted ------------------------------
def _loaded(F: np.ndarray, threshold: float) -> np.ndarray:
    return F[..., 2].max(axis=-1) > threshold  # (rounds, N)


def _on_surface(problem: TransitionProblem, p: np.ndarray, tol: float = 1e-3) -> list[int | None]:
    out: list[int | None] = []
    for x in p:
        hit = None
        for s, surf in enumerate(problem.surfaces):
            if abs(float(surf.distance(x))) < tol and surf.contains(x, tol=tol):
                hit = s
                break
        out.append(hit)
    return out


def inserted_points(small: TransitionProblem, x_small: np.ndarray, big: TransitionProblem, *,
                    switchability: bool, force_threshold: float, min_loaded: int) -> list[tuple[str, np.ndarray]]:
    """Points of the (M)-round problem ``big`` made from a solution of the (M-1)-round ``small``.

    One round is inserted, either a **rest** after round j (the toes stay where they are in round j
    and the weight moves onto other legs) or a **split** of round j's move (some of its moving legs
    arrive one round early). The inserted round's loaded legs are those that stand on a surface and
    do not move into it; with switchability on, not those loaded in the round before (from round 2
    on) nor in the round after (F_n[j-1]·F_n[j] = 0): duplicating a round, or splitting a move with
    the same supports, would violate it. Points keeping fewer than ``min_loaded`` loaded legs in
    the inserted round are not returned. Each comes with a label ("rest after round 1", ...)."""
    sc = small.scenario
    v = small.unpack(x_small)
    N = small.N
    com = np.vstack([np.array(sc.initial_com)[None], v["com"]])
    rpy = np.vstack([np.array(sc.initial_rpy)[None], v["rpy"]])
    p = np.concatenate([np.array([sc.initial_feet[leg].p for leg in small.legs])[None], v["p"]], axis=0)
    q = v.get("q")
    F = v["F"]  # (M, N, S, 3) for rounds 0..M-1
    loaded = _loaded(F, force_threshold)
    m_small = small.M
    out = []
    for j in range(m_small + 1):  # rest after round j (j = m_small: after the last, at the goal)
        cands = [("rest", j, None)]
        if j >= 1:
            moving = [i for i in range(N) if np.linalg.norm(p[j, i] - p[j - 1, i]) > 1e-6]
            if len(moving) >= 2:  # split round j: the first half of its movers (by leg order) arrive early
                cands.append(("split", j, moving[: len(moving) // 2]))
        for kind, jj, early in cands:
            if kind == "rest":
                pos = p[jj].copy()
                body_c, body_r = com[jj], rpy[jj]
                new_index, before, after = jj + 1, jj, jj + 1  # inserted between round jj and old jj + 1
                arrive: list[int] = []
            else:
                pos = p[jj - 1].copy()
                pos[early] = p[jj, early]
                body_c, body_r = 0.5 * (com[jj - 1] + com[jj]), 0.5 * (rpy[jj - 1] + rpy[jj])
                new_index, before, after = jj, jj - 1, jj  # between old jj - 1 and old jj
                arrive = list(early)
            surf = _on_surface(big, pos)
            stand = []
            for i in range(N):
                if i in arrive or surf[i] is None:
                    continue
                if switchability and new_index >= 2 and loaded[before, i]:
                    continue
                if switchability and after <= m_small and loaded[after, i]:
                    continue
                stand.append(i)
            if len(stand) < min_loaded:
                continue
            x = _pack(big, com, rpy, p, q, F, new_index, body_c, body_r, pos, stand, surf)
            label = (f"rest after round {jj}" if kind == "rest"
                     else f"split round {jj}: {' '.join(small.legs[i] for i in early)} first")  # type: ignore[union-attr]
            out.append((label, x))
    return out


def _pack(big: TransitionProblem, com: np.ndarray, rpy: np.ndarray, p: np.ndarray, q: np.ndarray | None,
          F: np.ndarray, k: int, c_new: np.ndarray, r_new: np.ndarray, p_new: np.ndarray, stand: list[int],
          surf: list[int | None]) -> np.ndarray:
    """The big problem's vector with round ``k`` (1..M) inserted: pose, toes, an even load on ``stand``."""
    ins = lambda a, row: np.concatenate([a[:k], row[None], a[k:]], axis=0)  # noqa: E731
    com2, rpy2, p2 = ins(com, c_new), ins(rpy, r_new), ins(p, p_new)
    Fk = np.zeros_like(F[0])
    for i in stand:
        Fk[i, surf[i], 2] = 1.0 / len(stand)  # type: ignore[index]
    F2 = ins(F, Fk)
    x = np.zeros(big.var.n)
    ix = big.var.index
    x[ix["com"]] = com2[1:]
    x[ix["rpy"]] = rpy2[1:]
    x[ix["p"]] = p2[1:]
    x[ix["F"]] = F2
    if "q" in ix and q is not None:
        qk = np.zeros_like(q[0])
        for i, leg in enumerate(big.legs):
            sol, _ = big.kin[leg].ik_batch(big.kin.to_body(c_new[None], r_new[None], p_new[i][None]))
            qk[i, : big.nq[i]] = sol[0]
        x[ix["q"]] = ins(q, qk)
    if "support" in ix:
        x[ix["support"]] = (F2[1:, :, :, 2].sum(axis=2) > 0).astype(float)
    big.obstacle_terms.guess(big, x)  # face weights and landing memory of the new point
    big.landing_terms.canonical(big, big.scenario.planner, x)
    return x


def warm_points(prev: tuple[TransitionProblem, PlanResult], big: TransitionProblem, scenario: Scenario,
                 budget: int) -> dict[int, tuple[str, np.ndarray]]:
    """Up to ``budget`` inserted points, spread over the distinct solutions of M - 1 (best first),
    assigned to the last starts of M (the first starts keep their cold guesses)."""
    small, res = prev
    if big.M != small.M + 1:
        raise ValueError(f"warm points insert one round: from {small.M} rounds to {small.M + 1}, not {big.M}")
    s = scenario.planner
    by_start = {r.start: r.x for r in res.starts if r.success and r.x is not None}
    per_solution = []
    seen = set()
    for c in sorted(_all_candidates(small, res), key=lambda c: c.cost):
        if c.sequence.lifted in seen or c.start not in by_start:
            continue
        seen.add(c.sequence.lifted)
        per_solution.append(inserted_points(small, by_start[c.start], big, switchability=s.switchability,
                                            force_threshold=s.force_threshold, min_loaded=min_supports(scenario)))
    points: list[tuple[str, np.ndarray]] = []
    depth = 0
    while len(points) < budget and any(depth < len(x) for x in per_solution):
        points += [x[depth] for x in per_solution if depth < len(x)]
        depth += 1
    points = points[:budget]
    n = s.starts
    return {n - 1 - k: pt for k, pt in enumerate(points)}


def _all_candidates(problem: TransitionProblem, res: PlanResult) -> list[Any]:
    """Every converged start as a candidate (the selection trimmed ``res.candidates`` to the safe ones)."""
    from planner.results import to_candidate

    return [to_candidate(problem, res.settings, r) for r in res.starts if r.success and r.x is not None]


def _outcome(sel: Selection, result: PlanResult) -> tuple[Outcome, str]:
    conv = sum(r.success for r in result.starts)
    if sel.best is not None:
        b = sel.best
        return "safe", f"{b.candidate.sequence.name}, least margin {b.min_margin:.3f} (limit {sel.limit:g})"
    if sel.below:
        worst = max(sel.below, key=lambda r: r.min_margin)
        fb = f"; fallback: {'; '.join(sel.fallback)}" if sel.fallback else ""
        return "unsafe", (f"{len(sel.below)} verified plan(s), each with a round below margin {sel.limit:g} (best: "
                          f"{worst.candidate.sequence.name}, round {worst.weakest_round} margin {worst.min_margin:.3f})"
                          + fb)
    if sel.rejected:
        name, viol = sel.rejected[0]
        return "not verified", (f"{len(sel.rejected)} converged plan(s) fail exact verification (e.g. {name}: "
                                f"{viol[0]})")
    statuses = sorted({r.status for r in result.starts})
    return "infeasible", (f"no start of {len(result.starts)} converged (IPOPT: {', '.join(statuses)[:200]})"
                          if conv == 0 else "no converged start")


def search_rounds(scenario: Scenario, *, max_rounds: int | None = None, first: int = 1, workers: int | None = None,
                  warm: bool = True, prune: bool = True, fallback_tries: int = 6,
                  on_try: Callable[[RoundsTry], None] | None = None,
                  on_start: Callable[[int], Callable[[Progress], None] | None] | None = None,
                  warm_fraction: float = 0.5) -> RoundsSearch:
    """Try M = ``first`` .. ``max_rounds`` (default: the scenario's ``max_rounds``) until one has a
    safe, verified plan (module docstring). ``prune``: skip the M that :func:`rounds_lower_bound`
    proves impossible (recorded as such). ``warm``: give up to ``warm_fraction`` of each M's starts
    the solutions of M - 1 with a round inserted. ``on_try`` is called after each M; ``on_start(M)``
    may return a per-start progress callback for that M's solve."""
    limit = max_rounds if max_rounds is not None else scenario.planner.max_rounds
    if first < 1 or limit < first:
        raise ValueError(f"the rounds searched run from {first} to {limit}: the limit must be >= {first}")
    bound, why = rounds_lower_bound(scenario) if prune else (1, "")
    tried: list[RoundsTry] = []
    results: dict[int, tuple[PlanResult, Selection]] = {}
    prev: tuple[TransitionProblem, PlanResult] | None = None
    chosen = None
    last_sc = scenario.with_settings(rounds=first)
    for m in range(first, limit + 1):
        if m < bound:
            t = RoundsTry(m, "impossible", f"by construction: {why}")
            tried.append(t)
            prev = None
            if on_try is not None:
                on_try(t)
            continue
        sc = scenario.with_settings(rounds=m, rounds_auto=True, max_rounds=limit)
        t0, c0 = time.perf_counter(), _cpu()
        problem = build_problem(sc, ProblemStructure.from_settings(sc.planner))
        problem.prepare()
        build_s = time.perf_counter() - t0
        points: dict[int, tuple[str, np.ndarray]] = {}
        if warm and prev is not None:
            budget = int(math.floor(sc.planner.starts * warm_fraction))
            points = warm_points(prev, problem, sc, budget)
        result = plan_transition(sc, workers=workers, diagnose=False, problem=problem,
                                 progress=on_start(m) if on_start is not None else None,
                                 presolved={k: x for k, (_, x) in points.items()} or None)
        result.build_time_s = build_s  # built here, before plan_transition
        sel = select_candidates(sc, result, fallback_tries=fallback_tries)
        outcome, reason = _outcome(sel, result)
        t = RoundsTry(m, outcome, reason, time.perf_counter() - t0, _cpu() - c0, len(result.starts),
                      sum(r.success for r in result.starts), sum(r.iterations for r in result.starts),
                      len(points), sel.best.candidate.sequence.name if sel.best else None)
        tried.append(t)
        results[m] = (result, sel)
        last_sc = sc
        log.info("rounds auto: M = %d: %s (%s)", m, outcome, reason)
        if on_try is not None:
            on_try(t)
        # the next M inserts one round into these solutions (none converged: it starts cold)
        prev = (problem, result) if any(r.success for r in result.starts) else None
        if outcome in _OK_STATUSES:
            chosen = m
            break
    if chosen is not None:
        result, sel = results[chosen]
    else:
        shown = _most_informative(tried)
        result, sel = results[shown] if shown is not None else (None, None)
        if shown is not None:
            last_sc = scenario.with_settings(rounds=shown, rounds_auto=True, max_rounds=limit)
    return RoundsSearch(limit, tried, chosen, last_sc, result, sel, warm, results)


def _most_informative(tried: list[RoundsTry]) -> int | None:
    """When no M works: the largest M with verified but unsafe plans, else the largest M solved."""
    for want in (("unsafe",), ("not verified",), ("infeasible",)):
        ms = [t.rounds for t in tried if t.outcome in want]
        if ms:
            return max(ms)
    return None

