"""Which of the solver's local minima `silvia plan` may recommend and write.

The multi-start search returns distinct contact sequences ranked by cost. Cost does not see how
robust a stance is: on the nominal parallel wall the cheapest plans stand on LM and RM alone
(support margin zero, the rounds in which the paper's robot fell). So every candidate is turned
into its plan, checked by :func:`silvia.verify.verify_plan` (exact physics, nothing from the
solver), and given the support margin of each round (:mod:`silvia.margin`). Then:

- candidates that fail verification are dropped (reported as ``rejected``);
- candidates with a round below the margin limit in effect (``--min-margin``, else the robot's
  ``toe_contact.min_margin``) are kept aside as ``below``: not recommended, not written;
- the rest are re-ranked: those that also keep the robot's own limit first, then by cost;
- when no candidate keeps the limit, the search missed the safe sequences rather than proved them
  infeasible (local search). Then sequences whose every round keeps at least three supports are
  tried directly with their contacts imposed (:func:`planner.fixed.solve_fixed_sequence`), the
  most promising first (the support margin of their stances, torque limits left out, body at a
  guessed pose), at most ``fallback_tries`` of them, until one is safe; with switchability at
  M >= 3 a round's supports are the legs its alternating load pattern loads (the pattern the
  imposed solve enforces), and a sequence whose pattern leaves too few is not tried;
- mirror images (the same sequence reflected left-right or front-back at the same cost, which a
  symmetric site produces) are merged into one entry that lists them; only the first of them is
  exported and verified (the others are the same plan reflected; ``--sequence`` writes them).
"""

from __future__ import annotations

import dataclasses
import itertools
import logging
import multiprocessing as mp
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from planner.export import plan_from_candidate
from planner.problem import TransitionProblem
from planner.results import Candidate, Diagnosis, PlanResult
from planner.screen import load_pattern
from silvia.kinematics import RobotKinematics
from silvia.margin import Contact, characteristic_length, support_margin
from silvia.plan import Plan
from silvia.robot import Robot
from silvia.scenario import Scenario
from silvia.verify import verify_plan

__all__ = ["Ranked", "Selection", "mirror_keys", "mirror_maps", "select_candidates", "sequence_key"]

log = logging.getLogger(__name__)

_SAME_COST = 1e-5  # relative: mirror images of a symmetric site cost the same to solver precision


@dataclass
class Ranked:
    """A verified candidate, its plan and its support margins."""

    candidate: Candidate
    plan: Plan
    margins: list[float]  # per round 0..M, units of m·g
    weakest: list[str | None]  # per round: the disturbance direction that limits it
    mirrors: list[Candidate] = field(default_factory=list)  # mirror-image duplicates merged here

    @property
    def min_margin(self) -> float:
        return min(self.margins)

    @property
    def weakest_round(self) -> int:
        return int(np.argmin(self.margins))

    def rounds_below(self, limit: float) -> list[int]:
        return [j for j, m in enumerate(self.margins) if m < limit - 1e-9]


@dataclass
class Selection:
    status: str  # "solved" | "unsafe" (plans exist, all below the margin limit) | "infeasible"
    ranked: list[Ranked]  # recommendable, best first (ranked[0] is the recommendation)
    below: list[Ranked]  # verified, but a round below the margin limit: not recommended, not written
    rejected: list[tuple[str, list[str]]]  # (sequence, violations): failed exact verification
    limit: float  # margin limit in effect
    robot_limit: float  # the robot's own toe_contact.min_margin
    fallback: list[str] = field(default_factory=list)  # sequences tried with contacts imposed (none found safe
    #                                                   by the search); "LF LR RM / LM RF RR: safe" etc.
    fallback_time_s: float = 0.0

    @property
    def best(self) -> Ranked | None:
        return self.ranked[0] if self.ranked else None


