"""Starts for scenarios in which some leg must land on the way: stepping-stone sequences.

When a leg's goal is beyond its foot step limit (the steps scenario's LF and LR: 0.25 m at 0.2 m
per round) every guessed sequence that moves each leg once is infeasible, and the homotopy from
such a guess has to invent the intermediate foothold and the landing by itself (the free search
converged in 1 of 8 starts at M = 3, and at M = 4 only to plans that wait in the air). Here each
start instead guesses a sequence in which every such leg moves twice, onto its stepping
stone (:func:`planner.stepping.stepping_stone`) and on to its goal, standing on the stone in the
round after it lands, and every other leg once. The guesses are generic: **every** assignment of
move rounds (the two moves of a stone leg at least two rounds apart, so that it can stand
between them) is scored by how deep the guessed COM lies inside the loaded legs' horizontal hull
in its worst round (the same plausibility order as :mod:`planner.guess`), those with no margin
(fewer than three supports) are dropped, and the starts take them type by type (how many legs
move in each round), the most plausible types first. No sequence is preferred by name.

Each start's sequence is solved first with its contacts and footholds imposed
(:func:`planner.stepped.stepping_sequence_bounds`, the presolve); a feasible one is a
complementary point that keeps the landing rule, and the homotopy goes on from it (it may still
move the footholds, the loads and the sequence). An infeasible one leaves the start the stepping
guess itself, from which the whole homotopy runs.
"""

from __future__ import annotations

import itertools
import logging
from typing import Any

import numpy as np

from planner.fixed import run_stages
from planner.guess import _support_margin_2d, initial_guess
from planner.screen import guess_steps, screen_sequence
from planner.stepped import stepping_sequence_bounds
from planner.stepping import stepping_stone, stepping_stones

__all__ = ["stone_loads", "stone_moves", "stone_points", "stone_presolve", "stone_sequences"]

log = logging.getLogger(__name__)

_BUDGET = 6000  # assignments scored; beyond this a seeded sample of them
_SCREEN_BUDGET = 400  # screen LPs (a few ms each) spent choosing the starts' sequences and stones


def _stones(problem: Any) -> dict[str, np.ndarray | None]:
    if "stepping_stones" not in problem.memo:
        problem.memo["stepping_stones"] = {leg: stepping_stone(problem.scenario, leg) for leg in problem.legs}
    return problem.memo["stepping_stones"]


def applies(problem: Any, settings: Any) -> bool:
    """Some leg needs a stone, there are rounds for move-stand-move, and the ordinary guesses do not
    already step every leg within its limit (a repeated base cycle, :func:`planner.screen.guess_steps`).
    With switchability the sequences load each leg in alternate rounds (:func:`stone_loads`)."""
    return (problem.M >= 3 and guess_steps(problem) == 1
            and any(w is not None for w in _stones(problem).values()))


def stone_loads(problem: Any, moves: dict[str, tuple[int, ...]], alternate: bool) -> np.ndarray:
    """(M+1, N) bool: the rounds in which a stepping sequence loads each leg. Never in a move round;
    round 0 loads every leg. With ``alternate`` (switchability: no leg loaded in rounds j-1 and j,
    j >= 2) a leg is loaded in the rounds of each stretch between moves that lie an odd number of
    rounds after the stretch's move (before its first move: an odd number before it), which for one
    move is :func:`planner.screen.load_pattern`; so a stone leg stands on its stone the round after
    it lands. Without it, in every round it does not move."""
    M = problem.M
    out = np.ones((M + 1, problem.N), dtype=bool)
    for i, leg in enumerate(problem.legs):
        mv = sorted(moves[leg])
        for j in range(1, M + 1):
            if j in mv:
                out[j, i] = False
            elif alternate:
                before = [m for m in mv if m < j]
                d = j - before[-1] if before else mv[0] - j
                out[j, i] = d % 2 == 1
    return out


