"""Bar-toe plans executed end to end on the emulated servos with the simulated body (lockstep): the
paper's 4-2 on the bar-toe robot (round 1 stands on LM and RM only), as `silvia plan
parallel-wall-bar-toes` writes it and with the COM 15 mm ahead of the LM-RM line, where the bars
must give about m·g·13 mm of moment passively (the VJM goals carry J_w^T tau_c). A run that ends in
a fall fails. That point toes tip in the same stance is tests/sim/test_bar_toes_body.py."""

from __future__ import annotations

import numpy as np
import pytest

from silvia.cli import main
from silvia.plan import load_plan
from tests.execution.conftest import run_stack


def _check_run(plan, run, *, force_tol=0.06):
    for label, st in run.states.items():
        assert st.fall is None, f"the robot fell during {label}: {st.fall}"
    assert run.result.completed and [r.index for r in run.result.rounds] == [1, 2]
    end = run.states["after hold"]
    for leg, lr in plan.rounds[-1].legs.items():          # every toe where the last round put it
        assert np.linalg.norm(np.asarray(end.toes[leg]) - lr.p) < 0.005, leg
    for rep in run.result.rounds:                          # the loaded legs carry the planned load
        for leg, fp in rep.planned_forces.items():
            fp = np.asarray(fp)
            if np.linalg.norm(fp) > 1.0:
                assert np.linalg.norm(np.asarray(rep.reached_forces[leg]) - fp) < force_tol * np.linalg.norm(fp), leg


@pytest.fixture(scope="module")
def nominal_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("bar42")
    path = d / "bar42.yaml"
    assert main(["plan", "parallel-wall-bar-toes", "--sequence", "LF LR RF RR / LM RM", "-o", str(path), "--quiet"]) == 0
    plan = load_plan(path)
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
