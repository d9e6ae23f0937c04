"""Site variants of the parallel wall: does each still plan, verify, and keep the support margin?

    PYTHONPATH=$PWD python scripts/site_variants.py            # plan, select, verify each variant
    PYTHONPATH=$PWD python scripts/site_variants.py --baseline # only "does the free planner solve it"

The variants change the site (wall distance, wall friction), the robot (mass, torque limit) and the
safety factors. ``--baseline`` uses nothing but ``plan_transition``, so it also runs on a checkout
without the margin (to list the variants that solved before it).

Per variant: wall seconds, CPU seconds (this process and its reaped start processes) and IPOPT
iterations summed over the starts (the selection's fallback solves are in the CPU time, not in the
iterations), the sequences the search found, and the recommended plan's exact cost
(``Candidate.cost``, docs/planner.md "Cost per sequence"). The load average is printed at the start
and the end: the machine is shared, so compare CPU time and iterations rather than wall time.
"""

from __future__ import annotations

import argparse
import copy
import os
import resource
import time
from typing import Any

from silvia.robot import robot_from_dict
from silvia.scenario import Scenario, load_scenario, scenario_from_dict

__all__ = ["VARIANTS", "variant"]


def _walls(d: dict[str, Any], width: float) -> None:
    for s in d["surfaces"]:
        if s["name"] == "left_wall":
            s["origin"][1] = width / 2
        elif s["name"] == "right_wall":
            s["origin"][1] = -width / 2
    for leg, g in d["goal"]["feet"].items():
        g["p"][1] = width / 2 if leg.startswith("L") else -width / 2


def _wall_mu(d: dict[str, Any], mu: float) -> None:
    for s in d["surfaces"]:
        if s["name"] != "ground":
            s["mu"] = mu


VARIANTS: dict[str, dict[str, Any]] = {
    "nominal": {},
    "walls 1.13 m": {"scenario": lambda d: _walls(d, 1.13)},
    "walls 1.33 m": {"scenario": lambda d: _walls(d, 1.33)},
    "wall mu 0.8": {"scenario": lambda d: _wall_mu(d, 0.8)},
    "mass 12 kg": {"robot": lambda r: r.__setitem__("mass", 12.0)},
    "tau_max 22 N·m": {"robot": lambda r: r["limits"].__setitem__("tau_max", 22.0)},
    "S_mu 1.5": {"settings": {"s_mu": 1.5}},
    "S_tau 2.5": {"settings": {"s_tau": 2.5}},
    "S_mu 1.3, S_tau 1.5": {"settings": {"s_mu": 1.3, "s_tau": 1.5}},
}


def variant(name: str) -> Scenario:
    """The parallel-wall scenario changed as ``VARIANTS[name]`` says."""
    base = load_scenario("parallel-wall")
    spec = VARIANTS[name]
    robot = base.robot
    if "robot" in spec:
        rd = copy.deepcopy(robot.data)
        spec["robot"](rd)
        robot = robot_from_dict(rd, source=f"silvia ({name})")
    data = copy.deepcopy(base.data)
    if "scenario" in spec:
        spec["scenario"](data)
    sc = scenario_from_dict(data, robot, source=f"parallel-wall ({name})")
    return sc.with_settings(**spec.get("settings", {}))


def _cpu() -> float:
    """CPU seconds of this process and of its reaped children (the parallel starts)."""
    a, b = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return a.ru_utime + a.ru_stime + b.ru_utime + b.ru_stime


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", action="store_true")
    ap.add_argument("--only", nargs="*", help="variant names (default: all)")
    args = ap.parse_args()
    from planner.solve import plan_transition

    print(f"load average at start: {' '.join(f'{x:.2f}' for x in os.getloadavg())} on {os.cpu_count()} cores")
    for name in args.only or VARIANTS:
        sc = variant(name)
        t0, c0 = time.perf_counter(), _cpu()
        res = plan_transition(sc, diagnose=False)
        iters = sum(s.iterations for s in res.starts)
        seqs = ", ".join(c.sequence.name + ("*" if c.sequence.tipping_rounds() else "") for c in res.candidates)
        if args.baseline:
            dt, cpu = time.perf_counter() - t0, _cpu() - c0
            print(f"{name:<22} {res.status:<10} {dt:5.1f} s wall, {cpu:5.1f} s CPU, {iters} it  {seqs}"
                  "   (* = a two-support round)")
            continue
        from planner.export import plan_from_candidate
        from planner.select import select_candidates
        from silvia.verify import verify_plan

        sel = select_candidates(sc, res)
        dt, cpu = time.perf_counter() - t0, _cpu() - c0
        head = f"{name:<22} {sel.status:<10} {dt:5.1f} s wall, {cpu:5.1f} s CPU, {iters} it  found {seqs or '-'}\n    "
        if sel.best is None:
            print(head + "below margin: "
                  + ", ".join(f"{r.candidate.sequence.name} ({r.min_margin:.3f})" for r in sel.below), flush=True)
            continue
        b = sel.best
        ok = verify_plan(plan_from_candidate(sc, res, b.candidate)) == []
        lifted = " / ".join(" ".join(x) for x in b.candidate.sequence.lifted)
        print(head + f"{b.candidate.sequence.name} ({lifted}) cost {b.candidate.cost:.5f}  margins "
              + " ".join(f"{m:.3f}" for m in b.margins)
              + f"  verify {'OK' if ok else 'FAILS'}; {len(sel.ranked)} safe, {len(sel.below)} below {sel.limit:g}"
              + (f"; fallback: {'; '.join(sel.fallback)}" if sel.fallback else ""), flush=True)
    print(f"load average at end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
