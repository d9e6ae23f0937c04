#!/usr/bin/env python3
"""The steps scenario by free search (issue 10): what `silvia plan` finds, and what it costs.

Cases (each the same call as `silvia plan SCENARIO [--rounds ...]`: plan_transition, then the
selection, which verifies with the landing rule and keeps the support margin):

  equal-3   parallel-wall-steps-equal-friction, M = 3 (bricks mu 1.0, the walls')
  real-3    parallel-wall-steps, M = 3 (bricks mu 0.5)
  real-4    parallel-wall-steps, M = 4
  auto      parallel-wall-steps --rounds auto (up to --max-rounds)
  CASE@MU   that case with both bricks' friction set to MU (e.g. auto@0.1)

Per case: wall and CPU time (this process and its start processes), IPOPT iterations summed over
the starts, converged starts, the recommended sequence (lifted legs per round) and its least
margin, and the verified plans below the margin limit. The machine's load average is printed:
on a shared machine read CPU and iterations beside the wall time.

Usage: python scripts/steps_free_search.py [--cases equal-3,real-3,real-4,auto] [--starts N]
       [--max-rounds N] [--workers N] [-v]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import resource
import sys
import time

from planner.rounds import search_rounds
from planner.select import select_candidates
from planner.solve import plan_transition
from silvia.scenario import load_scenario

CASES = {
    "equal-3": ("parallel-wall-steps-equal-friction", 3),
    "real-3": ("parallel-wall-steps", 3),
    "real-4": ("parallel-wall-steps", 4),
    "auto": ("parallel-wall-steps", "auto"),
}


def _cpu() -> float:
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def _lifted(cand) -> str:
    return " / ".join(" ".join(r) for r in cand.sequence.lifted)


def _describe(sel) -> str:
    if sel.best is None:
        below = "; ".join(f"{r.candidate.sequence.name} (least margin {r.min_margin:.3f})" for r in sel.below[:4])
        return f"no safe plan ({sel.status}); below the margin limit: {below or 'none'}; failed verify: {len(sel.rejected)}"
    b = sel.best
    return (f"recommended {b.candidate.sequence.name} = {_lifted(b.candidate)}, cost {b.candidate.cost:.5f}, "
            f"margins {' / '.join(f'{m:.3f}' for m in b.margins)}; {len(sel.ranked)} safe, {len(sel.below)} below limit, "
            f"{len(sel.rejected)} failed verify")


def _every_plan(sel) -> str:
    """Every verified plan: safe ones, then those below the margin limit (sequence = lifted legs, least margin, cost)."""
    def one(r) -> str:
        return f"{r.candidate.sequence.name} ({_lifted(r.candidate)}; {r.min_margin:.3f}; {r.candidate.cost:.5f})"
    return ("safe: " + ("; ".join(one(r) for r in sel.ranked) or "none")
            + " | below: " + ("; ".join(one(r) for r in sel.below) or "none"))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default=",".join(CASES), help="comma-separated, of " + ", ".join(CASES))
    ap.add_argument("--starts", type=int, help="starts per solve (default: the scenario's)")
    ap.add_argument("--max-rounds", type=int, default=5, help="limit of the auto case (default 5)")
    ap.add_argument("--workers", type=int, help="start processes (default: the CPU count)")
    ap.add_argument("-v", "--verbose", action="store_true", help="one line per start")
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.1f} / {os.getloadavg()[1]:.1f} (1 / 5 min), {os.cpu_count()} CPUs")
    for name in args.cases.split(","):
        base, _, mu = name.partition("@")
        scn, rounds = CASES[base]
        sc = load_scenario(scn)
        if mu:  # the bricks' friction changed (both tops)
            sc = dataclasses.replace(sc, surfaces=tuple(dataclasses.replace(x, mu=float(mu)) if x.name.startswith("brick_")
                                                        else x for x in sc.surfaces))
            scn = f"{scn}@brick mu {mu}"
        if args.starts:
            sc = sc.with_settings(starts=args.starts)
        t0, c0 = time.perf_counter(), _cpu()
        if rounds == "auto":
            found = search_rounds(sc, max_rounds=args.max_rounds, workers=args.workers)
            wall, cpu = time.perf_counter() - t0, _cpu() - c0
            print(f"{name:8s} {scn} --rounds auto: chosen M = {found.chosen}  ({wall:.1f} s wall, {cpu:.1f} s CPU)")
            for t in found.tried:
                print(f"         M = {t.rounds}: {t.outcome} ({t.reason[:110]}); {t.converged}/{t.starts} converged, "
                      f"{t.iterations} iterations, {t.time_s:.1f} s wall, {t.cpu_s:.1f} s CPU"
                      + (f", {t.sequence}" if t.sequence else ""))
            if found.selection is not None:
                print(f"         {_describe(found.selection)}")
                print(f"         {_every_plan(found.selection)}")
        else:
            sc = sc.with_settings(rounds=rounds)
            res = plan_transition(sc, workers=args.workers, diagnose=False)
            sel = select_candidates(sc, res)
            wall, cpu = time.perf_counter() - t0, _cpu() - c0
            ok = sum(r.success for r in res.starts)
            its = sum(r.iterations for r in res.starts)
            print(f"{name:8s} {scn} M = {rounds}: {ok}/{len(res.starts)} converged, {its} iterations, "
                  f"{wall:.1f} s wall, {cpu:.1f} s CPU")
            print(f"         {_describe(sel)}")
            print(f"         {_every_plan(sel)}")
            if args.verbose:
                for r in res.starts:
                    print(f"         start {r.start}: {'converged' if r.success else r.status}, {r.iterations} it, {r.time_s:.1f} s")
        sys.stdout.flush()
    print(f"load average {os.getloadavg()[0]:.1f} / {os.getloadavg()[1]:.1f} (1 / 5 min) at the end")
    return 0


if __name__ == "__main__":
    sys.exit(main())
