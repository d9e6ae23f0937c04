"""The body behind the emulator with bar toes (silvia.sim, robot toe_contact model bar): standing on
LM and RM only, the bar-toe 4-2's two-support round, with the COM held 15 mm ahead of their line so
that the bars must carry about m·g·13 mm of moment. The bars hold it; the same stance on point toes,
or on bars too short to give that moment ((L/2)·f_n), tips. Lockstep, no bus traffic."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from silvia.bartoe import bar_axis_world
from silvia.kinematics import RobotKinematics
from silvia.robot import load_robot
from silvia.sim import Stance, emulated_robot
from tests.sim.conftest import set_goals, torque_on

MG = load_robot("silvia-bar-toes").weight


@pytest.fixture(scope="module")
def offset_plan():
    """The paper's 4-2 for the bar-toe robot with the COM 15 mm ahead of the LM-RM line, body held."""
    from planner.export import plan_from_candidate
    from planner.fixed import plan_sequence
    from silvia.scenario import scenario_from_dict
    from tests.test_bar_toes import CORNERS_FIRST, _bar_scenario

    sc = scenario_from_dict(_bar_scenario(com_dx=0.015, body_step_x=0.002), load_robot("silvia-bar-toes"))
    res = plan_sequence(sc, CORNERS_FIRST)
    assert res.status == "solved"
    return plan_from_candidate(sc, res, res.best)


@pytest.fixture(scope="module")
def on_two_bars(offset_plan):
    """Round 1 after its lift: the body on LM and RM, the corner toes 4 cm up; what is sent then
    (goals with the VJM offsets, J_w^T tau_c included) and the planned contact torques."""
    from drivers.servo_map import parse_servo_map
    from silvia.execution import build_round_trajectories, joint_stiffness

    robot = load_robot("silvia-bar-toes")
    servo_map = parse_servo_map(robot.data["servos"])
    rt = build_round_trajectories(offset_plan, joint_stiffness(servo_map), robot, servo_map)[0]
    lift = next(p for p in rt.phases if p.name == "lift")
    s = rt.sample(lift.t_end)
    r1 = offset_plan.rounds[1]
    q = {leg: s.expected_rad[3 * i:3 * i + 3] for i, leg in enumerate(robot.leg_names)}
    feet = {leg: (r1.legs[leg].p, r1.legs[leg].surface if r1.legs[leg].state == "stance" else None)
            for leg in robot.leg_names}
    stance = Stance(com=s.com, rpy=s.rpy, feet=feet, q=q)
    goals = dict(zip(servo_map.joint_names, s.goal_rad))
    return stance, goals, servo_map, s.expected_contact_torques


def _stand(robot, stance, goals, servo_map, plan, seconds=1.0):
    er = emulated_robot(robot, plan.surfaces, stance, realtime=False)
    torque_on(er.emulator)
    set_goals(er.emulator, servo_map, goals)       # before the first step: the body is let go onto these
    for _ in range(int(seconds / 0.1)):
        er.advance(0.1)
        if er.body.fall is not None:
            break
    return er.body


def test_two_bars_hold_the_moment_the_plan_gives_them(offset_plan, on_two_bars):
    stance, goals, servo_map, planned_tau = on_two_bars
    assert set(planned_tau) == {"LM", "RM"}
    need = sum(abs(t[1]) for t in planned_tau.values())
    assert need > MG * 0.012                   # the bars carry real moment here, not noise
    body = _stand(load_robot("silvia-bar-toes"), stance, goals, servo_map, offset_plan)
    body.assert_standing()
    st = body.state()
    assert st.stance_legs == ("LM", "RM")
    np.testing.assert_allclose(st.total_force, [0.0, 0.0, MG], atol=0.05)
    robot = load_robot("silvia-bar-toes")
    kin = RobotKinematics(robot)
    for leg in ("LM", "RM"):
        bar = robot.toe_contact.bar
        tau = st.contact_torques[leg]
        assert abs(tau[1]) <= 0.5 * bar.length * st.forces[leg][2] + 1e-9      # within (L/2)·f_n
        axis = bar_axis_world(kin, bar, leg, st.rpy, [st.q[j] for j in robot.leg(leg).joint_names])
        axis[2] = 0.0                                                           # on the ground's plane
        assert abs(tau @ axis) < 1e-6 * np.linalg.norm(axis)                    # it rolls about its own axis
        # the VJM offsets (J_w^T tau_c in the goals) make the passive bar give the planned torque
        assert np.linalg.norm(tau - planned_tau[leg]) < 0.15 * np.linalg.norm(planned_tau[leg])
    assert np.linalg.norm(st.com - stance.com) < 0.003


def test_the_same_stance_on_point_toes_tips(offset_plan, on_two_bars):
    stance, goals, servo_map, _ = on_two_bars
    body = _stand(load_robot("silvia"), stance, goals, servo_map, offset_plan)
    assert body.fall is not None and body.fall.reason == "tipping", body.fall


def test_bars_too_short_for_the_moment_tip(offset_plan, on_two_bars):
    """L = 0.02 m: (L/2)·f_n = 0.49 N·m per bar, less than the ~0.65 N·m each must give."""
    stance, goals, servo_map, planned_tau = on_two_bars
    robot = load_robot("silvia-bar-toes")
    short = dataclasses.replace(robot, toe_contact=dataclasses.replace(
        robot.toe_contact, bar=dataclasses.replace(robot.toe_contact.bar, length=0.02)))
    assert max(abs(t[1]) for t in planned_tau.values()) > 0.5 * 0.02 * MG / 2
    body = _stand(short, stance, goals, servo_map, offset_plan)
    assert body.fall is not None and body.fall.reason == "tipping", body.fall
