"""Initial guesses for the transition NLP.

Start 0 interpolates every foot linearly from its initial to its goal position (no sequence is
assumed). The other starts are stratified over sequence types: start k takes the k-th composition
of the N legs into M rounds (how many legs move in each round: for M = 2 that is 1-5, 2-4, 3-3,
4-2, 5-1, cycling), and a seeded generator picks which legs. When a leg cannot reach its goal
in one toe step, the sequence is a base cycle of M/k rounds repeated k times, each leg moving 1/k
of the way each time (planner.screen.guess_steps). So the starts spread over every kind
of sequence instead of favouring one; starts of the same type take distinct legs. Joint angles come from inverse kinematics; forces start at
an even share of the weight on the surface each foot touches.
"""

from __future__ import annotations

import itertools

import numpy as np

import planner.leg_reach as leg_reach
from planner.stepping import route_through_stones
from planner.problem import TransitionProblem
from planner.screen import guess_steps, load_pattern, screen_sequence, step_fraction
from silvia.scenario import PlannerSettings

__all__ = ["compositions", "initial_guess", "start_load_pattern", "start_move_rounds"]


def _foot_surface(problem: TransitionProblem, p: np.ndarray, tol: float = 1e-3) -> int | None:
    for s, surf in enumerate(problem.surfaces):
        if abs(float(surf.distance(p))) < tol and surf.contains(p, tol=tol):
            return s
    return None


def compositions(n: int, m: int) -> list[tuple[int, ...]]:
    """Every way to write n as an ordered sum of m parts >= 1 (all parts >= 0 when n < m)."""
    low = 1 if n >= m else 0
    if m == 1:
        return [(n,)] if n >= low else []
    return [(k,) + rest for k in range(low, n - low * (m - 1) + 1) for rest in compositions(n - k, m - 1)]


def _support_margin_2d(points: np.ndarray, c: np.ndarray) -> float:
    """Signed horizontal distance of ``c`` (2,) inside the convex hull of ``points`` (k, 2):
    positive inside, zero on its boundary (two collinear supports), negative outside."""
    k = len(points)
    if k == 0:
        return -np.inf
    if k >= 3:
        # hull edges: pairs with every other point on one side; margin = least distance to them
        i, j = np.triu_indices(k, 1)
        d = points[j] - points[i]
        n = np.stack([-d[:, 1], d[:, 0]], axis=1)
        norm = np.linalg.norm(n, axis=1)
        ok = norm > 1e-12
        n, i, norm = n[ok] / norm[ok, None], i[ok], norm[ok]
        side = np.einsum("ek,epk->ep", n, points[None, :, :] - points[i][:, None, :])
        pos, neg = (side > 1e-12).any(axis=1), (side < -1e-12).any(axis=1)
        edge = pos ^ neg  # all others strictly on one side (collinear sets have no such edge)
        if edge.any():
            sign = np.where(pos[edge], 1.0, -1.0)
            return float(np.min(sign * np.einsum("ek,ek->e", n[edge], c[None] - points[i[edge]])))
    d = points - points[0]
    u = d[np.argmax(np.linalg.norm(d, axis=1))]
    if np.linalg.norm(u) < 1e-12:
        return -float(np.linalg.norm(c - points[0]))
    t = d @ u / (u @ u)
    a, b = points[0] + t.min() * u, points[0] + t.max() * u
    s = np.clip((c - a) @ (b - a) / max((b - a) @ (b - a), 1e-24), 0.0, 1.0)
    return -float(np.linalg.norm(c - (a + s * (b - a))))


