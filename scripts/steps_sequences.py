#!/usr/bin/env python3
"""The paper's steps sequences (Section III-B), imposed, at both brick frictions.

For each of parallel-wall-steps-equal-friction (bricks mu 1.0, the walls') and
parallel-wall-steps (bricks mu 0.5) it solves, with the contacts imposed
(``planner.stepped.solve_stepping_sequence``: LF and LR land on their brick between their two
moves), the paper's 3-3-3 (M = 3) and 3-1-2-2 (M = 4), and the 2-3-3 that the free search finds
(scripts/steps_free_search.py), and for each solution writes the plan,
runs ``silvia verify``'s checks and reports the support margin of every round. An imposed solve
that fails is IPOPT's local answer from 3 guesses, not a proof of infeasibility.

Usage: python scripts/steps_sequences.py [-o DIR] [--brick-mu MU ...] [--sequences 3-3-3,2-3-3]
       (plans written as DIR/<scenario>-<sequence>.yaml; --brick-mu adds parallel-wall-steps@MU)
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

from planner.problem import build_problem, ProblemStructure
from planner.results import PlanResult, to_candidate
from planner.export import plan_from_candidate
from planner.stepped import solve_stepping_sequence
from silvia.plan import write_plan
from silvia.scenario import load_scenario
from silvia.verify import verify_plan

SEQUENCES = {
    "3-3-3": [["LF", "LR", "RM"], ["LM", "RF", "RR"], ["LF", "LR", "RM"]],
    "3-1-2-2": [["LF", "LR", "RM"], ["LM"], ["RF", "RR"], ["LF", "LR"]],
    # what the free search recommends at M = 3 (scripts/steps_free_search.py): the paper's 3-3-3
    # with RM's move put off to round 3, so that no wall pushes sideways while LF and LR stand on
    # the bricks
    "2-3-3": [["LF", "LR"], ["LM", "RF", "RR"], ["LF", "LR", "RM"]],
}
SCENARIOS = ["parallel-wall-steps-equal-friction", "parallel-wall-steps"]


def _scenario(name: str):
    """A bundled scenario, or ``parallel-wall-steps@MU``: the steps scenario with brick friction MU."""
    base, _, mu = name.partition("@")
    sc = load_scenario(base)
    if mu:
        surfs = tuple(dataclasses.replace(s, mu=float(mu)) if s.name.startswith("brick_") else s for s in sc.surfaces)
        sc = dataclasses.replace(sc, surfaces=surfs)
    return sc


def _trajectories(plan) -> str:
    """Whether the executor can build every round's trajectory of ``plan`` (the reason if not)."""
    from drivers.servo_map import load_servo_map
    from silvia.execution import build_round_trajectories, joint_stiffness
    from silvia.execution.config import load_executor_config
    from silvia.execution.path import TrajectoryOptions
    from silvia.robot import resolve_robot_path

    sm = load_servo_map(resolve_robot_path("silvia"))
    opt = TrajectoryOptions(obstacle_clearance_m=load_executor_config().swing.obstacle_clearance_m)
    try:
        return f"{len(build_round_trajectories(plan, joint_stiffness(sm), plan.robot, sm, opt))} rounds built"
    except Exception as e:  # the executor's refusal, reported (a measurement script)
        return "refused: " + " ".join(str(e).split())[:300]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", type=Path, help="folder for the plans (default: none written)")
    ap.add_argument("--brick-mu", type=float, action="append", default=[],
                    help="also parallel-wall-steps with this brick friction (repeatable)")
    ap.add_argument("--sequences", default=",".join(SEQUENCES), help="comma-separated, of " + ", ".join(SEQUENCES))
    ap.add_argument("--radii", help="left legs' reach radii instead of the scenario's, e.g. LF=0.445,LM=0.415,LR=0.445 "
                    "(none: no per-leg radius)")
    ap.add_argument("--trajectories", action="store_true",
                    help="also build the executor's round trajectories of each plan (silvia.execution)")
    args = ap.parse_args()
    if args.output:
        args.output.mkdir(parents=True, exist_ok=True)
    print(f"{'scenario':38s} {'imposed':8s} {'result':40s} margins per round")
    for scn in SCENARIOS + [f"parallel-wall-steps@{mu:g}" for mu in args.brick_mu]:
        for name in args.sequences.split(","):
            seq = SEQUENCES[name]
            sc = _scenario(scn).with_settings(rounds=len(seq), starts=1)
            if args.radii:
                sc = sc.with_settings(reach_radius_per_leg=() if args.radii == "none" else tuple(
                    (k, float(v)) for k, v in (x.split("=") for x in args.radii.split(","))))
            t0 = time.perf_counter()
            pr = build_problem(sc)
            res = solve_stepping_sequence(pr, sc.planner, seq)
            dt = time.perf_counter() - t0
            if not res.success:
                print(f"{scn:38s} {name:8s} {'no solution: ' + res.status:40s} ({res.iterations} it, {dt:.1f} s)")
                continue
            cand = to_candidate(pr, sc.planner, res)
            result = PlanResult("solved", [cand], [res], sc.planner, ProblemStructure.from_settings(sc.planner), dt, 0.0)
            plan = plan_from_candidate(sc, result, cand)
            bad = verify_plan(plan)
            margins = " / ".join(f"{r.margin:.3f}" for r in plan.rounds)
            safe = min(r.margin for r in plan.rounds) >= plan.parameters.min_margin
            verdict = f"{cand.sequence.name}, verify {'ok' if not bad else f'{len(bad)} violations'}, " + (
                "safe" if safe else "below margin")
            print(f"{scn:38s} {name:8s} {verdict:40s} {margins} ({res.iterations} it, {dt:.1f} s)")
            for v in bad[:5]:
                print(f"    {v}")
            if args.trajectories:
                print(f"    trajectories: {_trajectories(plan)}")
            if args.output:
                write_plan(plan, args.output / f"{scn}-{name}.yaml")
    return 0


if __name__ == "__main__":
    sys.exit(main())
