#!/usr/bin/env python3
"""Prototype (issue 7): one homotopy stage of the transition NLP in optimal-control form, solved by
FATROP (shipped in the CasADi wheel) against IPOPT on the same stage from the same point.

The NLP of planner.problem couples round j to round j-1 (step limits and costs, no slip,
switchability), so as built it has no stage structure. Here it is rewritten with, per round j
(the OCP's stage j, j = 0..M, plus a terminal stage M+1):

- state s_j: the free body pose and toes of round j (com, rpy, p; round 0's are parameters), and
  copies of what round j's rows read from round j-1 (its free pose and normal forces);
- control u_j: the forces and joint angles of round j, and the step d_j to round j+1;
- gap-closing equalities s_{j+1} = (pose_j + d_j, pose_j, F_n,j), in stage order, before the
  stage's own rows (round j's rows of planner.problem, substituted into s_j, u_j).

Fixed variables (lbx = ubx, e.g. the imposed goal toes, forces on unreachable surfaces) are
substituted by their values; rows left constant are dropped after checking them. Nothing of the
planner is written out again here: the rows are the problem's own ``g`` and the cost is the
problem's own objective ``f`` (step-cost smoothing ``eps_step`` and all), split into its summands
(:func:`objective_summands`), each put in the stage of the latest round it reads. The stage, its
penalty and its point come from planner.homotopy / planner.fixed, the settle stage's barrier
options from planner.problem's "settle" solver kind. After the rewrite the script checks
(:meth:`OcpForm.check`) that at the initial point and near it the OCP form's cost equals the
NLP's objective, its rows equal the NLP's rows, its gaps are zero and the rows it dropped as
constant are: a planner change this rewrite does not follow stops it instead of measuring
another problem (tests/test_fatrop_stage.py runs the check at M = 2). Only what the nominal parallel wall builds is handled (point toes,
no obstacles, no minimum support); anything else raises.

Usage: python scripts/fatrop_stage.py [--rounds 8] [--start 0] [--stage raw|presolve|settle]
  raw: start k's first homotopy stage from its raw guess (start 0: the interpolation; the first
  (sigma, rho) of planner.homotopy._from_guess, rho = 10 x the first penalty at M >= 3, with the
  coarse step-cost smoothing of those stages); presolve: start k's presolve (contacts of its
  guessed sequence imposed, smooth; planner.fixed.move_rounds_start); settle: the penalty stage
  (planner.homotopy._after_presolve, rho = 1000 x) from start k's presolved point, both solvers
  starting at that point (IPOPT's "settle" kind; FATROP with its bound push and mu_init).
  Prints iterations, CPU seconds, the exact cost (``evaluate()["cost"]``) and the objective of both.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from planner.fixed import move_rounds_start  # noqa: E402
from planner.guess import initial_guess, start_load_pattern, start_move_rounds  # noqa: E402
from planner.homotopy import _after_presolve, _from_guess, _sequence_informed_guess  # noqa: E402
from planner.problem import _SOLVER_KINDS, TransitionProblem, build_problem  # noqa: E402
from planner.screen import guess_steps  # noqa: E402
from silvia.scenario import load_scenario  # noqa: E402

POSE = ("com", "rpy", "p")


def variable_rounds(pr: TransitionProblem) -> tuple[np.ndarray, np.ndarray]:
    """(round of every variable, True where it is a pose variable with gap dynamics)."""
    rnd = np.full(pr.var.n, -1)
    pose = np.zeros(pr.var.n, dtype=bool)
    for name, idx in pr.var.index.items():
        if name in POSE:
            for j in range(idx.shape[0]):
                rnd[idx[j].ravel()] = j + 1
                pose[idx[j].ravel()] = True
        elif name in ("q", "F"):
            for j in range(idx.shape[0]):
                rnd[idx[j].ravel()] = j
        else:
            raise NotImplementedError(f"variable family {name} (prototype: nominal parallel wall only)")
    return rnd, pose


def objective_summands(f: Any, x: Any) -> list[Any]:
    """The summands of the scalar SX ``f``: its tree of +, - and unary - opened, and products
    with a factor free of ``x`` (a weight, the penalty rho) distributed over the other factor.
    Their sum is ``f`` (to rounding); each reads fewer variables than ``f``, so that the
    problem's objective splits into stages without a copy of its formulas."""
    out: list[Any] = []
    todo: list[tuple[Any, Any]] = [(f, 1.0)]
    while todo:
        e, c = todo.pop()
        if e.is_op(ca.OP_ADD):
            todo += [(e.dep(0), c), (e.dep(1), c)]
        elif e.is_op(ca.OP_SUB):
            todo += [(e.dep(0), c), (e.dep(1), -c)]
        elif e.is_op(ca.OP_NEG):
            todo.append((e.dep(0), -c))
        elif e.is_op(ca.OP_MUL) and e.dep(0).n_dep() == 0 and not ca.depends_on(e.dep(0), x):
            todo.append((e.dep(1), c * e.dep(0)))
        elif e.is_op(ca.OP_MUL) and e.dep(1).n_dep() == 0 and not ca.depends_on(e.dep(1), x):
            todo.append((e.dep(0), c * e.dep(1)))
        elif not (e.is_constant() and float(e) == 0.0):
            out.append(c * e)
    return out


