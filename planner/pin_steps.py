"""The polish's pinned toes kept within the foot step limit.

The polish (``TransitionProblem.polish_bounds``) pins a loaded toe where it stood the round before,
projected onto its surface. At a homotopy point that is a few hundredths of a millimetre from the
toe's own position in the loaded round: the no-slip product F_n·|dp| is smoothed, quadratic near
zero, so a penalty stage lets a loaded toe slip by ~1e-5 m toward where an active constraint pulls
it. When the next (or previous) move of that leg sits on its foot step limit and the toe at its
other end is fixed too (the goal, the initial toe, another pin), the pinned step is then ~1e-5 m
too long, a row with every variable fixed: IPOPT declares the polish infeasible and the start is
lost. Measured on ``tests/test_rounds_auto.py``'s three-round case (LM must step twice, its second
step on the 0.22 m limit): 13 of 16 starts were lost this way, and which ones depended on
details as small as the step cost's smoothing (the offset-free form lost the one 3-3-3 start).

:func:`keep_pinned_steps` moves such a pinned block (every round pinned at the same point) along
its surface toward the other end, by just what the limit needs, at most ``MAX_SHIFT``: a repair
of the slip, not a new plan. Nothing else changes; a step that needs more is left as it was.

Before that, :func:`keep_pinned_steps` merges a stance pin into the pin of the round before when
the two differ by no more than ``move_threshold`` (a toe that did not move stays where it was, as
``planner.obstacles.pin_still_legs`` does for free toes). The norm step cost's smoothing
(``planner.problem._smooth_norm``) is below ||dp|| by up to 0.30 eps for a piece of about eps, so
a penalty stage lets an unloaded toe creep by ~0.05 mm before it stands again: at M = 4 (starts
1, 2 and 4 of the nominal wall) that raised the plans' exact foot step cost by 6.4e-5 over their
presolved points, a piece no plan should have (it is not a move by the sequence reader either).
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["MAX_SHIFT", "keep_pinned_steps", "merge_still_pins"]

MAX_SHIFT = 1e-3  # m: the largest move of a pinned toe this repair makes (the slips seen: 3e-5 to 5e-5)
_INSIDE = 1e-9  # m: the repaired step ends this far inside its limit


def keep_pinned_steps(problem: Any, settings: Any, loaded: np.ndarray, lbx: np.ndarray, ubx: np.ndarray) -> int:
    """Shift pinned toes (in ``lbx``/``ubx``, in place) so that no step between two fixed toes exceeds
    the leg's foot step limit (after :func:`merge_still_pins`). Returns how many blocks were moved."""
    moved = merge_still_pins(problem, settings, loaded, lbx, ubx)
    pix = problem.var.index["p"]
    p0 = np.array([problem.scenario.initial_feet[leg].p for leg in problem.legs])
    limits = settings.step_limits
    for i, leg in enumerate(problem.legs):
        lim = limits.foot_of(leg) if limits.foot_per_leg else limits.foot
        for j in range(1, problem.M + 1):
            a, b = _pinned(pix, lbx, ubx, p0, j - 1, i), _pinned(pix, lbx, ubx, p0, j, i)
            if a is None or b is None or np.linalg.norm(b - a) <= lim:
                continue
            for end, other in ((j - 1, b), (j, a)):
                if _shift_block(problem, loaded, lbx, ubx, p0, i, end, other, lim):
                    moved += 1
                    break
    return moved


def _pinned(pix: np.ndarray, lbx: np.ndarray, ubx: np.ndarray, p0: np.ndarray, j: int, i: int) -> np.ndarray | None:
    """Toe i's fixed position in round j, or None when it is free."""
    if j == 0:
        return p0[i]
    lo, hi = lbx[pix[j - 1, i]], ubx[pix[j - 1, i]]
    return lo.copy() if np.all(lo == hi) else None


