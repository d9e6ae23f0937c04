"""Execution: a verified plan becomes joint trajectories for the paired servos.

Imports core, planner and drivers; never silvia.sim (the robot body sits behind the emulator).
"""

from .gate import PlanRejected, canonical_sha256, check_plan_for_execution, robot_fingerprint, servo_map_fingerprint
from .stiffness import JointStiffness, joint_stiffness, nominal_servo_stiffness, stiffness_from_calibration
from .trajectory import (
    Phase,
    RoundTrajectory,
    TrajectoryOptions,
    TrajectorySample,
    build_round_trajectories,
    min_jerk,
    settle_trajectory,
    spread_trajectory,
)
from .timing import SamplingTiming, measure_sampling
from .vjm import LegVjm, RoundVjm, VjmReport, body_stiffness, vjm_goals, vjm_offsets, vjm_report

__all__ = [
    "JointStiffness",
    "LegVjm",
    "Phase",
    "PlanRejected",
    "RoundTrajectory",
    "RoundVjm",
    "SamplingTiming",
    "TrajectoryOptions",
    "TrajectorySample",
    "VjmReport",
    "body_stiffness",
    "build_round_trajectories",
    "canonical_sha256",
    "check_plan_for_execution",
    "joint_stiffness",
    "measure_sampling",
    "min_jerk",
    "nominal_servo_stiffness",
    "robot_fingerprint",
    "servo_map_fingerprint",
    "settle_trajectory",
    "spread_trajectory",
    "stiffness_from_calibration",
    "vjm_goals",
    "vjm_offsets",
    "vjm_report",
]
