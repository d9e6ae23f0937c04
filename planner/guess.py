"""Initial guesses for the transition NLP.

Start 0 interpolates every foot linearly from its initial to its goal position (no sequence is
assumed). The other starts are stratified over sequence types: start k takes the k-th composition
of the N legs into M rounds (how many legs move in each round: for M = 2 that is 1-5, 2-4, 3-3,
4-2, 5-1, cycling), and a seeded generator picks which legs. So the starts spread over every kind
of sequence instead of favouring one; starts of the same type take distinct legs. Joint angles come from inverse kinematics; forces start at
an even share of the weight on the surface each foot touches.
"""

from __future__ import annotations

import itertools

import numpy as np

from planner.stepping import route_through_stones
from planner.problem import TransitionProblem
from silvia.scenario import PlannerSettings

__all__ = ["compositions", "initial_guess", "start_move_rounds"]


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


def _guess_support_score(problem: TransitionProblem, move_round: np.ndarray) -> float:
    """How plausible a guessed sequence is quasi-statically: the least, over rounds 1..M, margin of
    the guessed COM inside the horizontal hull of the legs standing that round (their positions as
    the guess places them). Used only to order which sequences the starts try first."""
    sc = problem.scenario
    p0 = np.array([sc.initial_feet[leg].p for leg in problem.legs])
    pg = np.array([sc.goal_feet[leg].p for leg in problem.legs])
    c0 = np.array(sc.initial_com)
    worst = np.inf
    for j in range(1, problem.M + 1):
        p = np.where((j >= move_round)[:, None], pg, p0)
        com = c0[:2] + p.mean(axis=0)[:2] - p0.mean(axis=0)[:2]
        worst = min(worst, _support_margin_2d(p[move_round != j][:, :2], com))
    return worst


_MARGIN_BUDGET = 120  # hull margins computed per sequence type: M rounds each, for a seeded subset of assignments
_SORTED_TYPES = 20  # sequence types are ordered by plausibility only when there are at most this many


def _ranked_assignments(problem: TransitionProblem, counts: tuple[int, ...], seed: int) -> tuple[list[tuple[int, ...]], float]:
    """Leg assignments of one sequence type, the most plausible first (ties in a seeded order),
    and the best score."""
    labels = np.repeat(np.arange(1, problem.M + 1), counts)
    assignments = sorted(set(itertools.permutations(labels)))
    order = np.random.default_rng([seed, *counts]).permutation(len(assignments))
    n_scored = max(1, _MARGIN_BUDGET // problem.M)
    head, tail = order[:n_scored], order[n_scored:]
    scores = np.array([_guess_support_score(problem, np.array(assignments[k])) for k in head])
    rank = np.argsort(-np.round(scores, 9), kind="stable")
    return [assignments[k] for k in np.concatenate([head[rank], tail])], float(scores.max())


def _stratified_move_rounds(problem: TransitionProblem, start: int, seed: int) -> np.ndarray:
    key = ("move_rounds", start, seed)
    if key not in problem.memo:  # the ranking is the same for every start: compute it once
        problem.memo[key] = _compute_move_rounds(problem, start, seed)
    return problem.memo[key].copy()


def _compute_move_rounds(problem: TransitionProblem, start: int, seed: int) -> np.ndarray:
    """Start k >= 1: sequence type (k-1) mod C of the C compositions of the legs into rounds (the
    quasi-statically most plausible types first when there are few), and within a type the
    (k-1) // C-th most plausible leg assignment (the COM deepest inside the standing legs' hull
    in every round), ties in an order shuffled by the seed."""
    memo = problem.memo
    if ("types", seed) not in memo:
        comps = compositions(problem.N, problem.M)
        if len(comps) <= _SORTED_TYPES:
            best = [_ranked(problem, c, seed)[1] for c in comps]
            comps = [comps[i] for i in np.argsort(-np.round(best, 9), kind="stable")]
        memo[("types", seed)] = comps
    comps = memo[("types", seed)]
    counts = comps[(start - 1) % len(comps)]
    repeat = (start - 1) // len(comps)
    ranked, _ = _ranked(problem, counts, seed)
    return np.array(ranked[repeat % len(ranked)], dtype=int)


def _ranked(problem: TransitionProblem, counts: tuple[int, ...], seed: int) -> tuple[list[tuple[int, ...]], float]:
    key = ("assignments", counts, seed)
    if key not in problem.memo:
        problem.memo[key] = _ranked_assignments(problem, counts, seed)
    return problem.memo[key]


def start_move_rounds(problem: TransitionProblem, settings: PlannerSettings, start: int) -> np.ndarray | None:
    """The sequence a start guesses (round in which each leg moves), or None for start 0."""
    if start == 0:
        return None
    return _stratified_move_rounds(problem, start, settings.seed)


def initial_guess(problem: TransitionProblem, settings: PlannerSettings, start: int,
                  move_round: np.ndarray | None = None, *, jitter: bool | None = None) -> np.ndarray:
    """A primal starting point for start number ``start`` (0 = deterministic interpolation).

    ``move_round`` (N,) forces the round (1..M) in which each leg moves, instead of drawing it.
    ``jitter`` perturbs the body pose and the moving feet (seeded by the start); by default only
    drawn guesses are perturbed.
    """
    sc = problem.scenario
    M, N = problem.M, problem.N
    rng = np.random.default_rng([settings.seed, start])
    p0 = np.array([sc.initial_feet[leg].p for leg in problem.legs])
    pg = np.array([sc.goal_feet[leg].p for leg in problem.legs])
    c0 = np.array(sc.initial_com)
    r0 = np.array(sc.initial_rpy)

    if start == 0 and move_round is None:
        frac = np.tile((np.arange(M + 1) / M)[:, None], (1, N))  # (M+1, N)
    else:
        if move_round is None:
            move_round = _stratified_move_rounds(problem, start, settings.seed)
        frac = (np.arange(M + 1)[:, None] >= move_round[None, :]).astype(float)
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

    # forces: an even share of the weight, normal to the surface a foot rests on
    F = np.zeros((M + 1, N, problem.S, 3))
    for j in range(M + 1):
        on = [(i, _foot_surface(problem, p[j, i])) for i in range(N)]
        if j > 0:
            moving = np.linalg.norm(p[j] - p[j - 1], axis=1) > 1e-6
            on = [(i, s) for i, s in on if not moving[i]]
        on = [(i, s) for i, s in on if s is not None]
        if j == 0:
            on = [(i, [x.name for x in problem.surfaces].index(sc.initial_feet[leg].surface)) for i, leg in enumerate(problem.legs)]
        for i, s in on:
            F[j, i, s, 2] = 1.0 / max(len(on), 1)
    x[ix["F"]] = F
    if "support" in ix:
        x[ix["support"]] = (F[1:, :, :, 2].sum(axis=2) > 0).astype(float)
    problem.obstacle_terms.guess(problem, x)
    return x