def _guess_support_score(problem: TransitionProblem, move_round: np.ndarray, loaded: np.ndarray) -> float:
    """How plausible a guessed sequence is quasi-statically: the least, over rounds 1..M, margin of
    the guessed COM inside the horizontal hull of the legs loaded that round (their positions as
    the guess places them). Used only to order which sequences the starts try first."""
    sc = problem.scenario
    p0 = np.array([sc.initial_feet[leg].p for leg in problem.legs])
    pg = np.array([sc.goal_feet[leg].p for leg in problem.legs])
    c0 = np.array(sc.initial_com)
    worst = np.inf
    frac = step_fraction(move_round, problem.M, guess_steps(problem))[0]
    for j in range(1, problem.M + 1):
        p = p0 + frac[j][:, None] * (pg - p0)
        com = c0[:2] + p.mean(axis=0)[:2] - p0.mean(axis=0)[:2]
        worst = min(worst, _support_margin_2d(p[loaded[j]][:, :2], com))
    return worst


_MARGIN_BUDGET = 120  # hull margins computed per sequence type: M rounds each, for a seeded subset of assignments
_SORTED_TYPES = 20  # sequence types are ordered by plausibility only when there are at most this many
_SCREENED_PER_TYPE = 12  # guessed sequences of one type screened (planner.screen) before the type is given up


def _pattern(problem: TransitionProblem, move_round: np.ndarray) -> np.ndarray:
    """Which legs the guess loads in each round (alternating when switchability is on)."""
    return load_pattern(move_round, problem.M, alternate=problem.structure.switchability, steps=guess_steps(problem))