def mirror_maps(robot: Robot, tol: float = 1e-6) -> list[dict[str, str]]:
    """Leg permutations of the robot's reflections (y -> -y, x -> -x, both), from the mount positions."""
    mounts = {leg.name: np.asarray(leg.mount_xyz) for leg in robot.legs}
    maps = []
    for flip in (np.array([1.0, -1.0, 1.0]), np.array([-1.0, 1.0, 1.0]), np.array([-1.0, -1.0, 1.0])):
        m = {}
        for a, pa in mounts.items():
            match = [b for b, pb in mounts.items() if np.linalg.norm(pb - flip * pa) < tol]
            if len(match) != 1:
                break
            m[a] = match[0]
        else:
            maps.append(m)
    return maps


def sequence_key(lifted: tuple[tuple[str, ...], ...], perm: dict[str, str] | None = None) -> tuple[frozenset[str], ...]:
    """A contact sequence as the set of legs lifted per round (leg order within a round does not
    matter), its legs renamed by ``perm`` (a mirror map) when given."""
    return tuple(frozenset(perm[x] if perm else x for x in legs) for legs in lifted)


def mirror_keys(lifted: tuple[tuple[str, ...], ...], maps: list[dict[str, str]]) -> set[tuple[frozenset[str], ...]]:
    """The keys of a sequence and of its mirror images (:func:`mirror_maps`)."""
    return {sequence_key(lifted)} | {sequence_key(lifted, m) for m in maps}


def _mirror_groups(cands: list[Candidate], maps: list[dict[str, str]]) -> list[list[Candidate]]:
    """Candidates (best first) grouped with their mirror images: a reflected sequence at the same cost."""
    groups: list[list[Candidate]] = []
    for c in cands:
        for g in groups:
            o = g[0]
            if (abs(c.cost - o.cost) <= _SAME_COST * max(1.0, abs(o.cost))
                    and any(sequence_key(c.sequence.lifted) == sequence_key(o.sequence.lifted, m) for m in maps)):
                g.append(c)
                break
        else:
            groups.append([c])
    return groups


def _checked(scenario: Scenario, result: PlanResult, cand: Candidate, kin: RobotKinematics
             ) -> tuple[Plan, list, list]:  # type: ignore[type-arg]
    """One candidate exported, its rounds' margins, and what verification says about it."""
    margins: list = []  # type: ignore[type-arg]
    plan = plan_from_candidate(scenario, result, cand, kin, margins)
    # physics first, with no margin limit: a fragile plan is "below", not "rejected"
    physics = dataclasses.replace(plan, parameters=dataclasses.replace(plan.parameters, min_margin=0.0))
    return plan, margins, verify_plan(physics, kin=kin, margins=margins)


_CHECK: dict[str, object] = {}  # per checking process: what it inherited through fork


def _check_one(k: int) -> tuple[Plan, list, list]:  # type: ignore[type-arg]
    return _checked(_CHECK["scenario"], _CHECK["result"], _CHECK["cands"][k], _CHECK["kin"])  # type: ignore[index, arg-type]


def _all_checked(scenario: Scenario, result: PlanResult, cands: list[Candidate], kin: RobotKinematics,
                 workers: int) -> list[tuple[Plan, list, list]]:  # type: ignore[type-arg]
    """:func:`_checked` for each candidate, in order; in ``workers`` forked processes when more
    than one (9 candidates of the nominal wall: 27 margin LPs and 9 verifications, about 0.3 s)."""
    workers = min(workers, len(cands))
    if workers <= 1 or "fork" not in mp.get_all_start_methods():
        return [_checked(scenario, result, c, kin) for c in cands]
    _CHECK.update(scenario=scenario, result=result, cands=cands, kin=kin)
    try:
        with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("fork")) as pool:
            return list(pool.map(_check_one, range(len(cands))))
    finally:
        _CHECK.clear()


