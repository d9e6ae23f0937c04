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
substituted by their values; rows left constant are dropped after checking them. The cost is
rebuilt round by round from the problem's own terms (the complementarity products of round j
and its step, force and terminal terms). Only what the nominal parallel wall builds is handled
(point toes, no obstacles, no minimum support); anything else raises.

Usage: python scripts/fatrop_stage.py [--rounds 8] [--start 0] [--stage raw|presolve]
  raw: start k's first homotopy stage from its raw guess (start 0: rho = 10 from the
  interpolation, what planner.homotopy runs at M >= 3); presolve: start k's presolve (contacts of
  its guessed sequence imposed, smooth); settle: the penalty stage (rho = 1000) from start k's
  presolved point, both solvers starting at that point (bound push 1e-6, mu_init 1e-4). Prints iterations, CPU seconds and the cost of both.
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

from planner.fixed import fixed_sequence_bounds  # noqa: E402
from planner.guess import initial_guess, start_load_pattern, start_move_rounds  # noqa: E402
from planner.problem import TransitionProblem, build_problem  # noqa: E402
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
        prods = pr.complementarity_products
        jprod = ca.jacobian_sparsity(prods, x)
        prod_r = np.array([max([rnd[c] for c in _cols(jprod, k)] or [0]) for k in range(prods.shape[0])])
        # what round j reads from round j-1 (free variables only)
        needs: list[set[int]] = [set() for _ in range(M + 2)]
        for sp, rr, n in ((jac, rows_r, pr.g.shape[0]), (jprod, prod_r, prods.shape[0])):
            for k in range(n):
                for c in _cols(sp, k):
                    if fixed[c]:
                        continue
                    if rnd[c] == rr[k] - 1:
                        needs[rr[k]].add(c)
                    elif rnd[c] != rr[k]:
                        raise NotImplementedError(f"row {k} of round {rr[k]} reads round {rnd[c]}")
        # step costs read round j-1's pose too
        for j in range(2, M + 1):
            needs[j] |= {c for c in np.nonzero(pose & (rnd == j - 1) & ~fixed)[0]}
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

        pose_par = self._pose_parameters()
        g_ref = np.asarray(ca.Function("g", [x, pr.P], [pr.g])(x_ref, P)).ravel()
        g_all, lb, ub = [], [], []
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
                    continue
                keep.append(k)
            g_all.append(gj[keep])
            lb.append(lbg[rows[keep]])
            ub.append(ubg[rows[keep]])
            f = f + self._stage_cost(j, Xv[j], prods, prod_r)
        self.g = ca.vertcat(*g_all)
        self.lbg = np.concatenate(lb)
        self.ubg = np.concatenate(ub)
        self.f = f
        self.equality = [bool(a == b) for a, b in zip(self.lbg, self.ubg)]
        self.rnd, self.pose, self.fixed, self.lbx = rnd, pose, fixed, lbx

    def _pose_parameters(self) -> dict[int, Any]:
        """Round 0's pose (parameters of the problem) by the index of round 1's same component."""
        pr = self.pr
        ix, P = pr.var.index, pr.P
        out = {}
        for name, pname in (("com", "com0"), ("rpy", "rpy0"), ("p", "p0")):
            first = ix[name][0].ravel()
            pidx = np.asarray(pr.par.index[pname]).ravel()
            for a, b in zip(first, pidx):
                out[int(a)] = P[int(b)]
        return out

    def _pose_value(self, c: int, j: int, views: list[dict[int, Any]], lbx: np.ndarray, fixed: np.ndarray,
                    pose_par: dict[int, Any], rnd: np.ndarray) -> Any:
        """Round j's value of the pose component whose round-(j+1) index is c."""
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

    def _stage_cost(self, j: int, X: Any, prods: Any, prod_r: np.ndarray) -> Any:
        """Round j's part of the problem's cost (the same terms as planner.problem), in stage j."""
        pr = self.pr
        P = pr.P
        x = pr.x
        ix, pix = pr.var.index, pr.par.index
        w = [P[int(pix["w"][k])] for k in range(6)]

        def v(name: str, *i: int) -> Any:
            return x[np.asarray(ix[name][i]).ravel().tolist()]

        def par(name: str, *i: int) -> Any:
            idx = np.asarray(pix[name]).reshape(-1, 3)[i[0]] if i else np.asarray(pix[name]).ravel()
            return P[np.asarray(idx).ravel().tolist()]

        M, N, S = pr.M, pr.N, pr.S
        eps_abs, eps_step = 1e-2, 1e-3  # planner.problem._EPS_ABS, _EPS_STEP
        cost = 0
        for i in range(N):
            for s in range(S):
                Fc = v("F", j, i, s)
                cost += w[4] * (Fc[2] + ca.sqrt(Fc[0] ** 2 + Fc[1] ** 2 + eps_abs ** 2) - eps_abs) + w[5] * ca.sumsqr(Fc)
        if j >= 1:
            com_p = par("com0") if j == 1 else v("com", j - 2)
            rpy_p = par("rpy0") if j == 1 else v("rpy", j - 2)
            cost += w[1] * ca.sumsqr(v("com", j - 1) - com_p) + w[2] * ca.sumsqr(v("rpy", j - 1) - rpy_p)
            for i in range(N):
                p_p = par("p0", i) if j == 1 else v("p", j - 2, i)
                d = v("p", j - 1, i) - p_p
                cost += w[3] * ((ca.sqrt(ca.sumsqr(d) + eps_step ** 2) - eps_step) if pr.structure.foot_step_cost == "norm"
                                else ca.sumsqr(d))
        if j == M:
            cost += w[0] * sum(ca.sumsqr(v("p", M - 1, i) - par("goal", i)) for i in range(N))
        mine = np.nonzero(prod_r == j)[0].tolist()
        if mine:
            cost += P[int(np.asarray(pix["rho"]).ravel()[0])] * ca.sum1(prods[mine])
        return ca.substitute(cost, x, X)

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
        if j == 0:
            sc = self.pr.scenario
            base = {"com": np.asarray(sc.initial_com), "rpy": np.asarray(sc.initial_rpy),
                    "p": np.array([sc.initial_feet[leg].p for leg in self.pr.legs])}[name]
            return float(base[pos])
        return float(xo[int(idx[j - 1][pos])])

    def to_x(self, z: np.ndarray) -> np.ndarray:
        xo = np.where(self.fixed, self.lbx, 0.0).astype(float)
        k = 0
        for kind, j, cols in self.z_parts:
            for c in cols:
                if c >= 0 and not (kind == "s" and self.rnd[c] != j):
                    xo[c] = z[k]
                k += 1
        return xo


