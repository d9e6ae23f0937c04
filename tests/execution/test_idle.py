"""Idle toes (silvia.execution.idle): a toe the plan leaves unloaded at its surface through a round
waits ``swing.idle_standoff_m`` off it, and touches down before a round (or the spread) loads it.

On the stored steps 3-1-2-2 plan: RM lands on the right wall in round 1 with zero force, stays
unloaded through round 2 (the body moves 22 mm towards that wall), and is loaded in round 3."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from silvia.execution import build_round_trajectories, spread_trajectory
from silvia.execution.idle import hover_point, hovering_legs
from silvia.execution.path import TrajectoryOptions
from silvia.kinematics import RobotKinematics
from silvia.plan import load_plan

STEPS_PLAN = Path(__file__).parent / "data" / "parallel_wall_steps_3122.plan.yaml"
STANDOFF = 0.01
PRESS = 3.0                 # N, executor.yaml swing.place_force_n
OPT = TrajectoryOptions(idle_standoff_m=STANDOFF, obstacle_clearance_m=0.02, place_force_n=PRESS)
RIGHT_WALL_NORMAL = np.array([0.0, 1.0, 0.0])


@pytest.fixture(scope="module")
def plan():
    return load_plan(STEPS_PLAN)


@pytest.fixture(scope="module")
def trajs(plan, stiffness, robot, servo_map):
    return build_round_trajectories(plan, stiffness, robot, servo_map, OPT)


def _toe(robot, traj, leg, t):
    s = traj.sample(t)
    sl = slice(3 * robot.leg_names.index(leg), 3 * robot.leg_names.index(leg) + 3)
    return RobotKinematics(robot).fk_world(leg, s.com, s.rpy, s.expected_rad[sl])


def test_only_a_toe_unloaded_at_its_surface_through_a_round_hovers(plan):
    assert [hovering_legs(plan, j, OPT) for j in range(len(plan.rounds) + 1)] == [(), (), ("RM",), (), (), ()]
    assert hovering_legs(plan, 2, TrajectoryOptions(idle_standoff_m=0.0)) == ()      # 0: off
    np.testing.assert_allclose(hover_point(plan, 2, "RM", OPT), plan.rounds[2].legs["RM"].p + STANDOFF * RIGHT_WALL_NORMAL)


def test_the_idle_toe_clears_before_the_transfer_and_touches_down_before_its_load(plan, trajs, robot):
    names = [[p.name for p in t.phases] for t in trajs]
    swing = ["transfer", "lift", "carry", "place", "press"]
    assert names == [swing, ["clear"] + swing, ["touch", "touch press"] + swing, swing]
    r2, r3 = trajs[1], trajs[2]
    p_rm = plan.rounds[1].legs["RM"].p
    # round 2: from the wall (where round 1's place left it, unpressed: it is idle next) out to 10 mm off it,
    # before the body moves; then it stays at that point in the world while the body moves 22 mm towards the wall
    clear, transfer = r2.phases[0], r2.phases[1]
    assert np.dot(_toe(robot, r2, "RM", 0.0) - p_rm, RIGHT_WALL_NORMAL) == pytest.approx(0.0, abs=2e-5)
    assert np.linalg.norm(trajs[0].sample(trajs[0].duration_s).expected_forces["RM"]) == 0.0
    np.testing.assert_allclose(r2.sample(clear.t_end).com, plan.rounds[1].com, atol=1e-9)
    for t in np.linspace(transfer.t_start, r2.duration_s, 12):
        np.testing.assert_allclose(_toe(robot, r2, "RM", t), p_rm + STANDOFF * RIGHT_WALL_NORMAL, atol=2e-4)
        assert np.linalg.norm(r2.sample(t).expected_forces["RM"]) == 0.0
    # round 3: back onto the wall, then pressed on like a placed toe, before its load ramps up in the transfer
    touch, press, transfer = r3.phases[:3]
    np.testing.assert_allclose(_toe(robot, r3, "RM", touch.t_end), p_rm, atol=2e-4)
    assert np.linalg.norm(r3.sample(touch.t_end).expected_forces["RM"]) == 0.0
    np.testing.assert_allclose(_toe(robot, r3, "RM", press.t_end), p_rm, atol=2e-4)
    assert np.dot(r3.sample(press.t_end).expected_forces["RM"], RIGHT_WALL_NORMAL) == pytest.approx(PRESS, abs=1e-6)
    np.testing.assert_allclose(_toe(robot, r3, "RM", transfer.t_end), p_rm, atol=2e-4)
    np.testing.assert_allclose(r3.sample(transfer.t_end).expected_forces["RM"], plan.rounds[3].legs["RM"].f, atol=1e-9)


def test_without_a_standoff_the_idle_toe_stays_on_its_surface(plan, stiffness, robot, servo_map):
    r2 = build_round_trajectories(plan, stiffness, robot, servo_map, TrajectoryOptions(obstacle_clearance_m=0.02))[1]
    assert [p.name for p in r2.phases] == ["transfer", "lift", "carry", "place"]
    assert np.linalg.norm(_toe(robot, r2, "RM", r2.duration_s) - plan.rounds[2].legs["RM"].p) < 2e-4


def test_the_spread_touches_an_idle_toe_down_before_loading_it(plan, trajs, stiffness, robot, servo_map):
    """A plan that ends while a toe hovers (the steps plan cut after round 2): the spread first brings
    RM onto the wall, presses it on, then gives it load."""
    cut = dataclasses.replace(plan, rounds=plan.rounds[:3])
    end = trajs[1].sample(trajs[1].duration_s).expected_rad
    sp = spread_trajectory(cut, stiffness, robot, servo_map, OPT, start_rad=end)
    assert [p.name for p in sp.phases] == ["touch", "touch press", "spread"]
    p_rm = plan.rounds[2].legs["RM"].p
    np.testing.assert_allclose(_toe(robot, sp, "RM", 0.0), p_rm + STANDOFF * RIGHT_WALL_NORMAL, atol=2e-4)
    np.testing.assert_allclose(_toe(robot, sp, "RM", sp.duration_s), p_rm, atol=2e-4)
    assert np.linalg.norm(sp.sample(sp.phases[0].t_end).expected_forces["RM"]) == 0.0
    assert np.dot(sp.sample(sp.phases[1].t_end).expected_forces["RM"], RIGHT_WALL_NORMAL) == pytest.approx(PRESS, abs=1e-6)
    assert np.dot(sp.sample(sp.duration_s).expected_forces["RM"], RIGHT_WALL_NORMAL) > 1.0


def test_executor_yaml_standoff_reaches_the_build(plan, tmp_path):
    import yaml

    from silvia.commands.run_cmd import prepare
    from silvia.errors import ConfigError
    from silvia.execution.config import bundled_executor_config_path, executor_config_from_dict

    data = yaml.safe_load(bundled_executor_config_path().read_text())
    assert executor_config_from_dict(data).swing.idle_standoff_m == pytest.approx(0.01)
    off = tmp_path / "executor.yaml"
    off.write_text(yaml.safe_dump(dict(data, swing=dict(data["swing"], idle_standoff_m=0.0, place_force_n=0.0))))
    assert [p.name for p in prepare(plan, config_path=off).trajectories[1].phases] == [
        "transfer", "lift", "carry", "place"]                             # swing.place_force_n 0: no press either
    assert [p.name for p in prepare(plan).trajectories[1].phases] == ["clear", "transfer", "lift", "carry", "place", "press"]
    for bad in (-0.001, 0.2):
        with pytest.raises(ConfigError, match=r"x.yaml: swing\.idle_standoff_m"):
            executor_config_from_dict(dict(data, swing=dict(data["swing"], idle_standoff_m=bad)), source="x.yaml")


def test_an_idle_toe_carried_next_lifts_from_where_it_waits(plan, stiffness, robot, servo_map):
    """The steps plan cut after round 3, with RM carried 5 cm along its wall in round 3 instead of
    being loaded (its 0.2 N there is within the equilibrium tolerance): no touch phase, RM's lift
    starts at its hover point and goes straight out along the wall's normal."""
    r3 = plan.rounds[3]
    moved = dataclasses.replace(r3.legs["RM"], p=r3.legs["RM"].p + np.array([0.05, 0.0, 0.0]), f=np.zeros(3),
                                state="swing", surface=None)
    cut = dataclasses.replace(plan, rounds=plan.rounds[:3] + [dataclasses.replace(r3, legs={**r3.legs, "RM": moved})])
    assert hovering_legs(cut, 3, OPT) == ()
    t3 = build_round_trajectories(cut, stiffness, robot, servo_map, OPT)[2]
    assert [p.name for p in t3.phases] == ["transfer", "lift", "carry", "place", "press"]
    hover = plan.rounds[2].legs["RM"].p + STANDOFF * RIGHT_WALL_NORMAL
    lift = t3.phases[1]
    np.testing.assert_allclose(_toe(robot, t3, "RM", lift.t_start), hover, atol=2e-4)
    top = _toe(robot, t3, "RM", lift.t_end)
    np.testing.assert_allclose(top, plan.rounds[2].legs["RM"].p + robot.motion.swing_clearance_m * RIGHT_WALL_NORMAL,
                               atol=2e-4)
    np.testing.assert_allclose(_toe(robot, t3, "RM", t3.duration_s), moved.p, atol=2e-4)


