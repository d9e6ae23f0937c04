"""Execution: a verified plan becomes joint trajectories for the paired servos.

Imports core, planner and drivers; never silvia.sim (the robot body sits behind the emulator).
"""

from .gate import PlanRejected, canonical_sha256, check_plan_for_execution, robot_fingerprint, servo_map_fingerprint
from .stiffness import JointStiffness, joint_stiffness, nominal_servo_stiffness
from .trajectory import (
    Phase,
    RoundTrajectory,
    TrajectoryOptions,
    TrajectorySample,
    build_round_trajectories,
    min_jerk,
    settle_trajectory,
)
from .vjm import LegVjm, RoundVjm, VjmReport, body_stiffness, vjm_goals, vjm_offsets, vjm_report

__all__ = [
    "JointStiffness",
    "LegVjm",
    "Phase",
    "PlanRejected",
    "RoundTrajectory",
    "RoundVjm",
    "TrajectoryOptions",
    "TrajectorySample",
    "VjmReport",
    "body_stiffness",
    "build_round_trajectories",
    "canonical_sha256",
    "check_plan_for_execution",
    "joint_stiffness",
    "min_jerk",
    "nominal_servo_stiffness",
    "robot_fingerprint",
    "servo_map_fingerprint",
    "settle_trajectory",
    "vjm_goals",
    "vjm_offsets",
    "vjm_report",
]