def row_rounds(pr: TransitionProblem) -> np.ndarray:
    out = np.full(pr.g.shape[0], -1)
    for grp in pr.groups:
        out[grp.start:grp.stop] = [r[0] for r in grp.rows]
    return out


class OcpForm:
    """The problem's NLP rewritten stage by stage (see the module docstring)."""

    def __init__(self, pr: TransitionProblem, bounds: tuple[np.ndarray, ...], x_ref: np.ndarray, P: np.ndarray):
        lbx, ubx, lbg, ubg = bounds
        self.pr = pr
        M = pr.M
        rnd, pose = variable_rounds(pr)
        fixed = lbx == ubx
        x = pr.x
        jac = ca.jacobian_sparsity(pr.g, x)
        rows_r = row_rounds(pr)
        terms = ca.vertcat(*objective_summands(pr.f, x))  # the objective, term by term
        jterm = ca.jacobian_sparsity(terms, x)
        term_r = np.array([max([rnd[c] for c in _cols(jterm, k)] or [0]) for k in range(terms.shape[0])])
        # what round j reads from round j-1 (free variables only)
        needs: list[set[int]] = [set() for _ in range(M + 2)]
        for sp, rr, n in ((jac, rows_r, pr.g.shape[0]), (jterm, term_r, terms.shape[0])):
            for k in range(n):
                for c in _cols(sp, k):
                    if fixed[c]:
                        continue
                    if rnd[c] == rr[k] - 1:
                        needs[rr[k]].add(c)
                    elif rnd[c] != rr[k]:
                        raise NotImplementedError(f"row {k} of round {rr[k]} reads round {rnd[c]}")
        self.z_parts: list[tuple[str, int, np.ndarray]] = []  # (kind, stage, orig indices)
        syms, lbz, ubz = [], [], []
        views: list[dict[int, Any]] = [dict() for _ in range(M + 2)]  # stage -> orig index -> SX
        state_pose: list[np.ndarray] = []
        for j in range(M + 2):
            pose_free = np.nonzero(pose & (rnd == j) & ~fixed)[0] if j <= M else np.array([], dtype=int)
            prev = np.array(sorted(needs[j]), dtype=int) if j <= M else np.array([], dtype=int)
            nxs = len(pose_free) + len(prev)
            if j == M + 1:
                nxs = 1  # terminal stage: a dummy state (FATROP wants a state in every stage)
            s = ca.SX.sym(f"s{j}", max(nxs, 1))
            syms.append(s)
            if j == M + 1 or nxs == 0:
                lbz.append([-np.inf]), ubz.append([np.inf])
            else:
                lbz.append(np.concatenate([lbx[pose_free], np.full(len(prev), -np.inf)]))
                ubz.append(np.concatenate([ubx[pose_free], np.full(len(prev), np.inf)]))
            for k, c in enumerate(pose_free):
                views[j][c] = s[k]
            for k, c in enumerate(prev):
                views[j][c] = s[len(pose_free) + k]
            self.z_parts.append(("s", j, np.concatenate([pose_free, prev]).astype(int) if nxs and j <= M else np.array([-1])))
            state_pose.append(pose_free)
            if j <= M:
                ctrl = np.nonzero(~pose & (rnd == j) & ~fixed)[0]
                nxt = np.nonzero(pose & (rnd == j + 1) & ~fixed)[0] if j < M else np.array([], dtype=int)
                u = ca.SX.sym(f"u{j}", len(ctrl) + len(nxt) if j < M else max(len(ctrl), 1))
                syms.append(u)
                lbz.append(np.concatenate([lbx[ctrl], np.full(len(nxt), -np.inf)]))
                ubz.append(np.concatenate([ubx[ctrl], np.full(len(nxt), np.inf)]))
                for k, c in enumerate(ctrl):
                    views[j][c] = u[k]
                cols = np.concatenate([ctrl, -2 - nxt]).astype(int)  # -2 - c: the step to c
                self.z_parts.append(("u", j, cols if len(cols) or j < M else np.array([-1])))
        self.z = ca.vertcat(*syms)
        self.lbz = np.concatenate([np.ravel(a) for a in lbz])
        self.ubz = np.concatenate([np.ravel(a) for a in ubz])

        def view(j: int) -> Any:
            vals = [views[j].get(c, float(lbx[c]) if fixed[c] else 0.0) for c in range(pr.var.n)]
            return ca.vertcat(*vals)

        self.pose_par = self._pose_parameters()
        self.P_num = np.asarray(P, dtype=float)
        pose_par = {c: pr.P[k] for c, k in self.pose_par.items()}
        g_ref = np.asarray(ca.Function("g", [x, pr.P], [pr.g])(x_ref, P)).ravel()
        g_all, lb, ub, row_of = [], [], [], []  # row_of: the NLP row of each OCP row (-1: a gap)
        self.constant_rows: list[int] = []  # NLP rows dropped as constant (check() tests that they are)
        f = 0
        s_idx = 0
        Xv = [view(j) for j in range(M + 1)]
        for j in range(M + 1):
            s_j, u_j = syms[2 * j], syms[2 * j + 1]
            s_next = syms[2 * j + 2]
            # gap: next stage's state from this one
            nxt_parts = dict(zip(self.z_parts[2 * j + 2][2], range(s_next.shape[0])))
            gap = []
            if j < M:
                ctrl_n = self.z_parts[2 * j + 1][2]
                step_of = {(-2 - v): u_j[k] for k, v in enumerate(ctrl_n) if v <= -2}
                for c, k in nxt_parts.items():
                    if c < 0:  # a dummy state: zero
                        gap.append(s_next[k])
                        continue
                    if rnd[c] == j + 1 and pose[c]:  # pose_{j+1} = pose_j + d_j
                        base = self._pose_value(c, j, views, lbx, fixed, pose_par, rnd)
                        gap.append(s_next[k] - (base + step_of[c]))
                    else:  # copy of round j's value
                        gap.append(s_next[k] - views[j][c])
                # fixed components of pose_{j+1}: pose_j + d_j would be unused; steps only exist for free ones
            else:
                gap.append(s_next[0])
            gap = ca.vertcat(*gap) if gap else ca.SX(0, 1)
            if j == 0 and self.z_parts[0][2][0] == -1:  # stage 0's dummy state: zero
                gap = ca.vertcat(gap, s_j[0])
            g_all.append(gap)
            row_of += [-1] * gap.shape[0]
            lb.append(np.zeros(gap.shape[0]))
            ub.append(np.zeros(gap.shape[0]))
            rows = np.nonzero(rows_r == j)[0]
            gj = ca.substitute(pr.g[rows.tolist()], x, Xv[j])
            keep = []
            spj = ca.jacobian_sparsity(gj, self.z)
            for k, r in enumerate(rows):
                if not np.isfinite(lbg[r]) and not np.isfinite(ubg[r]):
                    continue
                if not _cols(spj, k):  # constant row (IPOPT's path drops it too): it must hold
                    val = float(g_ref[r])
                    if not lbg[r] - 1e-9 <= val <= ubg[r] + 1e-9:
                        raise ValueError(f"row {r} is constant and violated ({val})")
                    self.constant_rows.append(int(r))
                    continue
                keep.append(k)
            g_all.append(gj[keep])
            row_of += [int(r) for r in rows[keep]]
            lb.append(lbg[rows[keep]])
            ub.append(ubg[rows[keep]])
            mine = np.nonzero(term_r == j)[0].tolist()  # round j's part of the objective
            f = f + (ca.substitute(ca.sum1(terms[mine]), x, Xv[j]) if mine else 0)
        if np.any(term_r > M):
            raise NotImplementedError("an objective term reads a round past M")
        self.row_of = np.array(row_of)
        self.g = ca.vertcat(*g_all)
        self.lbg = np.concatenate(lb)
        self.ubg = np.concatenate(ub)
        self.f = f
        self.equality = [bool(a == b) for a, b in zip(self.lbg, self.ubg)]
        self.rnd, self.pose, self.fixed, self.lbx = rnd, pose, fixed, lbx

    def _pose_parameters(self) -> dict[int, int]:
        """Round 0's pose (the problem's parameters com0, rpy0, p0): the parameter index by the
        variable index of round 1's same component."""
        pr = self.pr
        ix = pr.var.index
        out = {}
        for name, pname in (("com", "com0"), ("rpy", "rpy0"), ("p", "p0")):
            first = ix[name][0].ravel()
            pidx = np.asarray(pr.par.index[pname]).ravel()
            for a, b in zip(first, pidx):
                out[int(a)] = int(b)
        return out

    def _pose_value(self, c: int, j: int, views: list[dict[int, Any]], lbx: np.ndarray, fixed: np.ndarray,
                    pose_par: dict[int, Any], rnd: np.ndarray) -> Any:
        """Round j's value of the pose component whose round-(j+1) index is c (``pose_par``: round
        0's pose as the problem's parameter symbols)."""
        name, idx, pos = self._pose_slot(c)
        if j == 0:
            return pose_par[int(idx[0][pos])]
        cj = int(idx[j - 1][pos])
        return float(lbx[cj]) if fixed[cj] else views[j][cj]

    def _pose_slot(self, c: int) -> tuple[str, np.ndarray, tuple[int, ...]]:
        """(pose variable name, its index array, position within a round) of variable index c."""
        for name in POSE:
            idx = self.pr.var.index[name]
            hit = np.argwhere(idx == c)
            if hit.size:
                return name, idx, tuple(hit[0][1:])
        raise KeyError(c)

    def to_z(self, xo: np.ndarray) -> np.ndarray:
        out = []
        for kind, j, cols in self.z_parts:
            for c in cols:
                if c == -1:
                    out.append(0.0)
                elif c <= -2:  # the step to round j+1's component -2 - c
                    cn = -2 - c
                    out.append(xo[cn] - self._num_pose(xo, cn, j))
                else:
                    out.append(xo[c])
        return np.array(out)

    def _num_pose(self, xo: np.ndarray, c: int, j: int) -> float:
        name, idx, pos = self._pose_slot(c)
        if j == 0:  # the problem's own parameter (com0, rpy0, p0)
            return float(self.P_num[self.pose_par[int(idx[0][pos])]])
        return float(xo[int(idx[j - 1][pos])])

    def check(self, x: np.ndarray, tol: float = 1e-9, seed: int = 0) -> tuple[float, float]:
        """At the NLP point ``x`` and at ``x`` with its free variables moved at random (1e-2): the
        largest |OCP row - NLP row| (gaps: |gap|; the rows dropped as constant: their change) and
        |OCP cost - NLP objective|, relative to 1 + the NLP value; raises above ``tol``."""
        pr = self.pr
        g_fun = ca.Function("go", [self.z, pr.P], [self.g])
        f_fun = ca.Function("fo", [self.z, pr.P], [self.f])
        f_nlp_fun = ca.Function("f", [pr.x, pr.P], [pr.f])
        move = np.random.default_rng(seed).normal(scale=1e-2, size=x.shape) * ~self.fixed
        dg = df = 0.0
        g_first = None
        for xk in (x, x + move):
            z = self.to_z(xk)
            g_ocp = np.asarray(g_fun(z, self.P_num)).ravel()
            g_nlp = np.asarray(pr._g_fun(xk, self.P_num)).ravel()
            f_nlp = float(f_nlp_fun(xk, self.P_num))
            ref = np.where(self.row_of >= 0, g_nlp[np.maximum(self.row_of, 0)], 0.0)
            dg = max(dg, float(np.max(np.abs(g_ocp - ref) / (1.0 + np.abs(ref)))) if len(ref) else 0.0)
            df = max(df, abs(float(f_fun(z, self.P_num)) - f_nlp) / (1.0 + abs(f_nlp)))
            const = g_nlp[self.constant_rows]
            if g_first is not None and len(const):
                dg = max(dg, float(np.max(np.abs(const - g_first) / (1.0 + np.abs(g_first)))))
            g_first = const
        if dg > tol or df > tol:
            raise AssertionError(f"the OCP form is not the planner's NLP: rows off by {dg:.1e}, cost by {df:.1e}")
        return dg, df

    def to_x(self, z: np.ndarray) -> np.ndarray:
        xo = np.where(self.fixed, self.lbx, 0.0).astype(float)
        k = 0
        for kind, j, cols in self.z_parts:
            for c in cols:
                if c >= 0 and not (kind == "s" and self.rnd[c] != j):
                    xo[c] = z[k]
                k += 1
        return xo