_CSR: dict[int, list[list[int]]] = {}


def _cols(sp: Any, row: int) -> list[int]:
    """Columns of one row of a CasADi sparsity pattern (rows grouped once per pattern)."""
    key = id(sp)
    if key not in _CSR:
        rows, cols = sp.get_triplet()
        out: list[list[int]] = [[] for _ in range(sp.size1())]
        for r, c in zip(rows, cols):
            out[r].append(int(c))
        _CSR[key] = out
    return _CSR[key][row]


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
    if args.stage == "raw":
        bounds = pr.bounds(st)
        x0 = initial_guess(pr, st, args.start)
        P = pr.parameters(st, 1.0, 10.0 * st.complementarity.start)
        kind = "homotopy"
    elif args.stage == "settle":  # the penalty stage from start k's presolved point (M = 3, 4 in the planner)
        from planner.homotopy import _sequence_informed_guess

        bounds = pr.bounds(st)
        x0, _, informed = _sequence_informed_guess(pr, st, args.start, frozenset())
        assert informed, "this start has no presolved point"
        P = pr.parameters(st, 1.0, 1000.0 * st.complementarity.start)
        kind = "settle"
    else:
        mr = start_move_rounds(pr, st, args.start)
        loaded = start_load_pattern(pr, st, args.start)
        steps = guess_steps(pr)
        bounds = fixed_sequence_bounds(pr, st, mr, loaded=loaded, steps=steps)
        x0 = initial_guess(pr, st, args.start, mr, jitter=False, loaded=loaded, steps=steps)
        P = pr.parameters(st, 1.0, 0.0)
        kind = "smooth"
    x0 = np.clip(x0, bounds[0], bounds[1])
    P0 = pr.parameters(st, 1.0, 0.0)
    t0 = time.process_time()
    ocp = OcpForm(pr, bounds, x0, P)
    t_form = time.process_time() - t0
    print(f"M = {args.rounds}, stage {args.stage}, start {args.start}: IPOPT NLP {pr.var.n} variables, "
          f"{pr.g.shape[0]} rows; OCP form {ocp.z.shape[0]} variables, {ocp.g.shape[0]} rows, "
          f"{pr.M + 2} stages (built in {t_form:.2f} s)")
    nlp = {"x": ocp.z, "p": pr.P, "f": ocp.f, "g": ocp.g}
    opts = {"expand": True, "structure_detection": "auto", "equality": ocp.equality, "print_time": False,
            "fatrop": {"print_level": 0, "mu_init": 0.1, "tol": 1e-8, "max_iter": 500}}
    if args.stage == "settle":  # from the point itself, as IPOPT's settle kind
        opts["fatrop"].update({"mu_init": 1e-4, "bound_push": 1e-6, "bound_frac": 1e-6})
    t0 = time.process_time()
    fat = ca.nlpsol("fat", "fatrop", nlp, opts)
    print(f"FATROP built in {time.process_time() - t0:.2f} s")
    z0 = np.clip(ocp.to_z(x0), ocp.lbz, ocp.ubz)
    ipopt = pr.solver(kind=kind)
    for rep in range(args.repeats):
        t0 = time.process_time()
        out = pr.solve_nlp(x0, P, bounds, kind=kind)
        ti = time.process_time() - t0
        ci = pr.evaluate(out.x, P0)["cost"]
        t0 = time.process_time()
        sol = fat(x0=z0, p=P, lbx=ocp.lbz, ubx=ocp.ubz, lbg=ocp.lbg, ubg=ocp.ubg)
        tf = time.process_time() - t0
        stf = fat.stats()
        xf = ocp.to_x(np.asarray(sol["x"]).ravel())
        cf = pr.evaluate(xf, P0)["cost"]
        viol = _violation(pr, xf, P, bounds)
        print(f"  IPOPT : {out.iterations:4d} iterations, {ti:.3f} s CPU ({1000 * ti / max(out.iterations, 1):.1f} ms/it), "
              f"{out.status}, cost {ci:.5f}, complementarity {pr.max_complementarity(out.x, P):.1e}")
        print(f"  FATROP: {int(stf.get('iter_count', -1)):4d} iterations, {tf:.3f} s CPU "
              f"({1000 * tf / max(int(stf.get('iter_count', 1)), 1):.1f} ms/it), {stf.get('return_status')}, "
              f"success {stf.get('success')}, cost {cf:.5f}, complementarity {pr.max_complementarity(xf, P):.1e}, "
              f"max violation of the original rows {viol:.1e}")
    return 0


def _violation(pr: TransitionProblem, x: np.ndarray, P: np.ndarray, bounds: tuple[np.ndarray, ...]) -> float:
    lbx, ubx, lbg, ubg = bounds
    g = np.asarray(pr._g_fun(x, P)).ravel()
    return float(max(np.max(np.maximum(lbg - g, 0)), np.max(np.maximum(g - ubg, 0)),
                     np.max(np.maximum(lbx - x, 0)), np.max(np.maximum(x - ubx, 0))))


if __name__ == "__main__":
    sys.exit(main())