def test_an_idle_toe_whose_hover_point_is_near_an_obstacle_stays_on_its_surface(plan):
    from silvia.obstacles import obstacles_from
    from silvia.yamlio import Validator

    p = plan.rounds[2].legs["RM"].p
    near = obstacles_from(Validator([{"name": "ledge", "box": {"min": [p[0] - 0.05, p[1] + 0.02, p[2] - 0.05],
                                                               "max": [p[0] + 0.05, p[1] + 0.06, p[2] + 0.05]}}]))[0]
    with_ledge = dataclasses.replace(plan, obstacles=tuple(plan.obstacles) + (near,))
    assert hovering_legs(with_ledge, 2, OPT) == ()          # 10 mm out would be 10 mm from the ledge (< 20 mm)
    assert hovering_legs(with_ledge, 2, dataclasses.replace(OPT, obstacle_clearance_m=0.005)) == ("RM",)


def test_the_gate_checks_the_idle_toes_hover_postures(plan, robot, servo_map):
    """The gate's check of the postures between the rounds samples the same phases the trajectory is
    built from (silvia.execution.phases): RM's clear (round 2), its wait at the hover point through
    round 2's transfer (round 2's pose there too: no round has it) and its touch (round 3)."""
    from silvia.execution import PlanRejected, check_plan_for_execution
    from silvia.execution.transfer import transfer_reasons, unverified_segments

    segs = {(g.round, g.phase, g.leg): g for g in unverified_segments(plan, OPT)}
    hover = hover_point(plan, 2, "RM", OPT)
    clear, wait, touch = segs[(2, "clear", "RM")], segs[(2, "transfer", "RM")], segs[(3, "touch", "RM")]
    np.testing.assert_allclose(clear.toe[-1], hover, atol=1e-12)
    np.testing.assert_allclose(wait.toe, np.broadcast_to(hover, wait.toe.shape), atol=1e-12)
    assert wait.new[1:].all()                              # s = 1 (round 2's pose, toe off the wall) is checked
    np.testing.assert_allclose(touch.toe[0], hover, atol=1e-12)
    no_standoff = {g.phase for g in unverified_segments(plan, TrajectoryOptions(obstacle_clearance_m=0.02))}
    assert no_standoff == {"transfer", "lift", "carry", "place", "spread"}
    assert transfer_reasons(plan, robot, OPT) == []
    # a standoff the leg cannot reach is refused before motion, naming the phase and the setting
    far = dataclasses.replace(OPT, idle_standoff_m=0.3)
    reasons = transfer_reasons(plan, robot, far)
    assert any(r.startswith("round 2 RM, phase 'clear' at s = ") and "out of reach" in r
               and "swing.idle_standoff_m" in r for r in reasons), reasons
    with pytest.raises(PlanRejected, match=r"round 2 RM, phase 'clear'"):
        check_plan_for_execution(plan, robot, servo_map, obstacle_clearance_m=0.02, idle_standoff_m=0.3)


