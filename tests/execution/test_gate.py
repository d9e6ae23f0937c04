"""The pre-motion gate: every reason a plan must not run, listed, as bad input (exit 2)."""

from __future__ import annotations

import copy
import dataclasses

import numpy as np
import pytest

from drivers.servo_map import parse_servo_map
from silvia.errors import ConfigError
from silvia.execution import PlanRejected, check_plan_for_execution, robot_fingerprint
from silvia.plan import load_plan, write_plan
from silvia.robot import robot_from_dict


def _reasons(plan, robot, servo_map) -> list[str]:
    with pytest.raises(PlanRejected) as ei:
        check_plan_for_execution(plan, robot, servo_map)
    assert isinstance(ei.value, ConfigError) and ei.value.exit_code == 2
    assert str(len(ei.value.reasons)) in str(ei.value)
    return ei.value.reasons


def test_fresh_plan_passes_and_survives_a_write_read(wall_plan, robot, servo_map, tmp_path):
    check_plan_for_execution(wall_plan, robot, servo_map)
    again = load_plan(write_plan(wall_plan, tmp_path / "again.yaml"))
    check_plan_for_execution(again, robot, servo_map)
    assert robot_fingerprint(again.robot) == robot_fingerprint(robot)


def test_plan_that_verify_rejects(wall_plan, robot, servo_map):
    lr = wall_plan.rounds[2].legs["LF"]
    wall_plan.rounds[2].legs["LF"] = dataclasses.replace(lr, f=lr.f * 1.5)
    reasons = _reasons(wall_plan, robot, servo_map)
    assert any(r.startswith("silvia verify: round 2") and "equilibrium" in r for r in reasons)


def test_plan_for_another_robot_description(wall_plan, robot, servo_map):
    data = copy.deepcopy(robot.data)
    data["legs"]["LF"]["joints"][2]["xyz"] = [0.23, 0.0, 0.0]  # a longer femur
    other = robot_from_dict(data, source="other.yaml")
    reasons = _reasons(wall_plan, other, servo_map)
    assert any("another robot description" in r for r in reasons)
    assert not any("servo map" in r for r in reasons)


def test_plan_for_another_servo_map(wall_plan, robot, servo_map):
    servos = copy.deepcopy(robot.data["servos"])
    servos["joints"]["LF_knee"]["direction"] = [-1, 1]  # the mirrored servo of the pair swapped
    other = parse_servo_map(servos, source="other.yaml", expected_joints=servo_map.joint_names)
    reasons = _reasons(wall_plan, robot, other)
    assert reasons == [r for r in reasons if "another servo map" in r] and len(reasons) == 1


def test_calibrated_zero_offsets_do_not_make_the_servo_map_foreign(wall_plan, robot, servo_map):
    calibrated = servo_map.with_zero_offsets({"LF_knee": (0.01, -0.02)})
    check_plan_for_execution(wall_plan, robot, calibrated)


def test_joint_angle_outside_the_limits(wall_plan, robot, servo_map):
    lr = wall_plan.rounds[1].legs["LM"]
    q = lr.q.copy()
    q[2] = 0.7  # knee upper limit is 0.5236 rad (30 deg)
    wall_plan.rounds[1].legs["LM"] = dataclasses.replace(lr, q=q)
    reasons = _reasons(wall_plan, robot, servo_map)
    assert any("round 1 LM: LM_knee = 40.11 deg is outside the robot's limits" in r for r in reasons)


def test_nan_is_refused_with_every_other_reason(wall_plan, robot, servo_map):
    lr = wall_plan.rounds[1].legs["RF"]
    wall_plan.rounds[1].legs["RF"] = dataclasses.replace(lr, f=np.array([0.0, np.nan, 25.0]))
    wall_plan.rounds[2] = dataclasses.replace(wall_plan.rounds[2], com=np.array([0.0, np.inf, 0.2]))
    reasons = _reasons(wall_plan, robot, servo_map)
    assert any(r.startswith("round 1 RF: f is not finite") for r in reasons)
    assert any(r.startswith("round 2: com is not finite") for r in reasons)


def test_servo_map_joint_order_must_match(wall_plan, robot, servo_map):
    shuffled = dataclasses.replace(servo_map, joints=servo_map.joints[::-1])
    reasons = _reasons(wall_plan, robot, shuffled)
    assert any("not the robot's joints in leg order" in r for r in reasons)


def test_a_freshly_solved_plan_goes_through_the_same_gate(robot, servo_map):
    """In memory, straight from the planner: the same checks, the same refusals."""
    from planner.export import plan_from_candidate
    from planner.fixed import parse_sequence, plan_sequence
    from silvia.scenario import load_scenario

    scenario = load_scenario("parallel-wall")
    lifted = parse_sequence("LF LR RM / LM RF RR", robot.leg_names)
    result = plan_sequence(scenario.with_settings(rounds=len(lifted)), lifted)
    assert result.status == "solved"
    plan = plan_from_candidate(scenario, result, result.best)
    assert plan.source is None
    check_plan_for_execution(plan, robot, servo_map)
    lr = plan.rounds[1].legs["LM"]
    plan.rounds[1].legs["LM"] = dataclasses.replace(lr, q=np.full(3, np.nan))
    reasons = _reasons(plan, robot, servo_map)
    assert any(r.startswith("round 1 LM: q is not finite") for r in reasons)


def test_a_plan_allowing_more_torque_than_the_robot_is_refused(wall_plan, robot, servo_map):
    wall_plan.parameters = dataclasses.replace(wall_plan.parameters, tau_max=40.0)
    reasons = _reasons(wall_plan, robot, servo_map)
    assert any("allows 40 N·m per joint" in r and "27 N·m" in r for r in reasons)
