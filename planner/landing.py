"""The landing rule in the NLP: a leg that moves again has carried load since its last move.

``planner.land_between_moves`` is checked by ``silvia.verify`` on the finished plan: between two
moves of a leg there is a round in which it stands (carries load). A rule only between consecutive
rounds (|dp_j|·|dp_(j+1)| = 0) lets a leg move, wait in the air for a round, and move on: the
free search of the steps scenario ended in seven such minima, all refused by verify. This module
puts the whole rule into the NLP with a memory per leg and round, in complementarity form, so that
the penalty homotopy treats it like contact (F_n·d = 0) and no slip (F_n·|dp| = 0).

Per leg and round j (m_j = |p_j - p_(j-1)|, smoothed as the no-slip travel; L_j the leg's normal
load [m·g]; f_min = ``min_support.force``, the load that counts a leg as support) the variables

    z_j >= 0   the travel still "in the air" after round j (j = 1..M-1)       ``landing_z``
    r_j >= 0   how much of it round j's stance takes off (j = 2..M-1)          ``landing_r``
    s_j in [0, 1]  how far round j is from carrying f_min (j = 2..M-1)         ``landing_s``

with the rows (linear in the variables, so not complementarities)

    z_j - m_j >= 0                    a move leaves its travel in the air
    z_j - z_(j-1) + r_j >= 0          ... and it stays there unless some is taken off
    f_min·s_j + L_j - f_min >= 0      s_j = 0 only if the leg carries at least f_min

and the products (penalised with the other complementarities; Scholtes rows when asked)

    m_(j+1)·z_j = 0                   no move while travel is in the air (j = 1..M-1)
    r_j·s_j = 0                       only a round that carries f_min takes travel off

Why it is the rule. Sound: let a leg move in rounds a < b and not in between, and carry less than
f_min in every round k of (a, b). Then s_k > 0, so r_k = 0 and z_k >= z_(k-1) >= ... >= z_a >= m_a
> 0, and m_b·z_(b-1) > 0: the products are not all zero (b = a + 1 is the first product with
z_a >= m_a: the old consecutive-round rule is contained). Complete: for a plan that keeps the rule
with loads >= f_min, :meth:`LandingTerms.canonical` gives z, r, s with every row satisfied and
every product zero (a stance round takes all travel off, r_j = z_(j-1), s_j = 0; a standing leg
does not move, so z_j = m_j = 0 there). So the rule is exactly "stood with at least f_min": a little
stricter than verify's "carried more than force_threshold", never looser. All products are
bilinear, no big-M, no max, and z, r, s have simple bounds.

The smooth solves that impose a contact mode by bounds (an imposed sequence, the polish, which
drops the penalty) freeze z, r, s (:meth:`LandingTerms.freeze`) and keep the rule by the mode: the
toes that did not move stay pinned (``planner.obstacles.pin_still_legs``), and between each pair
of moves one round must carry f_min (:meth:`LandingTerms.require_load`).
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np

__all__ = ["LandingTerms"]

log = logging.getLogger(__name__)

_EPS_MOVE = 1e-3  # m, smoothing of |dp| (as the no-slip products use)
_LOADED = 1.0 - 1e-6  # a load this fraction of f_min counts (numerical slack of a solved point)


def _travel_np(dp: np.ndarray) -> np.ndarray:
    return np.sqrt(np.sum(dp ** 2, axis=-1) + _EPS_MOVE ** 2) - _EPS_MOVE


class LandingTerms:
    """The landing memory of one problem (nothing when ``structure.landing`` is off)."""

    def __init__(self, structure: Any, legs: list[str], max_step: float):
        self.on = bool(structure.landing) and structure.rounds >= 2
        self.M, self.N = structure.rounds, len(legs)
        self.legs = legs
        self.z_max = max(1.0, structure.rounds * max_step)  # z sums at most every move of a leg
        self.z: np.ndarray | None = None
        self.r: np.ndarray | None = None
        self.s: np.ndarray | None = None

    def allocate(self, var: Any) -> "LandingTerms":
        if self.on:
            self.z = var.add("landing_z", (self.M - 1, self.N))  # rounds 1..M-1
            if self.M >= 3:
                self.r = var.add("landing_r", (self.M - 2, self.N))  # rounds 2..M-1
                self.s = var.add("landing_s", (self.M - 2, self.N))
        return self

    # -- the NLP ------------------------------------------------------------------------------------
    def rows(self, x: Any, p: Any, Fn_tot: Any, f_min: Any, sigma: Any, penalty: list[Any],
             scholtes: bool) -> list[tuple[Any, int, str, str, str]]:
        """(expression, round, leg, detail, bound kind) rows; the products go into ``penalty``."""
        import casadi as ca

        out: list[tuple[Any, int, str, str, str]] = []
        if not self.on:
            return out

        def travel(j: int, i: int) -> Any:
            return ca.sqrt(ca.sumsqr(p[j][i] - p[j - 1][i]) + _EPS_MOVE ** 2) - _EPS_MOVE

        def var(idx: np.ndarray | None, j: int, i: int) -> Any:
            return x[int(idx[j, i])]  # type: ignore[index]

        for i, leg in enumerate(self.legs):
            for j in range(1, self.M):
                z = var(self.z, j - 1, i)
                out.append((z - travel(j, i), j, leg, "z - |dp|", "nonneg"))
                if j >= 2:
                    r, s = var(self.r, j - 2, i), var(self.s, j - 2, i)
                    out.append((z - var(self.z, j - 2, i) + r, j, leg, "z - z[j-1] + r", "nonneg"))
                    out.append((f_min * s + Fn_tot[j][i] - f_min, j, leg, "f_min·s + F_n - f_min", "nonneg"))
                    prods = [(r * s, "r·s")]
                else:
                    prods = []
                prods.append((travel(j + 1, i) * z, "|dp[j+1]|·z"))
                for prod, name in prods:
                    penalty.append(prod)
                    if scholtes:
                        out.append((prod - sigma, j, leg, name, "nonpos"))
        return out

    def bounds(self, lbx: np.ndarray, ubx: np.ndarray) -> None:
        if not self.on:
            return
        for idx, hi in ((self.z, self.z_max), (self.r, self.z_max), (self.s, 1.0)):
            if idx is not None:
                lbx[idx] = 0.0
                ubx[idx] = hi

    # -- points ---------------------------------------------------------------------------------------
    def _paths(self, problem: Any, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(travel (M+1, N) with round 0 = 0, load (M+1, N)) at x."""
        sc = problem.scenario
        v = problem.unpack(x)
        p = np.concatenate([np.array([sc.initial_feet[leg].p for leg in problem.legs])[None], v["p"]])
        m = np.zeros((self.M + 1, self.N))
        m[1:] = _travel_np(np.diff(p, axis=0))
        return m, v["F"][..., 2].sum(axis=2)

    def canonical(self, problem: Any, settings: Any, x: np.ndarray) -> np.ndarray:
        """x with z, r, s set from its toes and loads (in place, and returned): every stance round
        (load >= f_min) takes all travel off. Every product is then zero iff x keeps the rule."""
        if not self.on:
            return x
        m, load = self._paths(problem, x)
        f_min = settings.min_support_force
        for i in range(self.N):
            z_prev = 0.0
            for j in range(1, self.M):
                r = 0.0
                if j >= 2:
                    stands = load[j, i] >= _LOADED * f_min
                    r = z_prev if stands else 0.0
                    x[self.r[j - 2, i]] = r  # type: ignore[index]
                    x[self.s[j - 2, i]] = 0.0 if stands else min(1.0, max(0.0, 1.0 - load[j, i] / f_min))  # type: ignore[index]
                z_prev = max(m[j, i], z_prev - r)
                x[self.z[j - 1, i]] = min(z_prev, self.z_max)  # type: ignore[index]
        return x

    def freeze(self, lbx: np.ndarray, ubx: np.ndarray) -> None:
        """Fix z, r, s where every row holds whatever the toes do (z = z_max, r = 0, s = 1), for
        the smooth solves that impose the mode by bounds (an imposed sequence, the polish): left
        free, these variables have no cost there, and IPOPT wandered in them (a presolve that is
        feasible was declared infeasible). :meth:`require_load` then asks for a stance."""
        if not self.on:
            return
        for idx, val in ((self.z, self.z_max), (self.r, 0.0), (self.s, 1.0)):
            if idx is not None:
                lbx[idx] = ubx[idx] = val

    def require_load(self, lbx: np.ndarray, ubx: np.ndarray, j: int, i: int) -> None:
        """Leg i must carry at least f_min in round j (an imposed stance between two moves)."""
        if self.s is not None and 2 <= j <= self.M - 1:
            lbx[self.s[j - 2, i]] = ubx[self.s[j - 2, i]] = 0.0

    def polish(self, problem: Any, settings: Any, x: np.ndarray, lbx: np.ndarray, ubx: np.ndarray) -> None:
        """Keep the rule without the penalty: the landing memory is frozen, and between each pair of
        moves at x the round with the largest load keeps it >= f_min (the toes that did not move
        are pinned by ``planner.obstacles.pin_still_legs``)."""
        if not self.on:
            return
        self.freeze(lbx, ubx)
        if self.s is None:
            return
        m, load = self._paths(problem, x)
        f_min = settings.min_support_force
        for i in range(self.N):
            moves = [j for j in range(1, self.M + 1) if m[j, i] > settings.move_threshold]
            for a, b in zip(moves, moves[1:]):
                between = [k for k in range(a + 1, b) if 2 <= k <= self.M - 1]
                if between:
                    k = max(between, key=lambda kk: load[kk, i])
                    if load[k, i] >= 0.5 * f_min:
                        self.require_load(lbx, ubx, k, i)