def _agree(plan, trajs, robot, segs) -> tuple[int, float]:
    """For every phase of ``trajs`` (round trajectories, and the spread as round M + 1), sampled at its
    IK waypoints: toe targets, body pose and loads of the geometry it was built from are the gate's
    segments' (1e-9); returns (samples checked, the worst distance of a toe from its target)."""
    from silvia.execution.path import min_jerk
    from silvia.execution.phases import round_phase_geometry, spread_phase_geometry

    kin = RobotKinematics(robot)
    m = len(plan.rounds) - 1
    checked, worst = 0, 0.0
    for traj in trajs:
        j = traj.round if len(traj.phases) < 1 or traj.phases[-1].name != "spread" else m + 1
        assert {ph for (r, ph, _) in segs if r == j} == {p.name for p in traj.phases}
        geometry = (round_phase_geometry(plan, j, OPT, swing_clearance_m=robot.motion.swing_clearance_m) if j <= m
                    else spread_phase_geometry(plan, OPT))
        built = {ph.name: ph for ph in geometry}
        assert list(built) == [p.name for p in traj.phases]
        for p in traj.phases:
            n_wp = OPT.waypoints_transfer if p.name == "transfer" else (
                2 * OPT.waypoints_swing - 1 if p.name == "carry" else OPT.waypoints_swing)
            legs = [leg for (r, ph, leg) in segs if r == j and ph == p.name]
            for u in np.linspace(0.0, 1.0, n_wp)[1::3]:
                smp = traj.sample(p.t_start + u * (p.t_end - p.t_start))
                s = float(min_jerk(u))
                for leg in legs:
                    g = segs[(j, p.name, leg)]
                    lin = lambda x: x[0] + s * (x[-1] - x[0])    # noqa: E731  (every segment is linear in s)
                    np.testing.assert_allclose(built[p.name].toes_of_s(s)[leg], lin(g.toe), atol=1e-9)
                    np.testing.assert_allclose(smp.com, lin(g.com), atol=1e-9)
                    np.testing.assert_allclose(smp.rpy, lin(g.rpy), atol=1e-9)
                    np.testing.assert_allclose(smp.expected_forces[leg], lin(g.force), atol=1e-9)
                    sl = slice(3 * robot.leg_names.index(leg), 3 * robot.leg_names.index(leg) + 3)
                    toe = kin.fk_world(leg, smp.com, smp.rpy, smp.expected_rad[sl])
                    worst = max(worst, float(np.linalg.norm(toe - lin(g.toe))))
                    checked += 1
    return checked, worst


