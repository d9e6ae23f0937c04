"""The postures the trajectory commands between the rounds, which no plan round contains (a leg
about to swing still on its old toe at the new body pose; every leg at the transfer's intermediate
poses; the lift and carry), are checked in the gate before motion (silvia/execution/transfer.py).

The rejected plan is the parallel wall's 3-3 with ONE joint limit of the robot (in the plan's
description and in the robot in use alike) moved between what the rounds need and what the
transfer needs: `silvia verify` passes it (every round is within the limits), the gate refuses it
naming round, leg, phase and the joint, and `silvia run` sends nothing."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from drivers.servo_map import load_servo_map
from silvia.cli import main
from silvia.execution import PlanRejected, check_plan_for_execution
from silvia.execution.path import TrajectoryOptions
from silvia.execution.transfer import _check, transfer_margins, transfer_reasons, unverified_segments
from silvia.kinematics import RobotKinematics
from silvia.plan import load_plan
from silvia.verify import verify_plan
from tests.execution.test_run_cli import _nothing_sent, recording  # noqa: F401  (fixture)

DATA = Path(__file__).resolve().parent / "data"


def _tightest_limit(plan):
    """(round, leg, joint index, side, new limit): the joint of a leg about to swing whose transfer
    angles (on its old toe, towards the new body pose) go farthest beyond every angle the rounds give
    that joint, and a limit halfway between."""
    kin = RobotKinematics(plan.robot)
    best = None
    for seg in unverified_segments(plan):
        if seg.phase != "transfer" or not seg.new[-1]:          # s = 1 is new: the leg swings next
            continue
        q = _check(seg, plan.robot, kin, ()).q[seg.new]
        rounds = np.array([r.legs[seg.leg].q for r in plan.rounds])
        for k in range(q.shape[1]):
            for side, excess, lim in (("lower", rounds[:, k].min() - q[:, k].min(), rounds[:, k].min()),
                                      ("upper", q[:, k].max() - rounds[:, k].max(), rounds[:, k].max())):
                if best is None or excess > best[0]:
                    best = (excess, seg.round, seg.leg, k, side, lim + (excess / 2 if side == "upper" else -excess / 2))
    assert best is not None and best[0] > math.radians(1.0)   # the transfer needs > 1 deg more than any round
    return best[1:]


@pytest.fixture
def narrowed(wall_plan_file, tmp_path):
    """The 3-3 plan file and a robot file with that one limit moved (both descriptions the same)."""
    plan = load_plan(wall_plan_file)
    j, leg, k, side, limit = _tightest_limit(plan)
    d = yaml.safe_load(Path(wall_plan_file).read_text())
    desc = d["robot"]["description"]
    joint = desc["legs"][leg]["joints"][k]
    joint["limits"][0 if side == "lower" else 1] = float(limit)
    plan_file, robot_file = tmp_path / "narrow.plan.yaml", tmp_path / "narrow-robot.yaml"
    plan_file.write_text(yaml.safe_dump(d, sort_keys=False))
    robot_file.write_text(yaml.safe_dump(desc, sort_keys=False))
    return plan_file, robot_file, j, leg, joint["name"]


def test_a_transfer_past_a_joint_limit_is_rejected_before_motion(narrowed):
    from silvia.robot import load_robot

    plan_file, robot_file, j, leg, joint = narrowed
    plan, robot = load_plan(plan_file), load_robot(robot_file)
    assert verify_plan(plan) == []                       # the rounds themselves are within the limits
    with pytest.raises(PlanRejected) as e:
        check_plan_for_execution(plan, robot, load_servo_map(robot.source))
    reasons = e.value.reasons
    assert reasons and all("phase '" in r for r in reasons), reasons   # only the between-rounds check refuses
    mine = [r for r in reasons if r.startswith(f"round {j} {leg}, phase 'transfer'")]
    assert mine, reasons
    assert f"{joint} at its limit" in mine[0] and "out of reach within the robot description's joint limits" in mine[0]
    assert "a posture no plan round contains" in mine[0] and "smaller body step" in mine[0]


def test_silvia_run_sends_nothing_for_that_plan(narrowed, recording, capsys):  # noqa: F811
    plan_file, robot_file, j, leg, joint = narrowed
    rc = main(["run", str(plan_file), "--emulate", "--lockstep", "--yes", "--robot", str(robot_file)])
    err = capsys.readouterr().err
    assert rc == 2 and f"round {j} {leg}, phase 'transfer'" in err and "nothing was sent" in err
    _nothing_sent(recording)


@pytest.mark.parametrize("which", ["parallel-wall 3-3", "parallel-wall-steps 3-1-2-2"])
def test_the_bundled_plans_pass_with_margin(which, wall_plan_file, tmp_path):
    """The recommended plans pass the check, with room (docs/execution.md, "Postures between the rounds")."""
    src = wall_plan_file if which.startswith("parallel-wall ") else DATA / "parallel_wall_steps_3122.plan.yaml"
    path = tmp_path / "p.plan.yaml"
    shutil.copy(src, path)
    plan = load_plan(path)
    opt = TrajectoryOptions(obstacle_clearance_m=0.02)
    assert transfer_reasons(plan, plan.robot, opt) == []
    m = transfer_margins(plan, plan.robot, opt)
    assert m.ik_failures == 0
    assert m.joint_limit_rad > math.radians(20.0) and m.reach_slack_m > 0.01 and m.torque_use <= 1.0 + 1e-3
