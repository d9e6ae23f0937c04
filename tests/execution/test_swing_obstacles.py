"""Swing paths against the plan's obstacle volumes (silvia.execution.swing, checks.py).

The planner plans rounds, not swing paths: nothing in a plan keeps the executor's straight carry
out of an obstacle. The build raises the lift until the carry clears every obstacle by
executor.yaml's swing.obstacle_clearance_m, refuses (round, leg, obstacle, depth) when no lift
does, and checks every sampled toe and leg link against the obstacles.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from silvia.execution import PlanRejected, build_round_trajectories
from silvia.execution.path import TrajectoryOptions
from silvia.kinematics import RobotKinematics, toe_world
from silvia.obstacles import leg_link_segments, obstacles_from
from silvia.plan import load_plan
from silvia.yamlio import Validator

BASE_PLAN = Path(__file__).resolve().parents[1] / "corpus" / "base_plan.yaml"
CLEAR = TrajectoryOptions(obstacle_clearance_m=0.02)


def _box(name, lo, hi):
    return obstacles_from(Validator([{"name": name, "box": {"min": list(lo), "max": list(hi)}}]))[0]


@pytest.fixture(scope="module")
def base_plan():
    return load_plan(BASE_PLAN)


def _with(plan, *obstacles):
    return dataclasses.replace(plan, obstacles=tuple(obstacles))


# A post on the ground between RM's round-0 toe (0, -0.49, 0) and the right wall, 0.12 m high:
# the nominal swing (lift 0.04 m, straight carry to 0.04 m off the wall at z 0.18) passes through it;
# no toe or link touches it at the rounds (verify holds).
POST = ((-0.05, -0.545, -0.01), (0.05, -0.52, 0.12))


def _closest(plan, trajectory, leg, phases, links=True):
    """Smallest distance bound (-depth) of the leg's toe (and links) from the obstacles over the phases."""
    robot = plan.robot
    kin = RobotKinematics(robot)
    sl = slice(3 * robot.leg_names.index(leg), 3 * robot.leg_names.index(leg) + 3)
    worst = np.inf
    for t in np.linspace(0.0, trajectory.duration_s, 400):
        s = trajectory.sample(t)
        if s.phase not in phases:
            continue
        pts = toe_world(s.com, s.rpy, robot.com, kin[leg].chain_points(s.expected_rad[sl]))
        for o in plan.obstacles:
            worst = min(worst, -float(o.depth(pts[-1])),
                        *(-o.segment_depth(a, b) for _, a, b in leg_link_segments(pts, robot.leg(leg).joint_names)
                          if links))
    return worst


def test_the_carry_is_lifted_over_an_obstacle_it_would_cut(base_plan, stiffness, robot, servo_map):
    from silvia.verify import verify_plan

    plan = _with(base_plan, _box("post", *POST))
    assert not [v for v in verify_plan(plan) if v.check == "obstacle"]  # the rounds are clear of it
    nominal = build_round_trajectories(base_plan, stiffness, robot, servo_map, CLEAR)[0]
    raised = build_round_trajectories(plan, stiffness, robot, servo_map, CLEAR)[0]
    # every sampled toe and link of RM's swing stays clear (2 cm asked, the spline leaves its line < 5 mm)
    assert _closest(plan, raised, "RM", {"lift", "carry", "place"}) > 0.015
    # and the nominal path would have gone through the post
    assert _closest(plan, nominal, "RM", {"carry"}) < 0.0


def test_an_obstacle_no_lift_clears_is_refused_naming_round_leg_obstacle_and_depth(base_plan, stiffness, robot,
                                                                                 servo_map):
    lo, hi = POST
    tall = _box("pillar", lo, (hi[0], hi[1], 0.6))
    with pytest.raises(PlanRejected) as e:
        build_round_trajectories(_with(base_plan, tall), stiffness, robot, servo_map, CLEAR)
    text = " ".join(e.value.reasons)
    assert "round 1" in text and "RM's swing is refused" in text and "'pillar'" in text
    assert "mm deep through" in text and "swing.obstacle_clearance_m" in text


def test_the_sampled_path_is_checked_even_where_the_lift_is_not_raised(base_plan, stiffness, robot, servo_map,
                                                                        monkeypatch):
    """The per-sample check stands on its own: with the lift search switched off (the nominal swing),
    the build refuses the plan naming the phase, the leg, the obstacle and the depth."""
    import silvia.execution.phases as phases      # the swing heights of the trajectory's phases

    def nominal(where, leg, p0, n0, p1, n1, h, obstacles, opt, source=None):
        return p0 + h * (0 if n0 is None else n0), p1 + h * (0 if n1 is None else n1), h

    monkeypatch.setattr(phases, "swing_lift", nominal)
    with pytest.raises(PlanRejected) as e:
        build_round_trajectories(_with(base_plan, _box("post", *POST)), stiffness, robot, servo_map, CLEAR)
    hits = [r for r in e.value.reasons if "inside obstacle 'post'" in r]
    assert hits and hits[0].startswith("round 1 phase 'carry'") and "RM toe is" in hits[0]


def test_executor_yaml_clearance_reaches_the_build(base_plan, tmp_path):
    """silvia run / the daemon (prepare) build with executor.yaml's swing.obstacle_clearance_m; a
    missing or negative value is refused naming the field."""
    import yaml

    from silvia.commands.run_cmd import prepare
    from silvia.errors import ConfigError
    from silvia.execution.config import bundled_executor_config_path, executor_config_from_dict

    data = yaml.safe_load(bundled_executor_config_path().read_text())
    assert executor_config_from_dict(data).swing.obstacle_clearance_m == pytest.approx(0.02)
    cfg = tmp_path / "executor.yaml"
    cfg.write_text(yaml.safe_dump(dict(data, swing=dict(data["swing"], obstacle_clearance_m=0.05))))
    plan = _with(base_plan, _box("post", *POST))
    prep = prepare(plan, config_path=cfg)
    assert _closest(plan, prep.trajectories[0], "RM", {"carry"}, links=False) > 0.045
    bad = dict(data, swing={"obstacle_clearance_m": -0.01})
    with pytest.raises(ConfigError, match="obstacle_clearance_m"):
        executor_config_from_dict(bad, source="x.yaml")
    del bad["swing"]
    with pytest.raises(ConfigError, match="swing"):
        executor_config_from_dict(bad, source="x.yaml")
