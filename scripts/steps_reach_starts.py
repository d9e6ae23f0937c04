"""Per-start IPOPT calls of a plan, one process (docs/planner.md, "The left legs' reach sphere").

Solves each start with planner.homotopy.solve_start and prints, for every IPOPT call of that
start: its solver kind, iterations, return status, CPU seconds, and (with reach_radius_per_leg)
how far the worst left toe lies outside its sphere at the call's initial point and at its answer
[mm, negative: inside]. ``python scripts/steps_reach_starts.py SCENARIO.yaml M [0,2,4]``.
"""
import dataclasses
import sys
import time

import numpy as np
from silvia.scenario import load_scenario
from planner.problem import ProblemStructure, build_problem, TransitionProblem
from planner.homotopy import solve_start
import planner.leg_reach as LR

path, rounds = sys.argv[1], int(sys.argv[2])
starts = [int(s) for s in sys.argv[3].split(",")] if len(sys.argv) > 3 else None
sc = load_scenario(path)
sc = dataclasses.replace(sc, planner=dataclasses.replace(sc.planner, rounds=rounds))
st = sc.planner
problem = build_problem(sc, ProblemStructure.from_settings(st)); problem.prepare()
grp = problem.group(LR.GROUP) if problem.structure.reach_legs else None
log = []
orig = TransitionProblem.solve_nlp
def wrapped(self, x0, P, bounds, *, kind="homotopy"):
    c0 = time.process_time()
    viol0 = None
    if grp is not None:
        g = np.asarray(self._g_fun(np.clip(x0, bounds[0], bounds[1]), P)).ravel()[grp.start:grp.stop]
        viol0 = float(np.max(np.sqrt(np.maximum(g, 0)) - np.sqrt(bounds[3][grp.start:grp.stop])))
    out = orig(self, x0, P, bounds, kind=kind)
    viol1 = None
    if grp is not None:
        g = np.asarray(self._g_fun(out.x, P)).ravel()[grp.start:grp.stop]
        viol1 = float(np.max(np.sqrt(np.maximum(g, 0)) - np.sqrt(bounds[3][grp.start:grp.stop])))
    st_ = self.solver(kind=kind).stats()
    rest = st_.get("iterations", {})
    log.append(dict(kind=kind, it=out.iterations, status=out.status, cpu=round(time.process_time() - c0, 2),
                    v0=None if viol0 is None else round(viol0*1000, 1), v1=None if viol1 is None else round(viol1*1000, 1)))
    return out
TransitionProblem.solve_nlp = wrapped
tot = 0
for k in (starts if starts is not None else range(st.starts)):
    log.clear(); c0 = time.process_time()
    res = solve_start(problem, st, k)
    cpu = time.process_time() - c0; tot += cpu
    cost = float(problem.evaluate(res.x, problem.parameters(st, 1.0, 0.0))["cost"]) if res.success else None
    print(f"start {k}: ok={res.success} {res.status} it={res.iterations} cpu={cpu:.1f} cost={cost}")
    for e in log:
        print("   ", e)
print(f"TOTAL cpu {tot:.1f}  load {open('/proc/loadavg').read().strip()}")