_CSR: dict[int, tuple[Any, list[list[int]]]] = {}


def _cols(sp: Any, row: int) -> list[int]:
    """Columns of one row of a CasADi sparsity pattern (rows grouped once per pattern). The cache
    holds the pattern itself: keyed by id() alone, a pattern freed after one stage lent its id to
    the next stage's, whose rows were then read from the old one (a live row dropped as constant;
    one M = 8 presolve run ended 0.26 outside the NLP's rows)."""
    key = id(sp)
    if key not in _CSR or _CSR[key][0] is not sp:
        rows, cols = sp.get_triplet()
        out: list[list[int]] = [[] for _ in range(sp.size1())]
        for r, c in zip(rows, cols):
            out[r].append(int(c))
        _CSR[key] = (sp, out)
    return _CSR[key][1][row]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=8)
    ap.add_argument("--start", type=int, default=0)
    ap.add_argument("--stage", choices=("raw", "presolve", "settle"), default="raw")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    sc = load_scenario("parallel-wall").with_settings(rounds=args.rounds)
    st = sc.planner
    pr = build_problem(sc)
    pr._row_structure()
    if args.stage == "raw":  # the first stage planner.homotopy runs from a raw guess
        bounds = pr.bounds(st)
        x0 = initial_guess(pr, st, args.start)
        P = pr.parameters(st, *_from_guess(st, pr.M)[0])
        kind = "homotopy"
    elif args.stage == "settle":  # the penalty stage from start k's presolved point (M = 3, 4 in the planner)
        bounds = pr.bounds(st)
        x0, _, informed = _sequence_informed_guess(pr, st, args.start, frozenset())
        assert informed, "this start has no presolved point"
        P = pr.parameters(st, *_after_presolve(st)[0])
        kind = "settle"
    else:  # start k's presolve (IPOPT's "smooth" kind: the presolve's "quick" without its iteration cap)
        mr = start_move_rounds(pr, st, args.start)
        if mr is None:
            ap.error(f"--stage presolve: start {args.start} has no guessed sequence (start 0 is the interpolation); "
                     "use --start 1 or more")
        loaded = start_load_pattern(pr, st, args.start)
        x0, bounds = move_rounds_start(pr, st, mr, args.start, jitter=False, loaded=loaded, steps=guess_steps(pr))
        P = pr.parameters(st, 1.0, 0.0)
        kind = "smooth"
    x0 = np.clip(x0, bounds[0], bounds[1])
    P0 = pr.parameters(st, 1.0, 0.0)
    t0 = time.process_time()
    ocp = OcpForm(pr, bounds, x0, P)
    t_form = time.process_time() - t0
    dg, df = ocp.check(x0)
    ix = pr.par.index
    print(f"M = {args.rounds}, stage {args.stage}, start {args.start} (rho = {P[ix['rho']][0]:g}, "
          f"eps_step = {P[ix['eps_step']][0]:g} m): IPOPT NLP {pr.var.n} variables, "
          f"{pr.g.shape[0]} rows; OCP form {ocp.z.shape[0]} variables, {ocp.g.shape[0]} rows, "
          f"{pr.M + 2} stages (built in {t_form:.2f} s CPU); at x0 and near it the OCP's rows and cost are "
          f"the NLP's to {max(dg, df):.0e}")
    nlp = {"x": ocp.z, "p": pr.P, "f": ocp.f, "g": ocp.g}
    opts = {"expand": True, "structure_detection": "auto", "equality": ocp.equality, "print_time": False,
            "fatrop": {"print_level": 0, "mu_init": 0.1, "tol": 1e-8, "max_iter": 500}}
    if args.stage == "settle":  # from the point itself, with IPOPT's "settle" kind's barrier options
        opts["fatrop"].update({k: _SOLVER_KINDS["settle"][f"ipopt.{k}"] for k in ("mu_init", "bound_push", "bound_frac")})
    t0 = time.process_time()
    fat = ca.nlpsol("fat", "fatrop", nlp, opts)
    print(f"FATROP built in {time.process_time() - t0:.2f} s")
    z0 = np.clip(ocp.to_z(x0), ocp.lbz, ocp.ubz)
    ipopt = pr.solver(kind=kind)
    for rep in range(args.repeats):
        t0 = time.process_time()
        out = pr.solve_nlp(x0, P, bounds, kind=kind)
        ti = time.process_time() - t0
        ei = pr.evaluate(out.x, P)
        ci, oi = pr.evaluate(out.x, P0)["cost"], ei["objective"]
        t0 = time.process_time()
        sol = fat(x0=z0, p=P, lbx=ocp.lbz, ubx=ocp.ubz, lbg=ocp.lbg, ubg=ocp.ubg)
        tf = time.process_time() - t0
        stf = fat.stats()
        xf = ocp.to_x(np.asarray(sol["x"]).ravel())
        ef = pr.evaluate(xf, P)
        cf, of = pr.evaluate(xf, P0)["cost"], ef["objective"]
        viol = _violation(pr, xf, P, bounds)
        print(f"  IPOPT : {out.iterations:4d} iterations, {ti:.3f} s CPU ({1000 * ti / max(out.iterations, 1):.1f} ms/it), "
              f"{out.status}, cost {ci:.5f} (objective {oi:.5f}), complementarity {pr.max_complementarity(out.x, P):.1e}")
        print(f"  FATROP: {int(stf.get('iter_count', -1)):4d} iterations, {tf:.3f} s CPU "
              f"({1000 * tf / max(int(stf.get('iter_count', 1)), 1):.1f} ms/it), {stf.get('return_status')}, "
              f"success {stf.get('success')}, cost {cf:.5f} (objective {of:.5f}), complementarity {pr.max_complementarity(xf, P):.1e}, "
              f"max violation of the original rows {viol:.1e}")
    return 0


def _violation(pr: TransitionProblem, x: np.ndarray, P: np.ndarray, bounds: tuple[np.ndarray, ...]) -> float:
    lbx, ubx, lbg, ubg = bounds
    g = np.asarray(pr._g_fun(x, P)).ravel()
    return float(max(np.max(np.maximum(lbg - g, 0)), np.max(np.maximum(g - ubg, 0)),
                     np.max(np.maximum(lbx - x, 0)), np.max(np.maximum(x - ubx, 0))))


if __name__ == "__main__":
    sys.exit(main())
