"""Imposed contact sequences in which a leg may move twice (ground, stepping stone, goal).

``planner.fixed`` imposes sequences that move every leg once, straight to its goal. The steps
scenario's sequences (the paper's 3-3-3 and 3-1-2-2) move LF and LR twice: onto a brick, then to
the wall. :func:`solve_stepping_sequence` imposes which legs move in which round and which surface
each may load; where a leg lands between its two moves is left to the NLP.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from planner.guess import initial_guess
from planner.fixed import pin_toe, run_stages
from planner.stepping import stepping_stone

__all__ = ["solve_stepping_sequence", "solve_stone_routed", "stepping_sequence_bounds", "stone_routed_moves"]


def stepping_sequence_bounds(problem: Any, settings: Any, moves: dict[str, list[int]],
                             stones: dict[str, np.ndarray] | None = None) -> tuple[np.ndarray, ...]:
    """Bounds that impose a sequence in which a leg may move twice (``moves``: leg -> its move
    rounds). Before its first move a leg stands at its initial toe, after its last at its goal; in
    a move round it carries nothing; between two moves its toe is free but may load only the
    surface of its stepping stone (or of its goal, when it has none). Every toe is pinned: at its
    stepping stone (``planner.stepping.stepping_stone``) between two moves (a leg without one
    waits at its goal); ``stones`` (leg -> point of a surface) replaces that default stone.
    The NLP chooses the body poses, joint angles and forces."""
    sc = problem.scenario
    lbx, ubx, lbg, ubg = problem.bounds(settings)
    for i, leg in enumerate(problem.legs):
        mv = sorted(moves[leg])
        stone = stones[leg] if stones and leg in stones else stepping_stone(sc, leg)
        via = sc.goal_feet[leg].surface
        if stone is not None:
            via = next(s.name for s in problem.surfaces if abs(float(s.distance(stone))) < 1e-6 and s.contains(stone, 1e-6))
        for j in range(1, problem.M + 1):
            if j < mv[0]:
                p, allowed = sc.initial_feet[leg].p, sc.initial_feet[leg].surface
            elif j >= mv[-1]:
                p, allowed = sc.goal_feet[leg].p, sc.goal_feet[leg].surface
            else:
                p, allowed = (stone if stone is not None else sc.goal_feet[leg].p), via
            pin_toe(problem, lbx, ubx, j, i, np.asarray(p), None if j in mv else allowed)
    problem.landing_terms.freeze(lbx, ubx)  # the toes are imposed: the landing memory is not needed
    return lbx, ubx, lbg, ubg


def solve_stepping_sequence(problem: Any, settings: Any, lifted: list[list[str]], *, retries: int = 2) -> Any:
    """Solve the sequence ``lifted`` (legs moving in each round; a leg may appear in two rounds,
    its first move landing on its stepping stone). The contact surfaces and footholds are imposed;
    the body, the joint angles and the forces are the NLP's: one smooth solve, like
    ``planner.fixed``. Returns the :class:`planner.results.StartResult`."""
    if settings.switchability and problem.M >= 3:
        raise ValueError("an imposed sequence does not enforce switchability when M >= 3; turn it off")
    if len(lifted) != problem.M:
        raise ValueError(f"the sequence has {len(lifted)} rounds, the problem {problem.M}")
    moves: dict[str, list[int]] = {leg: [] for leg in problem.legs}
    for j, legs in enumerate(lifted, start=1):
        for leg in legs:
            moves[leg].append(j)
    never = [leg for leg, mv in moves.items() if not mv]
    if never:
        raise ValueError(f"legs {never} never move; every leg must reach its goal")
    bounds = stepping_sequence_bounds(problem, settings, moves)
    mr = np.array([moves[leg][-1] if stepping_stone(problem.scenario, leg) is not None else moves[leg][0]
                   for leg in problem.legs])
    res = None
    for k in range(1 + retries):  # IPOPT is local: a failure from one guess proves little
        x0 = np.clip(initial_guess(problem, settings, 1 + k, mr, jitter=k > 0), bounds[0], bounds[1])
        res = run_stages(problem, settings, 1 + k, x0, bounds, [(1.0, 0.0)], kind="smooth")
        if res.success:
            break
    return res


def stone_routed_moves(problem: Any, settings: Any, mr: np.ndarray) -> dict[str, list[int]] | None:
    """A start's guessed sequence (move round per leg, ``mr``) with every leg that needs a
    stepping stone moving twice, as :func:`planner.stepping.route_through_stones` routes the
    start's raw guess: onto its stone in round 1 and on to its goal in its own round (at least
    round 3, so that it stands on the stone in between). None when no leg needs a stone, or there
    are too few rounds, or switchability is on (an imposed sequence does not enforce it)."""
    if problem.M < 3 or settings.switchability:
        return None
    stones = {leg: stepping_stone(problem.scenario, leg) for leg in problem.legs}
    if all(w is None for w in stones.values()):
        return None
    return {leg: ([1, max(int(r), 3)] if stones[leg] is not None else [int(r)])
            for leg, r in zip(problem.legs, mr)}


def solve_stone_routed(problem: Any, settings: Any, mr: np.ndarray, start: int, *,
                       relax: frozenset[str] = frozenset()) -> Any:
    """The presolve of a start whose guessed sequence moves a leg farther than its step limit
    allows (every such presolve with straight moves is infeasible by construction): the sequence
    routed through the stepping stones (:func:`stone_routed_moves`), solved like
    :func:`solve_stepping_sequence` with the iteration cap of a presolve, each stone leg carrying
    at least ``min_support.force`` on its stone in the round after it lands (so that the plan
    keeps ``land_between_moves``). Returns the StartResult, or None when no routing applies."""
    moves = stone_routed_moves(problem, settings, mr)
    if moves is None:
        return None
    lbx, ubx, lbg, ubg = stepping_sequence_bounds(problem, settings, moves)
    if relax:
        lo, hi, lbg, ubg = problem.bounds(settings, relax=relax)
        keep = lbx == ubx  # the imposed toes and forces stay imposed
        lbx, ubx = np.where(keep, lbx, lo), np.where(keep, ubx, hi)
    F = problem.var.index["F"]
    for i, leg in enumerate(problem.legs):
        mv = moves[leg]
        if len(mv) > 1:  # stands on its stone (the one surface the bounds leave it) after landing
            j = mv[0] + 1
            free = np.nonzero(ubx[F[j, i, :, 2]] > 0)[0]
            if free.size == 1:
                lbx[F[j, i, int(free[0]), 2]] = settings.min_support_force
    last = np.array([mv[-1] for mv in (moves[leg] for leg in problem.legs)])
    x0 = np.clip(initial_guess(problem, settings, start, last, jitter=False), lbx, ubx)
    return run_stages(problem, settings, start, x0, (lbx, ubx, lbg, ubg), [(1.0, 0.0)], kind="quick")
