"""The daemon's planning worker: solve, check and serialise a plan in a process of its own.

    python -m silvia.daemon.plan_worker --robot NAME [--executor-config FILE] -o OUT -- PLAN-ARGS...

Everything CPU-heavy of a ``plan`` request runs here, never in the daemon (whose control loop
would wait for the interpreter lock while it ran): the solve (``silvia plan PLAN-ARGS -o OUT``,
written atomically), then the checks a ``load`` makes (:class:`silvia.daemon.checks.PlanChecker`:
the plan file parsed again, ``silvia verify``, the robot's sha256, the execution gate, the
trajectories and the wire limit). On stdout: one JSON line (the report: ``ok``, ``plan``,
``sequence``, ``checks`` with their times, or ``reason``), then, when ``ok``, the pickled
``(plan, prepared)`` the daemon adopts without redoing any of it. Exit 0 when the plan is
written and passed every check, 1 otherwise.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import pickle
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

__all__ = ["main", "solve_and_check"]


def solve_and_check(plan_args: Sequence[str], out: Path, *, robot: str = "silvia",
                    executor_config: Path | None = None) -> tuple[dict[str, Any], bytes | None]:
    """(report, pickled (plan, prepared) or None). Never raises for a negative answer."""
    from silvia.cli import main as cli

    refused = _scenario_for_another_robot(plan_args, robot)
    if refused is not None:   # the scenario names another robot than the daemon drives: not solved at all
        return {"ok": False, "exit": 2, "refused": True, "reason": refused, "solve_s": 0.0}, None
    t0 = time.perf_counter()
    captured, errors = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(captured), contextlib.redirect_stderr(errors):
        rc = cli(["plan", *plan_args, "-o", str(out), "--json"])
    sys.stderr.write(errors.getvalue())
    solve_s = time.perf_counter() - t0
    if rc != 0 or not out.is_file():
        reason = ""
        try:
            info = json.loads(captured.getvalue().strip().splitlines()[-1])
            reason = info.get("reason") or info.get("status") or ""
        except (ValueError, IndexError):
            lines = [x for x in errors.getvalue().splitlines() if x.strip()]
            reason = lines[-1].strip() if lines else ""
        return {"ok": False, "exit": rc, "reason": reason or f"silvia plan exited {rc}", "solve_s": solve_s}, None
    from drivers.servo_map import load_servo_map
    from silvia.daemon.checks import PlanChecker
    from silvia.robot import load_robot

    t1 = time.perf_counter()
    try:
        robot_in_use = load_robot(robot)
        checker = PlanChecker(robot_in_use, load_servo_map(robot_in_use.source), robot, executor_config)
        plan = checker(str(out))
        prep = checker.prepared(plan)
    except Exception as e:  # refused by a check: the plan file stays for a look, not for a load
        return {"ok": False, "plan": str(out), "refused": True, "solve_s": solve_s,
                "reason": f"planned, but refused by the checks: {e}"}, None
    check_s = time.perf_counter() - t1
    blob = pickle.dumps((plan, prep), protocol=pickle.HIGHEST_PROTOCOL)
    return {"ok": True, "plan": str(out), "sequence": plan.sequence, "rounds": len(plan.rounds) - 1,
            "solve_s": solve_s, "checks": {"verify": True, "robot_sha256": True, "gate": True,
                                           "trajectories": prep is not None, "check_s": check_s},
            "bytes": len(blob)}, blob


def _scenario_for_another_robot(plan_args: Sequence[str], robot: str) -> str | None:
    """Why the scenario (``plan_args[0]``) must not be planned for this daemon, or None. A scenario
    for robot A planned by a daemon that drives robot B would only be refused by the checks after
    the whole solve (silvia.commands.run_robot). A scenario that does not load is left to
    ``silvia plan``, which reports it with its file and field."""
    from silvia.commands.run_robot import check_scenario_robot
    from silvia.errors import ConfigError
    from silvia.robot import load_robot
    from silvia.scenario import load_scenario

    if not plan_args:
        return None
    try:
        scenario = load_scenario(plan_args[0])
    except ConfigError:
        return None
    try:
        check_scenario_robot(scenario, load_robot(robot), who=f"the robot this daemon drives (--robot {robot})")
    except ConfigError as e:
        return str(e)
    return None


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m silvia.daemon.plan_worker", description=__doc__.split("\n\n")[0])
    ap.add_argument("--robot", default="silvia")
    ap.add_argument("--executor-config", type=Path, default=None)
    ap.add_argument("-o", "--output", type=Path, required=True)
    ap.add_argument("plan_args", nargs=argparse.REMAINDER)
    a = ap.parse_args(argv)
    args = a.plan_args[1:] if a.plan_args[:1] == ["--"] else a.plan_args
    # the report goes to the real stdout; anything else printed on fd 1 (by the solver's C code
    # too) goes to stderr, so the daemon reads exactly one JSON line and the pickle
    sys.stdout.flush()
    report_fd = os.dup(1)
    os.dup2(2, 1)
    report, blob = solve_and_check(args, a.output, robot=a.robot, executor_config=a.executor_config)
    sys.stdout.flush()
    with os.fdopen(report_fd, "wb") as out:
        out.write(json.dumps(report).encode() + b"\n")
        if blob is not None:
            out.write(blob)
    return 0 if report["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
