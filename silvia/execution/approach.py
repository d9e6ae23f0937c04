"""The settle move before round 1: from the goals the servos hold now to the first trajectory goal.

At bring-up each servo's goal is its present position, so the robot stands as it was put down
(sagging under its weight, without the VJM offsets). The first sample of round 1 carries the
initial stance's VJM offsets, a few milliradians away. Sending it at once would be a step; this
ramps every joint there with a smooth (quintic, zero velocity and acceleration at both ends)
profile at a bounded joint speed. A start further away than ``max_rad`` is refused: the robot is
not in the plan's initial stance and must be placed there by the operator.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from silvia.errors import SilviaError

__all__ = ["ApproachTrajectory", "NotAtStart"]


class NotAtStart(SilviaError):
    """The robot's posture is too far from the plan's initial stance for a settle move."""

    exit_code = 2


@dataclass(frozen=True)
class _Phase:
    name: str
    t_start: float
    t_end: float
    why_safe: str


@dataclass(frozen=True)
class _Sample:
    goal_rad: np.ndarray
    expected_rad: np.ndarray
    expected_forces: dict
    phase: str
    phase_progress: float
    progress: float


def _smooth(s: float) -> float:
    s = min(max(s, 0.0), 1.0)
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


class ApproachTrajectory:
    """Quintic joint ramp ``goal_from -> goal_to`` (and ``expected_from -> expected_to``)."""

    def __init__(self, goal_from: Sequence[float], goal_to: Sequence[float], expected_from: Sequence[float],
                 expected_to: Sequence[float], *, speed_rad_s: float, max_rad: float,
                 joint_names: Sequence[str] = (), min_duration_s: float = 0.5) -> None:
        self.g0, self.g1 = np.asarray(goal_from, float), np.asarray(goal_to, float)
        self.e0, self.e1 = np.asarray(expected_from, float), np.asarray(expected_to, float)
        d = np.abs(self.g1 - self.g0)
        worst = int(np.argmax(d))
        if d[worst] > max_rad:
            name = joint_names[worst] if joint_names else f"joint {worst}"
            raise NotAtStart(f"{name} is {d[worst]:.3f} rad from the plan's first goal (at most {max_rad:g} rad for a "
                             "settle move): put the robot in the plan's initial stance, or plan from where it stands")
        # quintic peak speed is 1.875 x the mean speed
        self.duration_s = max(min_duration_s, 1.875 * float(d[worst]) / speed_rad_s)
        self.phases = (_Phase("settle", 0.0, self.duration_s,
                              "every joint moves a few milliradians towards the first goal of round 1 (the initial "
                              "stance with its VJM offsets); the contacts do not change"),)

    def sample(self, t: float) -> _Sample:
        s = _smooth(t / self.duration_s)
        return _Sample(self.g0 + s * (self.g1 - self.g0), self.e0 + s * (self.e1 - self.e0), {}, "settle", s, s)

    def reverse(self, until_t: float) -> "ApproachTrajectory":
        here = self.sample(until_t)
        return ApproachTrajectory(here.goal_rad, self.g0, here.expected_rad, self.e0, speed_rad_s=1e9,
                                  max_rad=np.inf, min_duration_s=max(until_t, 1e-3))
