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
    from silvia.plan import load_plan
    from silvia.verify import verify_plan, violations_as_dicts

    plan = load_plan(args.plan)
    violations = verify_plan(plan)
    if args.json:
        print(json.dumps({"plan": str(args.plan), "ok": not violations, "sequence": plan.sequence,
                          "rounds": len(plan.rounds) - 1, "violations": violations_as_dicts(violations)}))
    elif violations:
        print(f"{args.plan}: {len(violations)} violation{'s' if len(violations) > 1 else ''}:")
        for v in violations:
            print(f"  {v}")
    else:
        print(f"{args.plan}: OK: sequence {plan.sequence}, {len(plan.rounds) - 1} rounds; equilibrium, friction, "
              "torque, joint limits, no slip, contacts, switchability and goal all hold")
    return EXIT_NEGATIVE if violations else EXIT_OK
