"""``silvia verify``: check a plan file with exact physics, independently of the planner."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from silvia.exit_codes import EXIT_NEGATIVE, EXIT_OK


def add_command(sub: Any) -> None:
    p = sub.add_parser("verify", help="check a plan file with exact physics",
                       description="Check equilibrium, friction, joint torques, joint limits, no slip, contacts, "
                       "switchability and the goal. Exit 0 when the plan holds, 1 with every violation, 2 bad file.")
    p.add_argument("plan", type=Path, help="a silvia-plan/1 YAML file")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from silvia.kinematics import RobotKinematics
    from silvia.margin import round_margin
    from silvia.plan import load_plan
    from silvia.verify import verify_plan, violations_as_dicts

    plan = load_plan(args.plan)
    kin = RobotKinematics(plan.robot)
    prm = plan.parameters
    margins = [round_margin(plan.robot, plan.surfaces, r, prm.s_mu, prm.s_tau, kin, prm.margin_length)
               for r in plan.rounds]
    violations = verify_plan(plan, kin=kin, margins=margins)
    if args.json:
        print(json.dumps({"plan": str(args.plan), "ok": not violations, "sequence": plan.sequence,
                          "rounds": len(plan.rounds) - 1, "margins": [m.margin for m in margins],
                          "margin_weakest": [m.weakest for m in margins], "min_margin": prm.min_margin,
                          "robot_min_margin": plan.robot.toe_contact.min_margin,
                          "violations": violations_as_dicts(violations)}))
        return EXIT_NEGATIVE if violations else EXIT_OK
    print(f"{args.plan}: support margin per round (recomputed): "
          + ", ".join(f"{m.margin:.3f}" for m in margins)
          + f" (limit the plan was made with {prm.min_margin:g}, the robot's {plan.robot.toe_contact.min_margin:g})")
    if min(m.margin for m in margins) < plan.robot.toe_contact.min_margin:
        print(f"  WARNING: below the robot's toe_contact.min_margin; it was planned with --min-margin {prm.min_margin:g}")
    if violations:
        print(f"{args.plan}: {len(violations)} violation{'s' if len(violations) > 1 else ''}:")
        for v in violations:
            print(f"  {v}")
    else:
        print(f"{args.plan}: OK: sequence {plan.sequence}, {len(plan.rounds) - 1} rounds; equilibrium, friction, "
              "torque, joint limits, no slip, contacts, switchability, support margins, the sequence and the "
              "initial stance and goal all hold"
              + (f"; the contact torques of the bar toes ({' '.join(plan.robot.toe_contact.bar_legs())}) too"
                 if plan.robot.toe_contact.bar_legs() else "")
              + (f"; no toe, femur or tibia enters the obstacles ({' '.join(o.name for o in plan.obstacles)})"
                 if plan.obstacles else ""))
    return EXIT_NEGATIVE if violations else EXIT_OK
