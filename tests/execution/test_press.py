"""The press (silvia.execution.press): a toe put down on its surface then presses on with
executor.yaml's ``swing.place_force_n``, commanded as a force distribution within the plan's friction
and torque limits; a plan for which none exists is refused before motion. (On the emulated robot:
tests/execution/test_steps_run.py, the stance toes' friction use after round 3's place.)"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from silvia.execution import PlanRejected, check_plan_for_execution
from silvia.execution.distribution import NoDistribution, Pose, friction_use, press_forces
from silvia.execution.path import TrajectoryOptions
from silvia.execution.phases import forces_of, round_end_forces, torques_of
from silvia.execution.press import contact_of
from silvia.kinematics import RobotKinematics
from silvia.plan import load_plan

STEPS_PLAN = Path(__file__).parent / "data" / "parallel_wall_steps_3122.plan.yaml"
OPT = TrajectoryOptions(idle_standoff_m=0.01, obstacle_clearance_m=0.02, place_force_n=3.0)


@pytest.fixture(scope="module")
def steps():
    return load_plan(STEPS_PLAN)


def test_the_press_distribution_keeps_every_toe_within_the_plans_limits(steps):
    """Round 3 of the steps 3-1-2-2 places LF and LR on the left wall, where LM stands at the plan's
    friction limit: each placed toe presses with 3 N, the body stays in equilibrium, no toe uses
    more of mu than 1/S_mu (LM unchanged at its limit), no joint more than tau_max/S_tau."""
    plan = steps
    prm = plan.parameters
    r = plan.rounds[3]
    f = round_end_forces(plan, 3, OPT)
    kin = RobotKinematics(plan.robot)
    legs = plan.robot.leg_names
    wall = plan.surface("left_wall")
    for leg in ("LF", "LR"):
        assert float(f[legs.index(leg)] @ wall.normal) == pytest.approx(3.0, abs=1e-6)
    np.testing.assert_allclose(f.sum(axis=0), [0.0, 0.0, plan.robot.weight], atol=1e-6)
    moment = sum(np.cross(r.legs[leg].p - r.com, f[i]) for i, leg in enumerate(legs))
    np.testing.assert_allclose(moment, 0.0, atol=1e-6)
    for i, leg in enumerate(legs):
        if not np.any(f[i]):
            continue
        assert friction_use(f[i], contact_of(plan, r, leg, 1e-4)) <= 1.0 / prm.s_mu + 1e-4, leg
        tau = (kin.jacobian_world(leg, r.rpy, r.legs[leg].q).T @ f[i])
        assert np.abs(tau).max() <= prm.tau_max / prm.s_tau + 1e-3, leg
    lm = legs.index("LM")
    assert friction_use(f[lm], wall) == pytest.approx(friction_use(forces_of(plan, r)[lm], wall), abs=1e-4)
    # without a press the round ends in the plan's own forces
    np.testing.assert_array_equal(round_end_forces(plan, 3, dataclasses.replace(OPT, place_force_n=0.0)),
                                  forces_of(plan, r))


def test_the_gate_refuses_a_press_no_distribution_can_hold(wall_plan, robot, servo_map):
    """A press the other toes cannot take within tau_max/S_tau (100 N on the tripod's wall toes) is
    refused before anything moves, naming the round, the toes, the binding joint and its use, the
    largest press that would fit and what to change."""
    with pytest.raises(PlanRejected) as e:
        check_plan_for_execution(wall_plan, robot, servo_map, place_force_n=100.0)
    text = str(e.value)
    assert "nothing was sent to the servos" in text
    reason = next(x for x in e.value.reasons if "phase 'press'" in x)
    assert reason.startswith("round 1 phase 'press': pressing ")
    placed = [leg for leg in robot.leg_names if wall_plan.rounds[1].legs[leg].state == "swing"]
    for leg in placed:
        assert f"{leg} on " in reason
    assert "with 100 N (executor.yaml swing.place_force_n)" in reason
    assert "would need 1." in reason and "of tau_max/S_tau" in reason
    fit = float(reason.split("at most ")[1].split(" N")[0])
    assert 3.0 < fit < 100.0
    assert "lower swing.place_force_n" in reason and "silvia plan" in reason
    check_plan_for_execution(wall_plan, robot, servo_map, place_force_n=0.99 * fit)   # what it says fits, fits


def test_a_press_that_friction_cannot_hold_names_the_friction_use_needed(steps):
    """Round 2 presses LM onto the left wall; the reaction can only go into friction on the ground
    and the bricks (nothing else pushes sideways). With their mu at 0.02 no distribution exists:
    the reason says how much of mu the stance toes would need, and that less press would fit."""
    plan = steps
    r = plan.rounds[2]
    legs = plan.robot.leg_names
    f = forces_of(plan, r)
    contacts = {leg: contact_of(plan, r, leg, 1e-4) for leg in legs if np.any(f[legs.index(leg)]) or leg == "LM"}
    slippery = {leg: (s if leg == "LM" else dataclasses.replace(s, mu=0.02)) for leg, s in contacts.items()}
    pose = Pose(r.com, r.rpy, {leg: r.legs[leg].p for leg in legs}, {leg: r.legs[leg].q for leg in legs})
    kin = RobotKinematics(plan.robot)
    with pytest.raises(NoDistribution) as e:
        press_forces(plan, kin, pose, slippery, f, torques_of(plan, r), ("LM",), 3.0)
    assert "the stance toes would need" in e.value.why and "of mu" in e.value.why and "at most" in e.value.why
    need = float(e.value.why.split("would need ")[1].split(" of mu")[0])
    assert 1.0 / plan.parameters.s_mu < need < 4.0 / plan.parameters.s_mu
    fit = float(e.value.why.split("at most ")[1].split(" N")[0])
    press_forces(plan, kin, pose, slippery, f, torques_of(plan, r), ("LM",), 0.99 * fit)  # what it says fits, fits