def _toes(problem: Any, moves: dict[str, tuple[int, ...]],
          stones: dict[str, np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(M+1, N, 3) toe path and (M+1, N) moving flags of a stepping sequence (``stones``: each stone
    leg's foothold between its moves; default the shortest-path one, :func:`planner.stepping.stepping_stone`)."""
    sc, M = problem.scenario, problem.M
    stones = {**_stones(problem), **(stones or {})}
    p = np.zeros((M + 1, problem.N, 3))
    moving = np.zeros((M + 1, problem.N), dtype=bool)
    for i, leg in enumerate(problem.legs):
        mv = moves[leg]
        p0, pg = np.asarray(sc.initial_feet[leg].p), np.asarray(sc.goal_feet[leg].p)
        for j in range(M + 1):
            p[j, i] = p0 if j < mv[0] else pg if j >= mv[-1] else stones[leg]
            moving[j, i] = j in mv
    return p, moving


def _score(problem: Any, p: np.ndarray, loaded: np.ndarray) -> float:
    sc = problem.scenario
    c0 = np.asarray(sc.initial_com)
    worst = np.inf
    for j in range(1, problem.M + 1):
        com = c0[:2] + p[j].mean(axis=0)[:2] - p[0].mean(axis=0)[:2]
        worst = min(worst, _support_margin_2d(p[j][loaded[j]][:, :2], com))
    return worst


def _memo_key(settings: Any) -> tuple[Any, ...]:
    """What the sequences depend on besides the problem (the screen reads S_mu, the body steps, the radii)."""
    return (settings.seed, settings.starts, settings.s_mu, settings.step_limits.body,
            settings.reach_radius_per_leg, settings.switchability)


def stone_sequences(problem: Any, settings: Any) -> list[dict[str, tuple[int, ...]]]:
    """Every plausible stepping sequence (leg -> its move rounds), in the order the starts take them."""
    key = ("stone_sequences", *_memo_key(settings))
    if key in problem.memo:
        return problem.memo[key]
    out: list[dict[str, tuple[int, ...]]] = []
    if applies(problem, settings):
        M, stones = problem.M, _stones(problem)
        choices = []
        for leg in problem.legs:
            if stones[leg] is not None:
                choices.append([(a, b) for a in range(1, M + 1) for b in range(a + 2, M + 1)])
            else:
                choices.append([(a,) for a in range(1, M + 1)])
        total = int(np.prod([len(c) for c in choices]))
        if total <= _BUDGET:
            combos: Any = itertools.product(*choices)
        else:
            rng = np.random.default_rng([settings.seed, M])
            combos = {tuple(c[int(rng.integers(len(c)))] for c in choices) for _ in range(_BUDGET)}
            combos = sorted(combos)
        by_type: dict[tuple[int, ...], list[tuple[float, dict[str, tuple[int, ...]]]]] = {}
        for combo in combos:
            moves = dict(zip(problem.legs, combo))
            p, moving = _toes(problem, moves)
            score = _score(problem, p, stone_loads(problem, moves, settings.switchability))
            if score > 1e-9:
                kind = tuple(int(n) for n in moving[1:].sum(axis=1))
                by_type.setdefault(kind, []).append((score, moves))
        for lst in by_type.values():
            lst.sort(key=lambda t: -round(t[0], 9))
        kinds = sorted(by_type, key=lambda k: -round(by_type[k][0][0], 9))
        ordered = []
        for n in range(max((len(v) for v in by_type.values()), default=0)):
            ordered += [by_type[k][n][1] for k in kinds if n < len(by_type[k])]
        # start 0 keeps the most plausible sequence with its shortest-path stones, screened or not: the
        # one start that runs the whole homotopy from its guess when that presolve fails (at M = 4 on
        # parallel-wall-steps it found the cheapest plan, 3-2-3, which no presolved start reaches)
        out = ordered[:1] + _screened(problem, settings, ordered)
        log.debug("stepping sequences: %d of %d assignments plausible, %d types, %d pass the screen",
                  len(ordered), total, len(kinds), len(out))
    problem.memo[key] = out
    return out


def _screened(problem: Any, settings: Any, ordered: list[dict[str, tuple[int, ...]]]
              ) -> list[dict[str, tuple[int, ...]]]:
    """The sequences of starts 1, 2, ...: the plausible sequences, in order, that the quasi-static screen (:func:`planner.screen.screen_sequence`:
    equilibrium inside the friction cones, body steps, reach) accepts with some choice of stones,
    each with the first such choice (the surfaces' stones, :func:`planner.stepping.stepping_stones`,
    combined shortest total path first); when every sequence has one and starts are left, the
    sequences again with their next accepted choice (start 0's own, the first sequence with the first
    choice, is not repeated); up to one per start, at most ``_SCREEN_BUDGET`` LPs.
    Measured on parallel-wall-steps, M = 3: with the bricks as stones three of the six sequences
    need more friction than the bricks have, and their presolves ran to the iteration cap."""
    options = {leg: stepping_stones(problem.scenario, leg) for leg in problem.legs}
    stone_legs = [leg for leg in problem.legs if options[leg]]
    combos = sorted(itertools.product(*[range(len(options[leg])) for leg in stone_legs]),
                    key=lambda c: (sum(_path(problem, leg, options[leg][k]) for leg, k in zip(stone_legs, c)), c))
    choices = problem.memo.setdefault(("stone_choices", *_memo_key(settings)), {0: {}})  # start 0: see the caller
    out: list[dict[str, tuple[int, ...]]] = []
    lps = 0
    tried = [1 if n == 0 else 0 for n in range(len(ordered))]  # stone choices screened per sequence (start 0 has
    #                                                            the first sequence with the first choice)
    for _ in range(len(combos)):  # pass k gives each sequence its next accepted choice of stones
        for n, moves in enumerate(ordered):
            if len(out) + 1 >= max(1, settings.starts) or lps >= _SCREEN_BUDGET:
                return out
            loaded = stone_loads(problem, moves, settings.switchability)
            last = np.array([moves[leg][-1] for leg in problem.legs])
            while tried[n] < len(combos):
                stones = {leg: options[leg][k] for leg, k in zip(stone_legs, combos[tried[n]])}
                tried[n] += 1
                p, _ = _toes(problem, moves, stones)
                lps += 1
                if screen_sequence(problem, settings, last, loaded, toes=p).ok:
                    choices[len(out) + 1] = stones
                    out.append(moves)
                    break
    return out


def _path(problem: Any, leg: str, w: np.ndarray) -> float:
    sc = problem.scenario
    return float(np.linalg.norm(w - np.asarray(sc.initial_feet[leg].p)) + np.linalg.norm(np.asarray(sc.goal_feet[leg].p) - w))


def stone_points(problem: Any, settings: Any, start: int) -> dict[str, np.ndarray]:
    """The stones of start ``start``'s stepping sequence (leg -> foothold between its moves)."""
    stone_sequences(problem, settings)
    return dict(problem.memo.get(("stone_choices", *_memo_key(settings)), {}).get(start, {}))


def stone_moves(problem: Any, settings: Any, start: int) -> dict[str, tuple[int, ...]] | None:
    """The stepping sequence start ``start`` guesses (None: none applies, or every one is taken;
    the start then guesses as usual). Start 0 takes one too: its usual guess interpolates every
    toe in every round, which breaks the landing rule in every round and cannot be a plan when a
    toe cannot reach its goal in one step (it ran 36 s of homotopy and did not converge)."""
    seqs = stone_sequences(problem, settings)
    return seqs[start] if 0 <= start < len(seqs) else None


def stone_presolve(problem: Any, settings: Any, start: int,
                   relax: frozenset[str] = frozenset()) -> tuple[np.ndarray, int, bool] | None:
    """(x0, presolve iterations, informed) for a start with a stepping sequence, or None (the
    start uses the ordinary guesses). ``informed``: x0 is the feasible presolved point."""
    moves = stone_moves(problem, settings, start)
    if moves is None:
        return None
    stones = stone_points(problem, settings, start)
    p, moving = _toes(problem, moves, stones)
    lbx, ubx, lbg, ubg = stepping_sequence_bounds(problem, settings, {k: list(v) for k, v in moves.items()}, stones)
    if relax:
        lbx2, ubx2, lbg, ubg = problem.bounds(settings, relax=relax)
        keep = lbx == ubx  # the imposed toes and forces stay imposed
        lbx = np.where(keep, lbx, lbx2)
        ubx = np.where(keep, ubx, ubx2)
    problem.landing_terms.freeze(lbx, ubx)
    for i, leg in enumerate(problem.legs):
        mv = moves[leg]
        if len(mv) > 1:  # it stands on its stone the round after it lands
            problem.landing_terms.require_load(lbx, ubx, mv[0] + 1, i)
    loaded = stone_loads(problem, moves, settings.switchability)
    if settings.switchability:  # the alternate rounds' loads imposed: the presolved point keeps switchability
        F = problem.var.index["F"]
        for j, i in zip(*np.nonzero(~loaded[1:])):
            lbx[F[j + 1, i]] = ubx[F[j + 1, i]] = 0.0
    x0 = initial_guess(problem, settings, start, jitter=False, loaded=loaded, toes=p)
    x0 = np.clip(x0, lbx, ubx)
    pre = run_stages(problem, settings, start, x0, (lbx, ubx, lbg, ubg), [(1.0, 0.0)], kind="quick")
    if pre.success and pre.x is not None:
        return problem.landing_terms.canonical(problem, settings, pre.x), pre.iterations, True
    return x0, pre.iterations, False