def _verified(scenario: Scenario, result: PlanResult, kin: RobotKinematics, workers: int = 1
              ) -> tuple[list[Ranked], list[tuple[str, list[str]]]]:
    """Export, verify and measure the first member of each mirror group."""
    kept, rejected = [], []
    groups = _mirror_groups(list(result.candidates), mirror_maps(scenario.robot))
    checked = _all_checked(scenario, result, [g[0] for g in groups], kin, workers)
    for group, (plan, margins, violations) in zip(groups, checked):
        cand = group[0]
        if violations:
            rejected.append((cand.sequence.name, [str(v) for v in violations]))
            continue
        kept.append(Ranked(cand, plan, [m.margin for m in margins], [m.weakest for m in margins], group[1:]))
    return kept, rejected


def supported_sequences(scenario: Scenario, rounds: int, min_legs: int = 3) -> list[tuple[float, list[list[str]]]]:
    """Every way to move each leg once in ``rounds`` rounds that keeps ``min_legs`` supports in each
    round, with a score (the least support margin of its stances, no torque limits, body at a
    guessed pose: the initial COM shifted by the feet's mean travel so far), best first.

    With switchability and M >= 3 a round's supports are the legs the alternating load pattern
    loads (:func:`planner.screen.load_pattern`, which :func:`planner.fixed.solve_fixed_sequence`
    imposes): with 2K = N it is the only pattern that keeps K supports in every round. None when
    some leg's goal is beyond its foot step limit (no sequence that moves each leg once keeps it)."""
    robot = scenario.robot
    legs = list(robot.leg_names)
    if _needs_two_steps(scenario):
        return []
    alternate = scenario.planner.switchability and rounds >= 3
    by_name = {s.name: s for s in scenario.surfaces}
    p0 = {leg: np.asarray(scenario.initial_feet[leg].p) for leg in legs}
    pg = {leg: np.asarray(scenario.goal_feet[leg].p) for leg in legs}
    c0 = np.asarray(scenario.initial_com)
    shift = np.mean([pg[leg] - p0[leg] for leg in legs], axis=0)
    s = scenario.planner
    length = characteristic_length([leg.mount_xyz for leg in robot.legs], robot.com)
    out = []
    memo: dict[tuple[int, tuple[tuple[str, bool], ...]], float] = {}  # a round's stance recurs across sequences
    for assign in itertools.product(range(1, rounds + 1), repeat=len(legs)):
        lifted = [[leg for leg, r in zip(legs, assign) if r == j] for j in range(1, rounds + 1)]
        loaded = load_pattern(np.array(assign), rounds, alternate=alternate)  # (M+1, N)
        if any(not x for x in lifted) or loaded[1:].sum(axis=1).min() < min_legs:
            continue
        score = np.inf
        for j in range(1, rounds + 1):
            # its loaded legs (not moving in round j; with switchability also unloaded where the pattern says)
            stance = tuple((leg, r < j) for leg, r, on in zip(legs, assign, loaded[j]) if on)
            if (j, stance) not in memo:
                contacts = []
                for leg, arrived in stance:
                    fs = scenario.goal_feet[leg] if arrived else scenario.initial_feet[leg]
                    if fs.surface is None:
                        continue
                    surf = by_name[fs.surface]
                    contacts.append(Contact(np.asarray(fs.p), surf.rotation, surf.mu / s.s_mu))
                com = c0 + shift * (j / rounds)
                memo[(j, stance)] = support_margin(contacts, com, robot.mass, robot.gravity, length).margin
            score = min(score, memo[(j, stance)])
        out.append((float(score), lifted))
    out.sort(key=lambda x: -x[0])
    return out


def _needs_two_steps(scenario: Scenario) -> bool:
    """Some leg's goal lies beyond its foot step limit: it cannot get there in one move."""
    lim = scenario.planner.step_limits
    return any(np.linalg.norm(np.subtract(scenario.goal_feet[leg].p, scenario.initial_feet[leg].p)) > lim.foot_of(leg)
               for leg in scenario.robot.leg_names)


