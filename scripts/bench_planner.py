#!/usr/bin/env python3
"""Planner benchmark: median solve times and iteration counts, printed as tables.

1. The nominal parallel-wall plan as `silvia plan` runs it (every start, parallel processes),
   median over --repeats runs, solver built once.
2. One start (start 0, in-process) for M = 2 .. 8 rounds, median over --repeats runs, with its
   IPOPT iterations, and the time ratio to M = 2 (linear growth would be M/2).
3. One fixed-sequence solve (the 3-3 tripod, contacts imposed: no complementarity) for scale.
4. With --compare-methods: the penalty and the Scholtes homotopy on the nominal case, on S_mu 5.5
   and on M = 4 (one full multi-start run each: converged starts, iterations, time).

Timings are wall clock on a shared machine: read medians, not single runs.
Usage: python scripts/bench_planner.py [--repeats 5] [--max-rounds 8]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

from planner.fixed import solve_fixed_sequence
from planner.problem import build_problem
from planner.solve import plan_transition, solve_start
from silvia.scenario import load_scenario


def median_time(fn, repeats):
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), min(times), max(times), out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--max-rounds", type=int, default=8)
    ap.add_argument("--starts", type=int, default=None, help="starts for the full nominal solve (default: the scenario's)")
    ap.add_argument("--compare-methods", action="store_true", help="also compare the penalty and Scholtes homotopies")
    args = ap.parse_args(argv)
    sc = load_scenario("parallel-wall")
    if args.starts:
        sc = sc.with_settings(starts=args.starts)

    t0 = time.perf_counter()
    problem = build_problem(sc)
    problem.solver()
    build = time.perf_counter() - t0
    print(f"build (NLP + IPOPT solver): {build:.3f} s, {problem.var.n} variables, {problem.g.shape[0]} constraint rows")

    med, lo, hi, res = median_time(lambda: plan_transition(sc, problem=problem, diagnose=False), args.repeats)
    iters = sum(r.iterations for r in res.starts)
    print(f"\nnominal plan ({sc.planner.starts} starts, parallel): median {med:.2f} s (min {lo:.2f}, max {hi:.2f}) "
          f"over {args.repeats} runs; {iters} IPOPT iterations in all; best {res.best.sequence.name if res.best else '-'}")

    tripod = [["LF", "LR", "RM"], ["LM", "RF", "RR"]]
    med, lo, hi, r = median_time(lambda: solve_fixed_sequence(problem, sc.planner, tripod), args.repeats)
    print(f"fixed 3-3 tripod (contacts imposed): median {med * 1000:.0f} ms, {r.iterations} iterations")

    print(f"\none start (start 0, in-process), median of {args.repeats}:")
    print(f"{'M':>3} {'vars':>6} {'rows':>6} {'median s':>9} {'min s':>7} {'iters':>6} {'ms/iter':>8} {'t/t(M=2)':>9} {'M/2':>5}  status")
    base = None
    for m in range(2, args.max_rounds + 1):
        s = sc.with_settings(rounds=m)
        pr = build_problem(s)
        pr.solver()
        med, lo, hi, r = median_time(lambda pr=pr, s=s: solve_start(pr, s.planner, 0), args.repeats)
        base = base or med
        print(f"{m:>3} {pr.var.n:>6} {pr.g.shape[0]:>6} {med:>9.3f} {lo:>7.3f} {r.iterations:>6} "
              f"{1000 * med / max(r.iterations, 1):>8.2f} {med / base:>9.2f} {m / 2:>5.1f}  {r.status}")

    if args.compare_methods:
        from silvia.scenario import ComplementaritySchedule

        methods = {"penalty": sc.planner.complementarity,
                   "scholtes": ComplementaritySchedule("scholtes", 1.0, 1e-8, 0.1, 1e-6)}
        print("\ncomplementarity method (one multi-start run each):")
        print(f"{'method':<9} {'case':<10} {'time s':>7} {'converged':>10} {'iters':>7}  sequences found")
        for case, kw in (("nominal", {}), ("S_mu 5.5", {"s_mu": 5.5}), ("M = 4", {"rounds": 4})):
            for name, sched in methods.items():
                t0 = time.perf_counter()
                res = plan_transition(sc.with_settings(complementarity=sched, **kw), diagnose=False)
                ok = sum(r.success for r in res.starts)
                seqs = ", ".join(c.sequence.name for c in res.candidates)
                print(f"{name:<9} {case:<10} {time.perf_counter() - t0:>7.1f} {ok:>4}/{len(res.starts):<5} "
                      f"{sum(r.iterations for r in res.starts):>7}  {seqs}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
