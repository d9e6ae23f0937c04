"""A plan the daemon accepts: the same checks for a loaded file and for a fresh solve.

1. ``load_plan`` (schema, every field), 2. ``verify_plan`` (exact physics, as ``silvia verify``),
3. made for the robot the daemon drives (the plan's robot sha256 against the robot file in use),
4. ``silvia run``'s preparation (``silvia.commands.run_cmd.prepare``: the execution gate with the
   servo map, the trajectories, the stream rate against the wire limit). Its result is kept for
   the executor session, so a plan is prepared once.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from silvia.errors import SilviaError

__all__ = ["PlanChecker", "PlanRefused"]

logger = logging.getLogger(__name__)


class PlanRefused(SilviaError):
    """The plan failed a check; the message lists every reason."""


class PlanChecker:
    """Callable ``checker(path) -> Plan``; raises :class:`PlanRefused` / ConfigError with the reasons."""

    def __init__(self, robot: Any, servo_map: Any, robot_name: str = "silvia", executor_config: Path | None = None):
        self.robot = robot
        self.servo_map = servo_map
        self.robot_name = robot_name
        self.executor_config = executor_config
        self._prepared: dict[int, tuple[Any, Any]] = {}

    def prepared(self, plan: Any) -> Any | None:
        """The ``prepare`` result of a plan this checker accepted (None if the executor is missing)."""
        entry = self._prepared.get(id(plan))
        return entry[1] if entry is not None and entry[0] is plan else None

    def adopt(self, plan: Any, prep: Any) -> None:
        """Keep a plan checked elsewhere (the planning worker ran this same checker on it)."""
        self._remember(plan, prep)

    def _remember(self, plan: Any, prep: Any) -> None:
        if len(self._prepared) >= 4:
            self._prepared.pop(next(iter(self._prepared)))
        self._prepared[id(plan)] = (plan, prep)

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
            from silvia.daemon.executor_session import prepare_plan

            prep = prepare_plan(plan, self.robot_name, self.executor_config)
        except ImportError as e:  # the executor's modules are not all there: load works, motion will not
            logger.warning("plan loaded without silvia run's preparation (%s)", e)
            prep = None
        self._remember(plan, prep)
        return plan
