#!/usr/bin/env python3
"""Per-iteration cost of one IPOPT stage at large M (issue 7): MUMPS pivot orders, and the
variables and rows ordered by round (a banded KKT) instead of by family.

The stage is start 0's first homotopy stage from its interpolated guess (rho = 10 x the first
penalty, what planner.homotopy runs at M >= 3; about 135 iterations at M = 8), long enough to
read CPU seconds per iteration; every variant solves it from the same point. CPU seconds are
this process's (time.process_time), so other jobs on the machine inflate them far less than wall.

Usage: python scripts/bench_kkt_order.py [--rounds 8] [--repeats 2] [--variants default,amd,...]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import casadi as ca
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from planner.guess import initial_guess  # noqa: E402
from planner.problem import build_problem  # noqa: E402
from silvia.scenario import load_scenario  # noqa: E402

PIVOT_ORDER = {"amd": 0, "amf": 2, "pord": 4, "metis": 5, "qamd": 6, "auto": 7}  # IPOPT's mumps_pivot_order


def round_order(pr) -> tuple[np.ndarray, np.ndarray]:
    """Permutations of the variables and of the rows that sort them by round (stable within one)."""
    vr = np.zeros(pr.var.n)
    for name, idx in pr.var.index.items():
        off = 1 if name in ("com", "rpy", "p", "support") else 0  # these start at round 1
        for j in range(idx.shape[0]):
            vr[np.asarray(idx[j]).ravel()] = j + off
    rr = np.zeros(pr.g.shape[0])
    for grp in pr.groups:
        rr[grp.start:grp.stop] = [r[0] for r in grp.rows]
    return np.argsort(vr, kind="stable"), np.argsort(rr, kind="stable")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=8)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--variants", default="default,amd,amf,pord,metis,qamd,by-round")
    args = ap.parse_args(argv)
    sc = load_scenario("parallel-wall").with_settings(rounds=args.rounds)
    st = sc.planner
    pr = build_problem(sc)
    lbx, ubx, lbg, ubg = pr.bounds(st)
    x0 = np.clip(initial_guess(pr, st, 0), lbx, ubx)
    P = pr.parameters(st, 1.0, 10.0 * st.complementarity.start)
    base = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.max_iter": 500, "ipopt.tol": 1e-8,
            "ipopt.constr_viol_tol": 1e-8, "ipopt.bound_relax_factor": 0.0, "ipopt.mu_strategy": "adaptive",
            "ipopt.linear_solver": "mumps", "expand": True}  # planner.problem's homotopy solver
    vperm, rperm = round_order(pr)
    print(f"M = {args.rounds}: {pr.var.n} variables, {pr.g.shape[0]} rows")
    for v in args.variants.split(","):
        opts = dict(base)
        x, g, perm_x, perm_g = pr.x, pr.g, np.arange(pr.var.n), np.arange(pr.g.shape[0])
        if v in PIVOT_ORDER:
            opts["ipopt.mumps_pivot_order"] = PIVOT_ORDER[v]
        elif v == "by-round":
            perm_x, perm_g = vperm, rperm
            x, g = pr.x[perm_x.tolist()], pr.g[perm_g.tolist()]
        elif v != "default":
            raise SystemExit(f"unknown variant {v}")
        solver = ca.nlpsol("s", "ipopt", {"x": x, "p": pr.P, "f": pr.f, "g": g}, opts)
        rows = []
        for _ in range(args.repeats):
            t0 = time.process_time()
            sol = solver(x0=x0[perm_x], p=P, lbx=lbx[perm_x], ubx=ubx[perm_x], lbg=lbg[perm_g], ubg=ubg[perm_g])
            dt = time.process_time() - t0
            s = solver.stats()
            reg = np.asarray(s["iterations"]["regularization_size"])
            rows.append((dt, int(s["iter_count"]), s["return_status"], int((reg > 0).sum()),
                         float(sol["f"])))
        dt = statistics.median(r[0] for r in rows)
        it = rows[0][1]
        print(f"  {v:<9} {it:4d} iterations ({rows[0][3]} with a Hessian correction), {dt:.3f} s CPU, "
              f"{1000 * dt / max(it, 1):.2f} ms/iteration, {rows[0][2]}, f {rows[0][4]:.6f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