def test_the_checked_segments_are_the_built_trajectory(plan, trajs, robot, stiffness, servo_map):
    """Every phase of every round trajectory and of the spread after the last round, sampled at its IK
    waypoints: the toe targets its inverse kinematics was given (silvia.execution.phases) are the
    gate's segments' (1e-9 m), the body pose and loads are the segments' (1e-9), and the commanded
    posture puts each toe on them to the IK tolerance (1e-7 m); and the gate samples a segment for
    every phase the trajectory has: the presses, and the idle toe's touch before the spread (the
    plan cut after round 2, RM hovering) included."""
    from silvia.execution.transfer import unverified_segments

    segs = {(g.round, g.phase, g.leg): g for g in unverified_segments(plan, OPT)}
    end = trajs[-1].sample(trajs[-1].duration_s).expected_rad
    spread = spread_trajectory(plan, stiffness, robot, servo_map, OPT, start_rad=end)
    checked, worst = _agree(plan, trajs + [spread], robot, segs)
    cut = dataclasses.replace(plan, rounds=plan.rounds[:3])
    end = trajs[1].sample(trajs[1].duration_s).expected_rad
    spread = spread_trajectory(cut, stiffness, robot, servo_map, OPT, start_rad=end)
    assert [p.name for p in spread.phases] == ["touch", "touch press", "spread"]
    cut_segs = {(g.round, g.phase, g.leg): g for g in unverified_segments(cut, OPT) if g.round == 3}
    n, w = _agree(cut, [spread], robot, cut_segs)
    assert checked > 100 and n > 10
    assert max(worst, w) < 2e-7
