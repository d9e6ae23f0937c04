#!/usr/bin/env python3
"""What `silvia plan NAME` recommends for every bundled scenario, and what the search cost.

Per scenario (its own settings; ``NAME@M`` plans M rounds instead): the free multi-start plan
(planner.solve.plan_transition) and the selection (planner.select.select_candidates: verify, support
margin, fallback), as `silvia plan` runs them. Prints converged starts, IPOPT iterations summed over the
starts, wall and CPU seconds (this process and its start processes), the recommended sequence (legs per
round), its cost and least margin, and the fallback's notes. The load average is printed: on a shared
machine read CPU and iterations beside the wall time. A tool to compare two trees' answers
(run it with each tree first on PYTHONPATH).

Usage: python scripts/scenario_recommendations.py [NAME[@M] ...] [--workers N]
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import time

from planner.select import select_candidates
from planner.solve import plan_transition
from silvia.scenario import bundled_scenarios, load_scenario


def _cpu() -> float:
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", help="bundled scenario names, NAME@M for M rounds (default: every one)")
    ap.add_argument("--workers", type=int, help="start processes (default: the CPU count)")
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.1f} / {os.getloadavg()[1]:.1f} (1 / 5 min), {os.cpu_count()} CPUs")
    for name in args.names or list(bundled_scenarios()):
        base, _, m = name.partition("@")
        sc = load_scenario(base)
        if m:
            sc = sc.with_settings(rounds=int(m))
        t0, c0 = time.perf_counter(), _cpu()
        res = plan_transition(sc, workers=args.workers, diagnose=False)
        conv = sum(r.success for r in res.starts)
        its = sum(r.iterations for r in res.starts)
        sel = select_candidates(sc, res)
        wall, cpu = time.perf_counter() - t0, _cpu() - c0
        head = f"{name} (M = {sc.planner.rounds}): {conv}/{len(res.starts)} converged, {its} it, {wall:.1f} s wall, {cpu:.1f} s CPU"
        if sel.best is None:
            print(f"{head}: no recommendation ({sel.status}); fallback: {'; '.join(sel.fallback) or '-'}")
        else:
            b = sel.best
            lifted = " / ".join(" ".join(r) for r in b.candidate.sequence.lifted)
            print(f"{head}: {b.candidate.sequence.name} ({lifted}), cost {b.candidate.cost:.5f}, "
                  f"least margin {b.min_margin:.3f}; {len(sel.ranked)} safe"
                  + (f"; fallback: {'; '.join(sel.fallback)}" if sel.fallback else ""))
        sys.stdout.flush()
    print(f"load average {os.getloadavg()[0]:.1f} / {os.getloadavg()[1]:.1f} (1 / 5 min) at the end")
    return 0


if __name__ == "__main__":
    sys.exit(main())
