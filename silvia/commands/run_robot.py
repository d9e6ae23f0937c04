"""Which robot a scenario runs on: the one it names, never another one by accident.

A scenario names its robot (``robot:``), and the planner plans for exactly that description. So
``silvia run SCENARIO`` (and a daemon's ``plan`` request) runs with the scenario's robot. A robot
named on the command line (``--robot``) or driven by the daemon that is another description is a
user error (a scenario for robot A run on robot B), refused before anything is planned or sent.

"Another description" is decided as the execution gate decides it for a plan: by the canonical
data (:func:`silvia.execution.gate.canonical_sha256`), so a copy of the same file compares equal.
A plan file is not handled here: for a plan the robot in use is what matters, and the gate
compares the plan's embedded description with it.
"""

from __future__ import annotations

from typing import Any

from silvia.errors import ConfigError

__all__ = ["check_scenario_robot", "robot_for_scenario", "same_robot"]


def same_robot(a: Any, b: Any) -> bool:
    """The two robot descriptions carry the same data (servos included), whatever their files."""
    from silvia.execution.gate import canonical_sha256

    return canonical_sha256(a.data) == canonical_sha256(b.data)


def check_scenario_robot(scenario: Any, robot_in_use: Any, *, who: str = "--robot") -> None:
    """Raise ConfigError (exit 2) when ``robot_in_use`` is not the robot ``scenario`` is for."""
    mine = scenario.robot
    if same_robot(mine, robot_in_use):
        return
    raise ConfigError(
        f"scenario {scenario.name} is for robot {mine.name} ({mine.source}), but {who} is robot "
        f"{robot_in_use.name} ({robot_in_use.source}), another robot description; a scenario is planned for the "
        f"robot it names: leave out --robot to run it on {mine.name}, or use a scenario whose robot: is "
        f"{robot_in_use.name}", source=scenario.source, field="robot")


def robot_for_scenario(scenario: Any, robot: str | None) -> Any:
    """The robot to run ``scenario`` on: its own, or ``robot`` (a bundled name or path) if that is the same."""
    if robot is None:
        return scenario.robot
    from silvia.robot import load_robot

    in_use = load_robot(robot)
    check_scenario_robot(scenario, in_use, who=f"--robot {robot}")
    return in_use
