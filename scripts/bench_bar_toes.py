"""What bar toes cost the planner: NLP size, fixed-sequence solves and the margin LP, point vs bar.

    PYTHONPATH=$PWD python scripts/bench_bar_toes.py [--repeats 5] [--starts 0]

Point toes (silvia) and bar toes on LM RM (silvia-bar-toes) on the nominal parallel wall, taking
turns sample by sample so that a load change hits both alike. Prints medians of wall and CPU time,
IPOPT iterations, the load average, and each plan's round margins. ``--starts N`` also times one
free multi-start ``plan_transition`` with N starts per robot (slow: 0 skips it).
"""

from __future__ import annotations

import argparse
import copy
import os
import statistics
import time

from planner.export import plan_from_candidate
from planner.fixed import plan_sequence
from planner.problem import build_problem
from silvia.kinematics import RobotKinematics
from silvia.margin import round_margin
from silvia.robot import load_robot
from silvia.scenario import load_scenario, scenario_from_dict

SEQUENCES = {"3-3": [["LF", "LR", "RM"], ["LM", "RF", "RR"]], "4-2": [["LF", "LR", "RF", "RR"], ["LM", "RM"]]}


def _scenario(robot_name: str):  # type: ignore[no-untyped-def]
    base = load_scenario("parallel-wall")
    data = copy.deepcopy(base.data)
    data["robot"] = robot_name
    return scenario_from_dict(data, load_robot(robot_name), source=base.source, sha256=base.sha256)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--starts", type=int, default=0)
    args = ap.parse_args()
    print(f"load average at start: {os.getloadavg()[0]:.2f}")
    robots = ("silvia", "silvia-bar-toes")
    scen = {r: _scenario(r) for r in robots}
    for r in robots:
        t0 = time.perf_counter()
        p = build_problem(scen[r])
        print(f"{r:16s} build {time.perf_counter() - t0:.2f} s: {p.var.n} variables, {p.g.shape[0]} rows")
    samples: dict[tuple[str, str], list[tuple[float, float, int]]] = {}
    margins: dict[tuple[str, str], list[float]] = {}
    for _ in range(args.repeats):
        for name, lifted in SEQUENCES.items():
            for r in robots:
                w0, c0 = time.perf_counter(), time.process_time()
                res = plan_sequence(scen[r], lifted)
                w, c = time.perf_counter() - w0, time.process_time() - c0
                it = res.best.iterations if res.best is not None else -1
                samples.setdefault((name, r), []).append((w, c, it))
                if res.best is not None and (name, r) not in margins:
                    plan = plan_from_candidate(scen[r], res, res.best)
                    margins[(name, r)] = [round(float(x.margin), 3) for x in plan.rounds]
    print("fixed-sequence solve (plan_sequence, includes its problem build), medians:")
    for (name, r), s in samples.items():
        print(f"  {name} {r:16s} wall {statistics.median(x[0] for x in s):.3f} s, CPU {statistics.median(x[1] for x in s):.3f} s, "
              f"iterations {statistics.median(x[2] for x in s):.0f}, margins {margins.get((name, r))}")
    for r in robots:
        res = plan_sequence(scen[r], SEQUENCES["4-2"])
        plan = plan_from_candidate(scen[r], res, res.best)
        kin = RobotKinematics(plan.robot)
        times = []
        for _ in range(20):
            t0 = time.perf_counter()
            round_margin(plan.robot, plan.surfaces, plan.rounds[0], 1.1, 1.8, kin, plan.parameters.margin_length)
            times.append(time.perf_counter() - t0)
        print(f"margin LP, round 0 (six supports), {r:16s}: median {statistics.median(times) * 1000:.1f} ms of 20")
    if args.starts:
        import dataclasses

        from planner.solve import plan_transition

        for r in robots:
            sc = dataclasses.replace(scen[r], planner=dataclasses.replace(scen[r].planner, starts=args.starts))
            t0 = os.times()
            w0 = time.perf_counter()
            res = plan_transition(sc)
            t1 = os.times()
            cpu = (t1.user + t1.system + t1.children_user + t1.children_system
                   - t0.user - t0.system - t0.children_user - t0.children_system)
            print(f"plan_transition {r:16s} {args.starts} starts: wall {time.perf_counter() - w0:.1f} s, "
                  f"CPU (with the start processes) {cpu:.1f} s, {sum(s.iterations for s in res.starts)} iterations, "
                  f"{sum(s.success for s in res.starts)} converged, sequences {[c.sequence.name for c in res.candidates]}")
    print(f"load average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
