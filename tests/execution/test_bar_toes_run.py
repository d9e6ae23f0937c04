"""Bar-toe plans executed end to end on the emulated servos with the simulated body (lockstep): the
paper's 4-2 on the bar-toe robot (round 1 stands on LM and RM only), as `silvia plan
parallel-wall-bar-toes` writes it and with the COM 15 mm ahead of the LM-RM line, where the bars
must give about m·g·13 mm of moment passively (the VJM goals carry J_w^T tau_c). A run that ends in
a fall fails. That point toes tip in the same stance is tests/sim/test_bar_toes_body.py."""

from __future__ import annotations

import numpy as np
import pytest

from tests.execution.conftest import (assert_completed_without_a_fall, assert_planned_loads_reached,
                                      assert_toes_where_the_last_round_put_them, plan_scenario, run_stack)


def _check_run(plan, run, *, force_tol=0.06):
    assert_completed_without_a_fall(run, 2)
    assert_toes_where_the_last_round_put_them(plan, run.states["after hold"])
    assert_planned_loads_reached(run, force_tol)           # the loaded legs carry the planned load


@pytest.fixture(scope="module")
def nominal_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("bar42")
    plan = plan_scenario(d, "parallel-wall-bar-toes", "--sequence", "LF LR RF RR / LM RM")
    two = {"LM", "RM"}
    on_two = []

    def on_tick(session, k, t):
        st = session.body_state()
        if set(st.stance_legs) == two:
            on_two.append(st)

    run = run_stack(plan, tmp_path=d, robot="silvia-bar-toes", hold_after_s=0.4, on_tick=on_tick)
    return plan, run, on_two


def test_the_bar_toe_4_2_executes_standing_on_two_bars(nominal_run):
    plan, run, on_two = nominal_run
    _check_run(plan, run)
    assert len(on_two) > 50                   # round 1's lift, carry and place: the body on LM and RM alone
    mg = plan.robot.weight
    for st in on_two:
        assert st.fall is None and abs(st.total_force[2] - mg) < 0.5
        assert np.linalg.norm(st.com - plan.rounds[1].com) < 0.005


def test_the_round_on_two_toes_is_held_only_by_the_bars(nominal_run):
    """The trajectory's held-body check: on LM and RM's bars the body is held (the run above); the
    same plan on point toes leaves the tip about their line unsprung and is refused before motion."""
    import dataclasses

    from drivers.servo_map import load_servo_map
    from silvia.execution import PlanRejected, build_round_trajectories, joint_stiffness
    from silvia.robot import load_robot

    plan, _, _ = nominal_run
    point = load_robot("silvia")
    servo_map = load_servo_map("silvia")
    with pytest.raises(PlanRejected) as e:
        build_round_trajectories(dataclasses.replace(plan, robot=point), joint_stiffness(servo_map), point, servo_map)
    assert any("round 1" in r and "held by LM RM only" in r for r in e.value.reasons)


@pytest.fixture(scope="module")
def offset_run(tmp_path_factory):
    from planner.export import plan_from_candidate
    from planner.fixed import plan_sequence
    from silvia.robot import load_robot
    from silvia.scenario import scenario_from_dict
    from tests.test_bar_toes import CORNERS_FIRST, _bar_scenario

    sc = scenario_from_dict(_bar_scenario(com_dx=0.015, body_step_x=0.002), load_robot("silvia-bar-toes"))
    res = plan_sequence(sc, CORNERS_FIRST)
    assert res.status == "solved"
    plan = plan_from_candidate(sc, res, res.best)
    torques = []

    def on_tick(session, k, t):
        st = session.body_state()
        if set(st.stance_legs) == {"LM", "RM"}:
            torques.append(sum(abs(st.contact_torques[leg][1]) for leg in ("LM", "RM")))

    run = run_stack(plan, tmp_path=tmp_path_factory.mktemp("bar42off"), robot="silvia-bar-toes", hold_after_s=0.4,
                    on_tick=on_tick)
    return plan, run, torques


def test_a_4_2_that_needs_the_bars_moment_executes(offset_run):
    plan, run, torques = offset_run
    _check_run(plan, run)
    planned = sum(abs(plan.rounds[1].legs[leg].tau[1]) for leg in ("LM", "RM"))
    assert planned > plan.robot.weight * 0.012
    assert torques and np.median(torques) == pytest.approx(planned, rel=0.15)