def _fallback(scenario: Scenario, result: PlanResult, limit: float, tries: int,
              kin: RobotKinematics, problem: TransitionProblem | None = None) -> tuple[list[Ranked], list[str]]:
    """Solve the most promising well-supported sequences with contacts imposed, until one is safe."""
    from planner.fixed import solve_fixed_sequence
    from planner.problem import ProblemStructure, build_problem, fits
    from planner.solve import to_candidate

    s = result.settings
    if _needs_two_steps(scenario):
        return [], ["(not tried: a leg's goal is beyond its foot step limit, and the fallback's sequences move "
                    "each leg once)"]
    seen = {sequence_key(c.sequence.lifted) for c in result.candidates}
    maps = mirror_maps(scenario.robot)
    if problem is None or not fits(problem, scenario):  # the search's solver when given (a sweep's cell)
        problem = build_problem(scenario, ProblemStructure.from_settings(s))
    found, notes = [], []
    for score, lifted in supported_sequences(scenario, s.rounds):
        if len(notes) >= tries:
            break
        if score <= limit or sequence_key(lifted) in seen:  # hopeless, or the search found it already
            continue
        seen.update(mirror_keys(lifted, maps))  # a mirror image is no new hope
        name = " / ".join(" ".join(x) for x in lifted)
        res = solve_fixed_sequence(problem, s, lifted)
        if not res.success:
            notes.append(f"{name}: infeasible ({res.status})")
            continue
        cand = to_candidate(problem, s, res)
        saved = result.candidates
        result.candidates = [cand]
        kept, rejected = _verified(scenario, result, kin)
        result.candidates = saved
        if rejected:
            notes.append(f"{name}: fails verification")
            continue
        r = kept[0]
        notes.append(f"{name}: least margin {r.min_margin:.3f}")
        if r.min_margin >= limit - 1e-9:
            found.append(r)
            break
    return found, notes


def select_candidates(scenario: Scenario, result: PlanResult, *, fallback_tries: int = 6,
                      problem: TransitionProblem | None = None, workers: int = 1) -> Selection:
    """Verify, measure, filter, re-rank and merge the candidates of ``result`` (module docstring).

    ``fallback_tries`` (0: none) bounds the imposed-sequence solves tried when the search found no
    safe plan; ``problem``, the solver the search used, saves the fallback a rebuild. ``workers``:
    processes that export and verify the candidates (1: in this process; the answer is the same).
    ``result.candidates`` is left as the recommendable candidates, best first, so that
    code that reads it (JSON output, export) sees only plans `silvia plan` stands behind.
    """
    robot = scenario.robot
    limit = result.settings.margin_limit(robot)
    robot_limit = robot.toe_contact.min_margin
    kin = RobotKinematics(robot)
    kept, rejected = _verified(scenario, result, kin, workers)
    ok = [r for r in kept if r.min_margin >= limit - 1e-9]
    below = [r for r in kept if r.min_margin < limit - 1e-9]
    ok.sort(key=lambda r: (r.min_margin < robot_limit - 1e-9, r.candidate.cost))
    below.sort(key=lambda r: r.candidate.cost)
    notes: list[str] = []
    t0 = time.perf_counter()
    if not ok and below and fallback_tries > 0:
        extra, notes = _fallback(scenario, result, limit, fallback_tries, kin, problem)
        ok += extra
    fallback_time = time.perf_counter() - t0 if notes else 0.0
    ranked = ok
    result.candidates = [r.candidate for r in ranked]
    if ranked:
        status = "solved"
    elif below:
        status = "unsafe"
    else:
        status = "infeasible"
    if result.status == "solved" and not kept:
        result.diagnosis = Diagnosis([], {}, False, "the planner's solutions all fail exact verification "
                                     "(see 'rejected' below); the planning model is not conservative here")
    if status != "solved":
        result.status = "infeasible"
    log.info("%d candidates: %d recommendable, %d below margin %g, %d failed verification",
             len(kept) + len(rejected), len(ranked), len(below), limit, len(rejected))
    return Selection(status, ranked, below, rejected, limit, robot_limit, notes, fallback_time)
