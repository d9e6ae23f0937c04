"""A quasi-static screen of a guessed contact sequence, before any NLP is solved.

A start guesses a sequence (the round in which each leg moves, and the rounds in which each leg
carries load); the presolve then solves the NLP with that sequence's contacts imposed. Some
guessed sequences cannot be feasible whatever the joint angles: one leg braced on a wall cannot
hold the weight inside its friction cone, and one leg on the ground would need the body right
above it, out of reach of the feet already on the walls. Solving those wastes a presolve (up to
its iteration cap) and then the whole homotopy from a raw guess.

The screen is one small LP (scipy ``linprog``, HiGHS) over rounds 1..M with every toe where the
guess puts it (at its initial position before its move round, at its goal from then on):

- forces only on the legs the guess loads, on the surface each stands on, inside the planner's
  own friction pyramid (mu/S_mu, inscribed 8 facets) and its force bound;
- static equilibrium of forces and of moments about the COM: with the total force fixed at m·g
  up, the moment balance sum (p_i - c) x f_i = 0 is linear in (f, c);
- the COM within the body step limits of the round before (round 0 is the initial COM);
- every toe within reach of the COM, whatever the body rotation: |p_i - c| <= |hip_i - com_b| +
  (sum of leg i's link lengths), applied along 14 directions (an outer polytope of the ball); for
  a leg with its own reach sphere (``reach_radius_per_leg``) the smaller |mount_i - com_b| + r_i.

Every row is implied by the NLP with the same contacts imposed (the torque limits are left out:
they depend on the joint angles; a round that loads a bar toe, which carries a contact torque,
has no moment rows), so a guessed sequence the screen rejects cannot be feasible in
the presolve. The screen only decides which sequences the starts guess; it never removes a
solution of the free NLP.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog

from planner.problem import TransitionProblem
from silvia.kinematics import rpy_to_matrix
from silvia.scenario import PlannerSettings, chain_reach

__all__ = ["ScreenResult", "guess_steps", "load_pattern", "screen_sequence", "step_fraction"]

_CONE_FACETS = 8  # the planner's inscribed friction pyramid (planner.problem)
_BIG_FORCE = 5.0  # the planner's bound on any scaled force component [m·g]
_DIRECTIONS = np.array([d for d in np.ndindex(3, 3, 3) if d != (1, 1, 1) and sum(abs(x - 1) for x in d) in (1, 3)],
                       dtype=float) - 1.0
_DIRECTIONS /= np.linalg.norm(_DIRECTIONS, axis=1, keepdims=True)  # 6 axes and 8 diagonals


@dataclass(frozen=True)
class ScreenResult:
    ok: bool
    com: np.ndarray | None = None  # (M, 3) a COM per round 1..M that balances, when ok
    force: np.ndarray | None = None  # (M+1, N, S, 3) contact-frame forces [m·g] (round 0 left at zero)


def guess_steps(problem: TransitionProblem) -> int:
    """How many times the guesses move each leg: 1, unless some leg's start-to-goal distance exceeds
    the toe step limit (it cannot get there in one step), then the fewest k that make every leg's
    1/k of the way fit, when M is a multiple of k (the guess repeats a base cycle of M/k rounds)."""
    sc = problem.scenario
    p0 = np.array([sc.initial_feet[leg].p for leg in problem.legs])
    pg = np.array([sc.goal_feet[leg].p for leg in problem.legs])
    need = int(np.ceil(np.linalg.norm(pg - p0, axis=1).max() / sc.planner.step_limits.foot - 1e-9))
    return need if 1 < need <= problem.M and problem.M % need == 0 else 1


def step_fraction(move_round: np.ndarray, rounds: int, steps: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """((M+1, N) float, (M+1, N) bool): the fraction of its start-to-goal travel each leg has done
    by round j, and whether it moves in round j. With ``steps`` k > 1 ``move_round`` is a round of
    the base cycle (1..M/k): the leg moves then and every M/k rounds after, 1/k of the way each."""
    j = np.arange(rounds + 1)[:, None]
    mr = np.asarray(move_round)[None, :]
    period = rounds // steps if steps > 1 else rounds + 1
    after = (j >= mr) & (j >= 1)
    done = np.where(after, np.minimum((j - mr) // period + 1, steps), 0)
    moving = after & ((j - mr) % period == 0) & ((j - mr) // period < steps)
    return done / steps, moving


def load_pattern(move_round: np.ndarray, rounds: int, *, alternate: bool, steps: int = 1) -> np.ndarray:
    """(M+1, N) bool: which legs a guessed sequence loads in each round.

    Round 0 loads every leg. A leg never carries load in the round it moves. Without
    ``alternate`` it is loaded in every other round. With ``alternate`` (switchability: a leg
    loaded in round j-1 carries no load in round j, j >= 2) it is loaded only in the rounds an
    odd number of rounds away from its move round, so that loaded and unloaded rounds alternate;
    for M = 2 both rules give the same pattern. ``steps``: see :func:`step_fraction`."""
    j = np.arange(rounds + 1)[:, None]
    mr = np.asarray(move_round)[None, :]
    loaded = j != mr if steps == 1 else ~step_fraction(move_round, rounds, steps)[1]
    if alternate:
        loaded &= (np.abs(j - mr) % 2) == 1
    loaded[0] = True
    return loaded


def _reach_limits(problem: TransitionProblem) -> np.ndarray:
    """(N,) upper bound on |toe - COM| [m] of each leg in any posture and body rotation."""
    robot = problem.robot
    out = []
    for leg_name in problem.legs:
        leg = robot.leg(leg_name)
        hip = np.asarray(leg.mount_xyz) + rpy_to_matrix(np.asarray(leg.mount_rpy, dtype=float)) @ np.asarray(leg.joints[0].xyz)
        out.append(float(np.linalg.norm(hip - np.asarray(robot.com))) + chain_reach(leg))
    return np.array(out)


def _with_own_spheres(problem: TransitionProblem, settings: PlannerSettings, reach: np.ndarray) -> np.ndarray:
    """The reach limits, lowered for the legs with their own sphere: |p - c| <= |mount - com_b| + r."""
    radii = dict(settings.reach_radius_per_leg)
    if not radii:
        return reach
    out = reach.copy()
    for i, leg in enumerate(problem.legs):
        if leg in radii:
            mount = np.asarray(problem.robot.leg(leg).mount_xyz) - np.asarray(problem.robot.com)
            out[i] = min(out[i], float(np.linalg.norm(mount)) + radii[leg])
    return out


def _constants(problem: TransitionProblem) -> tuple[list[np.ndarray], np.ndarray]:
    """Surface rotations and reach limits of a problem, computed once (problem.memo)."""
    if "screen_constants" not in problem.memo:
        problem.memo["screen_constants"] = ([np.asarray(s.rotation) for s in problem.surfaces], _reach_limits(problem))
    return problem.memo["screen_constants"]


def screen_sequence(problem: TransitionProblem, settings: PlannerSettings, move_round: np.ndarray,
                    loaded: np.ndarray, *, relax: frozenset[str] = frozenset(), steps: int = 1,
                    toes: np.ndarray | None = None) -> ScreenResult:
    """Can the guessed sequence (move round per leg, loaded (M+1, N)) hold the robot in every round
    1..M, with the toes where the guess puts them? See the module docstring for what is checked.
    ``toes`` (M+1, N, 3): the toe path itself (a leg that moves twice, :mod:`planner.stepping_starts`);
    each loaded toe then loads the surface it lies on.

    Memoised on the problem: the ranking of the guesses screens each start's sequence and the
    start screens it again before its presolve (about 2 to 8 ms of HiGHS set-up each time)."""
    mr, ld = np.asarray(move_round, dtype=int), np.asarray(loaded, dtype=bool)
    key = ("screen", mr.tobytes(), ld.shape, ld.tobytes(), relax, steps, settings.s_mu,
           settings.step_limits.body, settings.min_support_legs, settings.reach_radius_per_leg,
           None if toes is None else np.asarray(toes, dtype=float).tobytes())
    if key not in problem.memo:
        problem.memo[key] = _screen(problem, settings, mr, ld, relax=relax, steps=steps, path=toes)
    return problem.memo[key]


def _surface_at(problem: TransitionProblem, p: np.ndarray, tol: float = 1e-6) -> int | None:
    for s, surf in enumerate(problem.surfaces):
        if abs(float(surf.distance(p))) < tol and surf.contains(p, tol=tol):
            return s
    return None


def _screen(problem: TransitionProblem, settings: PlannerSettings, move_round: np.ndarray,
            loaded: np.ndarray, *, relax: frozenset[str], steps: int, path: np.ndarray | None = None) -> ScreenResult:
    sc = problem.scenario
    M, N, S = problem.M, problem.N, problem.S
    rots, reach = _constants(problem)
    reach = _with_own_spheres(problem, settings, reach)
    names = [s.name for s in problem.surfaces]
    p0 = np.array([sc.initial_feet[leg].p for leg in problem.legs])
    pg = np.array([sc.goal_feet[leg].p for leg in problem.legs])
    surf0 = [names.index(sc.initial_feet[leg].surface) for leg in problem.legs]
    surfg = [names.index(sc.goal_feet[leg].surface) if sc.goal_feet[leg].surface is not None else None
             for leg in problem.legs]
    mr = np.asarray(move_round)
    K = settings.min_support_legs
    counts = loaded[1:].sum(axis=1)
    if (counts == 0).any() or (K > 0 and (counts < K).any()):
        return ScreenResult(False)
    frac = step_fraction(mr, M, steps)[0][1:]  # (M, N)
    toes = p0[None] + frac[..., None] * (pg - p0)[None] if path is None else np.asarray(path, dtype=float)[1:]

    # variables: c_j (3 per round 1..M), then F (3, contact frame) per loaded (j, i)
    slots: list[tuple[int, int, int]] = []  # (round, leg, surface)
    for j in range(1, M + 1):
        for i in range(N):
            if loaded[j, i]:
                f = frac[j - 1, i]
                s = surf0[i] if f == 0 or (f < 1 and surf0[i] == surfg[i]) else surfg[i] if f == 1 else None
                if path is not None:
                    s = _surface_at(problem, toes[j - 1, i])
                if s is None:
                    return ScreenResult(False)
                slots.append((j, i, s))
    nc, nf = 3 * M, 3 * len(slots)
    nv = nc + nf

    A_eq = np.zeros((6 * M, nv))
    b_eq = np.zeros(6 * M)
    fric = "friction" not in relax
    cone = np.zeros((_CONE_FACETS * len(slots) if fric else 0, nv))
    th = (np.arange(_CONE_FACETS) + 0.5) * 2 * np.pi / _CONE_FACETS
    cos_half = np.cos(np.pi / _CONE_FACETS)
    for k, (j, i, s) in enumerate(slots):
        col = nc + 3 * k
        R = rots[s]  # world = R @ contact
        p = toes[j - 1, i]
        r0 = 6 * (j - 1)
        A_eq[r0:r0 + 3, col:col + 3] += R
        px = np.array([[0.0, -p[2], p[1]], [p[2], 0.0, -p[0]], [-p[1], p[0], 0.0]])
        A_eq[r0 + 3:r0 + 6, col:col + 3] += px @ R  # moment p x (R F)
        if fric:
            mu = problem.surfaces[s].mu / settings.s_mu
            rows = slice(_CONE_FACETS * k, _CONE_FACETS * (k + 1))
            cone[rows, col] = np.cos(th)
            cone[rows, col + 1] = np.sin(th)
            cone[rows, col + 2] = -mu * cos_half
    bar = set(problem.robot.toe_contact.bar_legs())
    for j in range(1, M + 1):
        r0 = 6 * (j - 1)
        b_eq[r0 + 2] = 1.0  # sum f = m·g up (units of m·g)
        if any(problem.legs[i] in bar for (jj, i, _) in slots if jj == j):
            A_eq[r0 + 3:r0 + 6] = 0.0  # a bar toe carries a contact torque too: no moment rows
            continue
        # sum p x f - c x z = 0, with c x z = (c_y, -c_x, 0)
        A_eq[r0 + 3, 3 * (j - 1) + 1] -= 1.0
        A_eq[r0 + 4, 3 * (j - 1)] += 1.0
    # body step limits: |c_j - c_{j-1}| <= step, c_0 the initial COM
    c0 = np.asarray(sc.initial_com, dtype=float)
    step = np.asarray(settings.step_limits.body, dtype=float)
    D = np.eye(nc, nv) - np.eye(nc, nv, k=-3)  # c_j - c_{j-1} (c_0 moved to the right-hand side)
    lim = np.tile(step, M)
    shift = np.concatenate([c0, np.zeros(nc - 3)])
    # reach: u·(p_i - c_j) <= limit_i for every leg, round and direction u
    reach = reach * (10.0 if "reach" in relax else 1.0)
    U = _DIRECTIONS
    reach_A = np.zeros((M * N * len(U), nv))
    reach_b = np.zeros(M * N * len(U))
    for j in range(M):
        rows = slice(j * N * len(U), (j + 1) * N * len(U))
        reach_A[rows, 3 * j:3 * j + 3] = -np.tile(U, (N, 1))
        reach_b[rows] = (reach[:, None] - toes[j] @ U.T).ravel()
    A_ub = np.vstack([cone, D, -D, reach_A])
    b_ub = np.concatenate([np.zeros(len(cone)), lim + shift, lim - shift, reach_b])
    bounds = np.array([(-5.0, 5.0)] * nc + [(-_BIG_FORCE, _BIG_FORCE), (-_BIG_FORCE, _BIG_FORCE), (0.0, _BIG_FORCE)] * len(slots))
    res = linprog(np.zeros(nv), A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq, bounds=bounds, method="highs")
    if res.status != 0:
        return ScreenResult(False)
    x = res.x
    force = np.zeros((M + 1, N, S, 3))
    for k, (j, i, s) in enumerate(slots):
        force[j, i, s] = x[nc + 3 * k: nc + 3 * k + 3]
    return ScreenResult(True, x[:nc].reshape(M, 3), force)
