#!/usr/bin/env python3
"""Every start of the parallel-wall plan at M rounds, this tree's path against the session-2 one
(planner.homotopy.POST_PRESOLVE_BY_ROUNDS = False), in-process one start after the other: CPU
seconds, iterations, starts converged and the distinct sequences found, best first.

Usage: python scripts/growth_plans.py [--rounds 4,8] [--starts 16] [--paths new,old]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import planner.homotopy as homotopy  # noqa: E402
from planner.problem import build_problem  # noqa: E402
from planner.solve import plan_transition  # noqa: E402
from silvia.scenario import load_scenario  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", default="4,8")
    ap.add_argument("--starts", type=int, default=16)
    ap.add_argument("--paths", default="new,old")
    args = ap.parse_args(argv)
    for m in (int(x) for x in args.rounds.split(",")):
        sc = load_scenario("parallel-wall").with_settings(rounds=m, starts=args.starts)
        pr = build_problem(sc)
        pr.prepare()
        for path in args.paths.split(","):
            homotopy.POST_PRESOLVE_BY_ROUNDS = path == "new"
            pr.memo.clear()
            t0 = time.process_time()
            res = plan_transition(sc, problem=pr, workers=1, diagnose=False)
            cpu = time.process_time() - t0
            ok = [s for s in res.starts if s.success]
            per = " ".join(f"{s.start}:{s.iterations}" for s in res.starts)
            print(f"M = {m}, {path}: {cpu:.2f} s CPU, {sum(s.iterations for s in res.starts)} iterations, "
                  f"{len(ok)}/{len(res.starts)} converged, {len(res.candidates)} distinct; best "
                  + ", ".join(f"{c.sequence.name} {c.cost:.5f}" for c in res.candidates[:4]), flush=True)
            print(f"   iterations per start {per}", flush=True)
            print(f"   wall s per start " + " ".join(f"{s.start}:{s.time_s:.2f}" for s in res.starts), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
