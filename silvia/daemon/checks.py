"""A plan the daemon accepts: the same checks for a loaded file and for a fresh solve.

1. ``load_plan`` (schema, every field), 2. ``verify_plan`` (exact physics, as ``silvia verify``),
3. made for the robot the daemon drives (the plan's robot sha256 against the robot file in use),
4. the executor's pre-motion gate ``silvia.execution.check_plan_for_execution`` when that module
   provides it (joint limits, NaNs, servo map, sampled phase feasibility).
"""

from __future__ import annotations

import logging
from typing import Any

from silvia.errors import SilviaError

__all__ = ["PlanRefused", "PlanChecker"]

logger = logging.getLogger(__name__)


class PlanRefused(SilviaError):
    """The plan failed a check; the message lists every reason."""


class PlanChecker:
    """Callable ``checker(path) -> Plan``; raises :class:`PlanRefused` / ConfigError with the reasons."""

    def __init__(self, robot: Any, servo_map: Any):
        self.robot = robot
        self.servo_map = servo_map

    def __call__(self, path: str) -> Any:
        from silvia.plan import load_plan
        from silvia.verify import verify_plan

        plan = load_plan(path)
        reasons = [str(v) for v in verify_plan(plan)]
        want = self.robot.sha256
        got = (plan.robot_source or {}).get("sha256")
        if want and got != want:
            reasons.append(f"the plan was made for robot description sha256 {str(got)[:12]}..., the daemon drives "
                           f"{self.robot.source} with sha256 {want[:12]}...; plan again for this robot")
        if reasons:
            raise PlanRefused(f"{path}: refused ({len(reasons)} reason{'s' if len(reasons) > 1 else ''}): "
                              + "; ".join(reasons))
        try:
            from silvia.execution import check_plan_for_execution  # the trajectory helper's gate
        except ImportError:
            logger.info("silvia.execution.check_plan_for_execution not available: only load+verify+robot checks")
        else:
            check_plan_for_execution(plan, self.robot, self.servo_map)
        return plan