def _ranked_assignments(problem: TransitionProblem, counts: tuple[int, ...], seed: int) -> tuple[list[tuple[int, ...]], float]:
    """Leg assignments of one sequence type, the most plausible first (ties in a seeded order),
    and the best score."""
    labels = np.repeat(np.arange(1, len(counts) + 1), counts)
    assignments = sorted(set(itertools.permutations(labels)))
    order = np.random.default_rng([seed, *counts]).permutation(len(assignments))
    n_scored = max(1, _MARGIN_BUDGET // problem.M)
    head, tail = order[:n_scored], order[n_scored:]
    scores = np.array([_guess_support_score(problem, np.array(assignments[k]), _pattern(problem, np.array(assignments[k])))
                       for k in head])
    rank = np.argsort(-np.round(scores, 9), kind="stable")
    return [assignments[k] for k in np.concatenate([head[rank], tail])], float(scores.max())


def _screen_key(settings: PlannerSettings) -> tuple[object, ...]:
    """What the guesses depend on besides the problem (the screen reads S_mu, the body step
    limits and the minimum support)."""
    return (settings.seed, settings.s_mu, settings.step_limits.body, settings.min_support_legs)


def _stratified_move_rounds(problem: TransitionProblem, settings: PlannerSettings, start: int) -> np.ndarray:
    key = ("move_rounds", start, _screen_key(settings), settings.starts)
    if key not in problem.memo:  # the ranking is the same for every start: compute it once
        problem.memo[key] = _compute_move_rounds(problem, settings, start)
    return problem.memo[key].copy()


def _least_loaded(problem: TransitionProblem, counts: tuple[int, ...]) -> int:
    """Fewest legs the pattern of a sequence type loads in any round 1..M (which legs aside)."""
    mr = np.repeat(np.arange(1, len(counts) + 1), counts)
    return int(_pattern(problem, mr)[1:].sum(axis=1).min())


def _compute_move_rounds(problem: TransitionProblem, settings: PlannerSettings, start: int) -> np.ndarray:
    """Start k >= 1: the (k-1) mod C-th of the C sequence types (compositions of the legs into
    rounds) that have a guess passing the screen, the quasi-statically most plausible types first;
    within a type the (k-1) // C-th most plausible leg assignment that passes the screen (the COM
    deepest inside the loaded legs' hull in every round; ties in an order shuffled by the seed).
    Types whose first ``_SCREENED_PER_TYPE`` guesses all fail the screen are not guessed; when no
    type passes, the types are cycled unscreened."""
    memo = problem.memo
    seed = settings.seed
    tkey = ("types", _screen_key(settings), settings.starts)
    if tkey not in memo:
        comps = compositions(problem.N, problem.M // guess_steps(problem))  # of the base cycle
        if len(comps) <= _SORTED_TYPES:
            best = [_ranked(problem, c, seed)[1] for c in comps]
            comps = [comps[i] for i in np.argsort(-np.round(best, 9), kind="stable")]
        else:  # too many to score: the types whose every round keeps the most legs loaded first
            comps = [comps[i] for i in np.argsort([-_least_loaded(problem, c) for c in comps], kind="stable")]
        need = max(1, settings.starts - 1)
        viable = []
        for c in comps:
            if c and _passing(problem, settings, c, 1):
                viable.append(c)
                if len(viable) >= need:
                    break
        memo[tkey] = viable or comps
    comps = memo[tkey]
    counts = comps[(start - 1) % len(comps)]
    repeat = (start - 1) // len(comps)
    passing = _passing(problem, settings, counts, repeat + 1)
    if passing:
        return np.array(passing[repeat % len(passing)], dtype=int)
    ranked, _ = _ranked(problem, counts, seed)
    return np.array(ranked[repeat % len(ranked)], dtype=int)


def _passing(problem: TransitionProblem, settings: PlannerSettings, counts: tuple[int, ...], n: int) -> list[tuple[int, ...]]:
    """The first ``n`` ranked assignments of a type that pass the screen (fewer when the type has
    fewer, or when ``_SCREENED_PER_TYPE`` of its guesses have failed it)."""
    key = ("passing", counts, _screen_key(settings))
    ranked, _ = _ranked(problem, counts, settings.seed)
    done, ok = problem.memo.get(key, (0, []))
    while len(ok) < n and done < len(ranked) and done - len(ok) < _SCREENED_PER_TYPE:
        mr = np.array(ranked[done], dtype=int)
        if screen_sequence(problem, settings, mr, _pattern(problem, mr), steps=guess_steps(problem)).ok:
            ok = ok + [ranked[done]]
        done += 1
    problem.memo[key] = (done, ok)
    return ok


def _ranked(problem: TransitionProblem, counts: tuple[int, ...], seed: int) -> tuple[list[tuple[int, ...]], float]:
    key = ("assignments", counts, seed)
    if key not in problem.memo:
        problem.memo[key] = _ranked_assignments(problem, counts, seed)
    return problem.memo[key]


def start_move_rounds(problem: TransitionProblem, settings: PlannerSettings, start: int) -> np.ndarray | None:
    """The sequence a start guesses (round in which each leg moves), or None for start 0."""
    if start == 0:
        return None
    return _stratified_move_rounds(problem, settings, start)


def start_load_pattern(problem: TransitionProblem, settings: PlannerSettings, start: int) -> np.ndarray | None:
    """(M+1, N) bool: the rounds in which a start's guessed sequence loads each leg (None: start 0)."""
    mr = start_move_rounds(problem, settings, start)
    return None if mr is None else _pattern(problem, mr)


def initial_guess(problem: TransitionProblem, settings: PlannerSettings, start: int,
                  move_round: np.ndarray | None = None, *, jitter: bool | None = None,
                  loaded: np.ndarray | None = None, steps: int | None = None,
                  toes: np.ndarray | None = None) -> np.ndarray:
    """A primal starting point for start number ``start`` (0 = deterministic interpolation).

    ``move_round`` (N,) forces the round (1..M) in which each leg moves, instead of drawing it.
    ``jitter`` perturbs the body pose and the moving feet (seeded by the start); by default only
    drawn guesses are perturbed. ``loaded`` (M+1, N) bool: legs to load in each round (default:
    every foot that stands on a surface and does not move). ``steps``: moves per leg
    (:func:`planner.screen.step_fraction`; default: :func:`planner.screen.guess_steps` for a drawn
    sequence, 1 for a given one). ``toes`` (M+1, N, 3): the toe path itself (a sequence in which a
    leg moves more than once, :mod:`planner.stepping_starts`); the moving feet are then not jittered.
    """
    sc = problem.scenario
    M, N = problem.M, problem.N
    rng = np.random.default_rng([settings.seed, start])
    p0 = np.array([sc.initial_feet[leg].p for leg in problem.legs])
    pg = np.array([sc.goal_feet[leg].p for leg in problem.legs])
    c0 = np.array(sc.initial_com)
    r0 = np.array(sc.initial_rpy)

    if toes is not None:
        p, frac = np.array(toes, dtype=float), np.zeros((M + 1, N))
    elif start == 0 and move_round is None:
        frac = np.tile((np.arange(M + 1) / M)[:, None], (1, N))  # (M+1, N)
    else:
        if move_round is None:
            move_round = _stratified_move_rounds(problem, settings, start)
            steps = guess_steps(problem) if steps is None else steps
        frac = step_fraction(move_round, M, steps or 1)[0]
    if toes is None:
        p = p0[None] + frac[..., None] * (pg - p0)[None]  # (M+1, N, 3)
        p = route_through_stones(problem, p, frac)  # a leg whose goal is beyond its step limit lands on the way

    # body: follow the feet's mean horizontal position, keep the initial height
    shift = p.mean(axis=1) - p0.mean(axis=0)
    com = c0[None] + np.column_stack([shift[:, 0], shift[:, 1], np.zeros(M + 1)])
    rpy = np.tile(r0, (M + 1, 1))
    if jitter is None:
        jitter = start > 0 and move_round is None
    if jitter:
        com[1:] += rng.normal(0.0, 0.02, size=(M, 3))
        rpy[1:] += rng.normal(0.0, 0.03, size=(M, 3))
        p[1:] += rng.normal(0.0, 0.005, size=(M, N, 3)) * (frac[1:, :, None] * (1 - frac[1:, :, None]) > 0)
    com = leg_reach.into_spheres(problem, settings, com, rpy, p)  # a leg's own reach sphere holds at the guess

    x = np.zeros(problem.var.n)
    ix = problem.var.index
    x[ix["com"]] = com[1:]
    x[ix["rpy"]] = rpy[1:]
    x[ix["p"]] = p[1:]
    if "q" in ix:
        for i, leg in enumerate(problem.legs):
            # every round of a leg in one batched (closed-form when the chain allows it) IK call;
            # an unreachable target keeps the closest in-limit posture, which the solver then fixes
            q, _ = problem.kin[leg].ik_batch(problem.kin.to_body(com, rpy, p[:, i]))
            x[ix["q"][:, i, : problem.nq[i]]] = q

    # forces: an even share of the weight, normal to the surface a foot rests on (the least-norm
    # forces that balance the weight about the guessed COM took 127 iterations against 119 over
    # five fixed sequences, docs/planner.md)
    F = np.zeros((M + 1, N, problem.S, 3))
    names = [x.name for x in problem.surfaces]
    for j in range(M + 1):
        on = [(i, _foot_surface(problem, p[j, i])) for i in range(N)]
        if j > 0:
            moving = np.linalg.norm(p[j] - p[j - 1], axis=1) > 1e-6
            on = [(i, s) for i, s in on if not moving[i]]
            if loaded is not None:
                on = [(i, s) for i, s in on if loaded[j, i]]
        on = [(i, s) for i, s in on if s is not None]
        if j == 0:
            on = [(i, names.index(sc.initial_feet[leg].surface)) for i, leg in enumerate(problem.legs)]
        for i, s in on:
            F[j, i, s, 2] = 1.0 / max(len(on), 1)
    x[ix["F"]] = F
    if "support" in ix:
        x[ix["support"]] = (F[1:, :, :, 2].sum(axis=2) > 0).astype(float)
    problem.obstacle_terms.guess(problem, x)
    problem.landing_terms.canonical(problem, settings, x)
    return x
