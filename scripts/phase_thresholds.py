#!/usr/bin/env python3
"""Where do the paper's sequence changes happen, under the full-Jacobian and the bound model?

For each sequence of the paper (3-3 tripod, 4-2 corners first, 2-4 middles first) this finds, by
bisection on fixed-sequence feasibility (planner.fixed), the largest S_mu at the nominal S_tau and
the largest S_tau at the nominal S_mu; then it reads off where 3-3 gives way to 4-2 (S_mu up) and
where 2-4 becomes feasible (S_tau down), next to the paper's 1.46 and 0.85. For the bound model it
first finds the largest max||J^T||_inf that keeps the nominal 3-3 feasible (the paper's 0.9635 m
does not), then measures the same thresholds with a constant just below it. Finally the free
planner (multi-start, no sequence given) is run on each side of every threshold to show which
sequences it finds. Thresholds are measured, never tuned.

Usage: python scripts/phase_thresholds.py [SCENARIO] [--starts K] [--no-free]
"""

from __future__ import annotations

import argparse
import sys
import time

from planner.fixed import solve_fixed_sequence
from planner.problem import build_problem
from planner.solve import plan_transition
from silvia.scenario import load_scenario

SEQUENCES = {
    "3-3": [["LF", "LR", "RM"], ["LM", "RF", "RR"]],
    "4-2": [["LF", "LR", "RF", "RR"], ["LM", "RM"]],
    "2-4": [["LM", "RM"], ["LF", "LR", "RF", "RR"]],
}
PAPER = {"s_mu_33_to_42": 1.46, "s_tau_24_appears": 0.85}


def feasible(problem, scenario, seq, **settings) -> bool:
    return solve_fixed_sequence(problem, scenario.with_settings(**settings).planner, seq).success


def largest(problem, scenario, seq, key, lo, hi, rel=0.005, **fixed) -> float | None:
    """Largest value of ``key`` in [lo, hi] keeping ``seq`` feasible (monotone: larger = tighter)."""
    if not feasible(problem, scenario, seq, **{key: lo}, **fixed):
        return None
    if feasible(problem, scenario, seq, **{key: hi}, **fixed):
        return float("inf")
    while hi / lo > 1 + rel:
        mid = (lo * hi) ** 0.5
        if feasible(problem, scenario, seq, **{key: mid}, **fixed):
            lo = mid
        else:
            hi = mid
    return lo


def fmt(x: float | None) -> str:
    return "infeasible" if x is None else ("> range" if x == float("inf") else f"{x:.3f}")


def table(problem, scenario, s_mu0, s_tau0, **fixed) -> dict[str, dict[str, float | None]]:
    out = {}
    for name, seq in SEQUENCES.items():
        out[name] = {
            "s_mu_max": largest(problem, scenario, seq, "s_mu", 0.5, 12.0, s_tau=s_tau0, **fixed),
            "s_tau_max": largest(problem, scenario, seq, "s_tau", 0.2, 20.0, s_mu=s_mu0, **fixed),
        }
    return out


def report(title: str, tab: dict, s_mu0: float, s_tau0: float) -> None:
    print(f"\n{title}")
    print(f"  {'sequence':<10} {'largest S_mu at S_tau=' + format(s_tau0, 'g'):>26} {'largest S_tau at S_mu=' + format(s_mu0, 'g'):>26}")
    for name, row in tab.items():
        print(f"  {name:<10} {fmt(row['s_mu_max']):>26} {fmt(row['s_tau_max']):>26}")
    t33 = tab["3-3"]["s_mu_max"]
    t24 = tab["2-4"]["s_tau_max"]
    print(f"  3-3 gives way to 4-2 as S_mu rises past {fmt(t33)}   (paper: about {PAPER['s_mu_33_to_42']})")
    print(f"  2-4 becomes feasible as S_tau falls below {fmt(t24)}   (paper: about {PAPER['s_tau_24_appears']})")


def free_runs(scenario, points, starts):
    print(f"\nFree planner ({starts} starts, no sequence given):")
    for label, settings in points:
        t0 = time.perf_counter()
        res = plan_transition(scenario.with_settings(starts=starts, **settings), diagnose=False)
        seqs = ", ".join(f"{c.sequence.name} [{' | '.join(' '.join(x) for x in c.sequence.lifted)}] {c.cost:.4f}"
                         for c in res.candidates) or "none (infeasible)"
        print(f"  {label:<34} {time.perf_counter() - t0:5.1f} s  {seqs}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default="parallel-wall")
    ap.add_argument("--starts", type=int, default=8)
    ap.add_argument("--no-free", action="store_true", help="skip the free multi-start runs")
    args = ap.parse_args(argv)
    sc = load_scenario(args.scenario)
    s_mu0, s_tau0 = sc.planner.s_mu, sc.planner.s_tau
    full = build_problem(sc.with_settings(torque_model="full"))
    tab_full = table(full, sc.with_settings(torque_model="full"), s_mu0, s_tau0)
    report("Full-Jacobian torque model |J(q)^T f| <= tau_max/S_tau", tab_full, s_mu0, s_tau0)

    bound_sc = sc.with_settings(torque_model="bound")
    bound = build_problem(bound_sc)
    paper_jt = sc.robot.max_jt_inf
    ok_paper = feasible(bound, bound_sc, SEQUENCES["3-3"])
    jt_max = largest(bound, bound_sc, SEQUENCES["3-3"], "max_jt_inf", 0.05, paper_jt)
    print("\nBound model ||f||_inf <= tau_max/(S_tau·max||J^T||_inf):")
    print(f"  nominal 3-3 with the paper's max||J^T||_inf = {paper_jt} m: {'feasible' if ok_paper else 'infeasible'}")
    if jt_max is None:
        print("  no max||J^T||_inf in [0.05, paper] makes the nominal 3-3 feasible")
        return 0
    jt = 0.95 * jt_max
    print(f"  largest max||J^T||_inf keeping the nominal 3-3 feasible: {fmt(jt_max)} m "
          f"({paper_jt / jt_max:.2f}x smaller than the paper's constant); using --max-jt {jt:.4f}")
    tab_bound = table(bound, bound_sc, s_mu0, s_tau0, max_jt_inf=jt)
    report(f"Bound model with --max-jt {jt:.4f}", tab_bound, s_mu0, s_tau0)

    if not args.no_free:
        t33, t24 = tab_full["3-3"]["s_mu_max"], tab_full["2-4"]["s_tau_max"]
        pts = [("nominal", {})]
        if t33 not in (None, float("inf")):
            pts += [(f"S_mu {0.9 * t33:.2f} (below 3-3 limit)", {"s_mu": 0.9 * t33}),
                    (f"S_mu {1.1 * t33:.2f} (above 3-3 limit)", {"s_mu": 1.1 * t33})]
        if t24 not in (None, float("inf")):
            pts += [(f"S_tau {1.1 * t24:.2f} (2-4 infeasible)", {"s_tau": 1.1 * t24}),
                    (f"S_tau {0.9 * t24:.2f} (2-4 feasible)", {"s_tau": 0.9 * t24})]
        pts += [("M=3, switchability off", {"rounds": 3, "switchability": False})]
        free_runs(sc, pts, args.starts)
    return 0


if __name__ == "__main__":
    sys.exit(main())
