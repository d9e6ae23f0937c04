"""Time of the support margin (silvia.margin) and of the plan selection, medians.

    PYTHONPATH=$PWD python scripts/bench_margin.py [--repeat 20]

Uses the imposed tripod of the parallel wall (one smooth solve) so that the timing is of the
margin LP and the selection, not of the search.
"""

from __future__ import annotations

import argparse
import statistics
import time

from planner.fixed import plan_sequence
from planner.export import plan_from_candidate
from planner.select import select_candidates
from silvia.kinematics import RobotKinematics
from silvia.margin import round_margin
from silvia.scenario import load_scenario


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=20)
    args = ap.parse_args()
    sc = load_scenario("parallel-wall")
    res = plan_sequence(sc, [["LF", "LR", "RM"], ["LM", "RF", "RR"]])
    plan = plan_from_candidate(sc, res, res.best)
    kin = RobotKinematics(sc.robot)
    for r in plan.rounds:
        times = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            m = round_margin(plan.robot, plan.surfaces, r, 1.1, 1.8, kin, plan.parameters.margin_length)
            times.append(time.perf_counter() - t0)
        n = sum(lr.state == "stance" for lr in r.legs.values())
        print(f"round {r.index} ({n} supports): margin {m.margin:.3f}, median {statistics.median(times) * 1000:.1f} ms "
              f"(min {min(times) * 1000:.1f}, {args.repeat} runs)")
    times = []
    for _ in range(max(3, args.repeat // 4)):
        cands = list(res.candidates)
        t0 = time.perf_counter()
        res.candidates = cands
        select_candidates(sc, res, fallback_tries=0)
        times.append(time.perf_counter() - t0)
        res.candidates = cands
    print(f"select_candidates, one candidate (export, verify, 3 margins): median {statistics.median(times) * 1000:.0f} ms")


if __name__ == "__main__":
    main()
