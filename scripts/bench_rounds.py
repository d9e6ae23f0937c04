#!/usr/bin/env python3
"""Does warm-starting M from the solutions of M - 1 (one round inserted) help? Cold against warm.

The M - 1 problem is solved once (every start). Then, taking turns per repeat, the M problem
(built once) is solved cold (every start from its own guess) and warm (planner.rounds.warm_points:
up to half of the starts first try an M - 1 solution with a rest round or a split move inserted,
falling back to their cold path when that fails), each followed by `silvia plan`'s selection.
Prints wall and CPU medians, IPOPT iterations, converged starts and what the selection made of
each: iterations are load-independent, wall time on this shared machine is not.

Usage: python scripts/bench_rounds.py [--scenario parallel-wall | --lm-far] [--rounds 3] [--repeats 3]
       [--starts N] [--workers W] [--foot-step 0.2]

``--lm-far``: the parallel wall with LM starting 0.25 m from its goal (y = 0.44), the other toes
0.21 to 0.22 m from theirs, and a 0.22 m foot step (docs/planner.md, "--rounds auto").
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import resource
import statistics
import sys
import tempfile
import time
from typing import Any


def _cpu() -> float:
    a, b = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return a.ru_utime + a.ru_stime + b.ru_utime + b.ru_stime


def _lm_far(folder: str) -> Any:
    """The LM-far variant as a scenario file (so the plan's copy of the file matches its stance)."""
    from pathlib import Path

    import yaml

    from silvia.scenario import load_scenario

    src = Path(__file__).resolve().parents[1] / "silvia" / "scenarios" / "parallel-wall.yaml"
    d = yaml.safe_load(src.read_text())
    for leg, p in (("LF", [0.25, 0.50, 0.0]), ("LR", [-0.25, 0.50, 0.0]), ("RF", [0.25, -0.50, 0.0]),
                   ("RR", [-0.25, -0.50, 0.0]), ("RM", [0.0, -0.50, 0.0]), ("LM", [0.0, 0.44, 0.0])):
        d["initial"]["feet"][leg]["p"] = p
    d["name"] = "lm-far"
    d["planner"]["step_limits"]["foot"] = 0.22
    path = Path(folder) / "lm-far.yaml"
    path.write_text(yaml.safe_dump(d, sort_keys=False))
    return load_scenario(path)


def main(argv: list[str] | None = None) -> int:
    from planner.problem import build_problem
    from planner.rounds import warm_points
    from planner.select import select_candidates
    from planner.solve import plan_transition
    from silvia.scenario import load_scenario

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="parallel-wall")
    ap.add_argument("--rounds", type=int, default=3, help="M (warm-started from M - 1)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--starts", type=int, default=None)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--foot-step", type=float, default=None, help="override the foot step limit [m]")
    ap.add_argument("--lm-far", action="store_true", help="the LM-far variant (see the docstring)")
    args = ap.parse_args(argv)
    tmp = tempfile.TemporaryDirectory()
    sc = _lm_far(tmp.name) if args.lm_far else load_scenario(args.scenario)
    if args.starts:
        sc = sc.with_settings(starts=args.starts)
    if args.foot_step:
        sl = sc.planner.step_limits
        sc = sc.with_settings(step_limits=dataclasses.replace(sl, foot=args.foot_step))
    m = args.rounds
    small_sc, big_sc = sc.with_settings(rounds=m - 1), sc.with_settings(rounds=m)
    small = build_problem(small_sc)
    small.prepare()
    t0 = time.perf_counter()
    prev = plan_transition(small_sc, problem=small, workers=args.workers, diagnose=False)
    print(f"M = {m - 1}: {sum(r.success for r in prev.starts)}/{len(prev.starts)} converged, "
          f"{len(prev.candidates)} distinct, {time.perf_counter() - t0:.2f} s", flush=True)
    big = build_problem(big_sc)
    big.prepare()
    points = warm_points((small, prev), big, big_sc, big_sc.planner.starts // 2)
    print(f"warm points for M = {m}: " + "; ".join(f"start {k}: {lab}" for k, (lab, _) in sorted(points.items())))
    load0 = os.getloadavg()
    rows: dict[str, list[dict[str, Any]]] = {"cold": [], "warm": []}
    for _ in range(args.repeats):
        for mode in ("cold", "warm"):
            t0, c0 = time.perf_counter(), _cpu()
            res = plan_transition(big_sc, problem=big, workers=args.workers, diagnose=False,
                                  presolved={k: x for k, (_, x) in points.items()} if mode == "warm" else None)
            solve_t, solve_c = time.perf_counter() - t0, _cpu() - c0
            per_start = {r.start: (r.success, r.iterations) for r in res.starts}
            sel = select_candidates(big_sc, res, fallback_tries=0)
            rows[mode].append({"t": solve_t, "cpu": solve_c, "iters": sum(r.iterations for r in res.starts),
                               "conv": sum(r.success for r in res.starts), "per_start": per_start,
                               "safe": [(r.candidate.sequence.name, round(r.candidate.cost, 5), round(r.min_margin, 3))
                                        for r in sel.ranked],
                               "status": sel.status})
    load1 = os.getloadavg()
    print(f"\nload average (1 min) {load0[0]:.2f} -> {load1[0]:.2f}, {os.cpu_count()} cores, medians of {args.repeats}")
    print(f"| M = {m} | wall s (solve) | CPU s | iterations | converged | selection | safe plans (sequence, cost, least margin) |")
    print("|---|---|---|---|---|---|---|")
    for mode, s in rows.items():
        print(f"| {mode} | {statistics.median(x['t'] for x in s):.2f} | {statistics.median(x['cpu'] for x in s):.2f} | "
              f"{statistics.median(x['iters'] for x in s):.0f} | {s[0]['conv']}/{len(s[0]['per_start'])} | "
              f"{s[0]['status']} | {s[0]['safe'][:3]} |")
    ks = sorted(points)
    c, w = rows["cold"][0]["per_start"], rows["warm"][0]["per_start"]
    print("\nthe warm-started starts, cold -> warm (converged, iterations):")
    for k in ks:
        print(f"  start {k} ({points[k][0]}): {c[k]} -> {w[k]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