def _shift_block(problem: Any, loaded: np.ndarray, lbx: np.ndarray, ubx: np.ndarray, p0: np.ndarray, i: int,
                 j: int, other: np.ndarray, lim: float) -> bool:
    """Move the block of rounds pinned at round j's point (round j a stance pin, not the initial
    toe, not the imposed goal) toward ``other`` along its surface until the step is ``lim``."""
    pix = problem.var.index["p"]
    if j == 0 or j == problem.M and problem.scenario.planner.goal_constraint:
        return False
    val = lbx[pix[j - 1, i]].copy()
    block = _block(pix, lbx, ubx, problem.M, j, i, val)
    on = [k for k in block if loaded[k, i].any()]
    if not on:
        return False  # not a stance pin (e.g. a still leg): leave it
    surf = problem.surfaces[int(np.nonzero(loaded[on[0], i])[0][0])]
    n = np.asarray(surf.normal, dtype=float)
    d = other - val
    e = d - (d @ n) * n
    if np.linalg.norm(e) < 1e-12:
        return False
    e /= np.linalg.norm(e)
    target = lim - _INSIDE
    de = d @ e
    disc = de ** 2 - d @ d + target ** 2
    if disc < 0:
        return False
    s = de - np.sqrt(disc)
    if not 0.0 <= s <= MAX_SHIFT:
        return False
    new = val + s * e
    if not _steps_within(pix, lbx, ubx, p0, problem.M, i, block, new, lim):
        return False
    for k in block:
        lbx[pix[k - 1, i]] = ubx[pix[k - 1, i]] = new
    return True


def _same(pix: np.ndarray, lbx: np.ndarray, ubx: np.ndarray, k: int, i: int, val: np.ndarray) -> bool:
    lo, hi = lbx[pix[k - 1, i]], ubx[pix[k - 1, i]]
    return bool(np.all(lo == hi) and np.all(lo == val))


def merge_still_pins(problem: Any, settings: Any, loaded: np.ndarray, lbx: np.ndarray, ubx: np.ndarray) -> int:
    """Re-pin a stance block at the pin of the round before when they are at most
    ``settings.move_threshold`` apart (onto the block's surface), unless that would take a step
    of the leg past its limit. Returns how many blocks were merged."""
    pix = problem.var.index["p"]
    p0 = np.array([problem.scenario.initial_feet[leg].p for leg in problem.legs])
    limits = settings.step_limits
    merged = 0
    for i, leg in enumerate(problem.legs):
        lim = limits.foot_of(leg) if limits.foot_per_leg else limits.foot
        for j in range(1, problem.M + 1):
            a, b = _pinned(pix, lbx, ubx, p0, j - 1, i), _pinned(pix, lbx, ubx, p0, j, i)
            if a is None or b is None or np.array_equal(a, b) or np.linalg.norm(b - a) > settings.move_threshold:
                continue
            if j == problem.M and problem.scenario.planner.goal_constraint:
                continue
            block = _block(pix, lbx, ubx, problem.M, j, i, b)
            on = [k for k in block if loaded[k, i].any()]
            if not on:
                continue
            surf = problem.surfaces[int(np.nonzero(loaded[on[0], i])[0][0])]
            n = np.asarray(surf.normal, dtype=float)
            new = a - float(surf.distance(a)) * n
            if not _steps_within(pix, lbx, ubx, p0, problem.M, i, block, new, lim):
                continue
            for k in block:
                lbx[pix[k - 1, i]] = ubx[pix[k - 1, i]] = new
            merged += 1
    return merged


def _block(pix: np.ndarray, lbx: np.ndarray, ubx: np.ndarray, M: int, j: int, i: int, val: np.ndarray) -> list[int]:
    """The rounds around j (1..M) pinned at ``val``, contiguous."""
    lo, hi = j, j
    while lo > 1 and _same(pix, lbx, ubx, lo - 1, i, val):
        lo -= 1
    while hi < M and _same(pix, lbx, ubx, hi + 1, i, val):
        hi += 1
    return list(range(lo, hi + 1))


def _steps_within(pix: np.ndarray, lbx: np.ndarray, ubx: np.ndarray, p0: np.ndarray, M: int, i: int,
                  block: list[int], new: np.ndarray, lim: float) -> bool:
    """Do the steps from the block at ``new`` to its fixed neighbours stay within ``lim``?"""
    for kk in (block[0] - 1, block[-1] + 1):
        if 0 <= kk <= M:
            q = _pinned(pix, lbx, ubx, p0, kk, i)
            if q is not None and np.linalg.norm(new - q) > lim:
                return False
    return True
