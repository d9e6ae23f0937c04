#!/usr/bin/env python3
"""Warm start from the previous result when only S_mu or S_tau change (`plan_transition(warm_start=...)`):
iterations and CPU of cold against warm, for the default warm path (IPOPT's default initial point)
and the measured alternatives from the previous point itself (``planner.homotopy.WARM_SETTLE``:
the penalty stage; ``WARM_POLISH_SETTLED``: the polish).

The nominal parallel wall is solved once (cold); then each case (S_tau 2.0, 2.5; S_mu 1.3, 2.0) is
solved cold and warm by each path, in this process, one start after the other
(``workers=1``, so CPU is ``time.process_time``). Printed per case: iterations, CPU seconds, the
best cost and the distinct sequences found, and the load average. The lever-table row of
docs/planner.md ("warm start from the previous result ...") quotes it.

Usage: python scripts/bench_warm_start.py [--starts 16] [--cases s_tau=2.0,s_tau=2.5,s_mu=1.3,s_mu=2.0]
"""

from __future__ import annotations

import argparse
import os
import time
from typing import Any


def _run(scenario: Any, problem: Any, warm: Any, stage: bool, polish: bool) -> dict[str, Any]:
    import planner.homotopy as H
    from planner.solve import plan_transition

    saved = H.WARM_SETTLE, H.WARM_POLISH_SETTLED
    H.WARM_SETTLE, H.WARM_POLISH_SETTLED = stage, polish
    c0 = time.process_time()
    res = plan_transition(scenario, workers=1, problem=problem, diagnose=False, warm_start=warm)
    cpu = time.process_time() - c0
    H.WARM_SETTLE, H.WARM_POLISH_SETTLED = saved
    return {"iterations": sum(r.iterations for r in res.starts), "cpu": cpu,
            "converged": sum(r.success for r in res.starts),
            "best": res.candidates[0].cost if res.candidates else float("nan"),
            "found": sorted({c.sequence.name for c in res.candidates}),
            "per_sequence": {c.sequence.lifted: c.cost for c in res.candidates}}


def main() -> None:
    from planner.problem import ProblemStructure, build_problem
    from planner.solve import plan_transition
    from silvia.scenario import load_scenario

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--starts", type=int, default=16)
    ap.add_argument("--cases", default="s_tau=2.0,s_tau=2.5,s_mu=1.3,s_mu=2.0")
    ap.add_argument("--paths", default="cold,warm,warm-settle,warm-polish")
    args = ap.parse_args()
    base = load_scenario("parallel-wall").with_settings(starts=args.starts)
    problem = build_problem(base, ProblemStructure.from_settings(base.planner))
    problem.prepare()
    for kind in ("warm_settle", "polish_settled"):
        problem.solver(kind=kind)  # built once here, not inside a timed run
    la = os.getloadavg()
    print(f"{args.starts} starts, load average {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}")
    nominal = plan_transition(base, workers=1, problem=problem, diagnose=False)
    print(f"nominal (S_mu {base.planner.s_mu:g}, S_tau {base.planner.s_tau:g}): "
          f"{sum(r.iterations for r in nominal.starts)} iterations, best {nominal.candidates[0].cost:.5f}")
    print(f"{'case':<12}{'path':<15}{'iterations':>11}{'CPU s':>8}{'conv':>6}{'best':>10}  found")
    for case in args.cases.split(","):
        key, val = case.split("=")
        sc = base.with_settings(**{key: float(val)})
        paths = {"cold": (None, False, False), "warm": (nominal, False, False),
                 "warm-settle": (nominal, True, True), "warm-polish": (nominal, False, True)}
        ref = None
        for name in args.paths.split(","):
            r = _run(sc, problem, *paths[name])
            ref = ref or r["per_sequence"]
            # lifted sets whose best cost differs from the first path's (or that it did not find)
            moved = sum(1 for k, c in r["per_sequence"].items() if k not in ref or abs(ref[k] - c) > 1e-5)
            print(f"{case:<12}{name:<15}{r['iterations']:>11}{r['cpu']:8.2f}{r['converged']:>6}{r['best']:10.5f}  "
                  f"{' '.join(r['found'])}  ({len(r['per_sequence'])} distinct, {moved} unlike the first path's)",
                  flush=True)
    la = os.getloadavg()
    print(f"load average at the end {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}")


if __name__ == "__main__":
    main()
