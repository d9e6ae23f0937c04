"""Obstacle volumes, the steps and incline scenarios, the L2 force cost and the landing rule."""

from __future__ import annotations

import copy
import dataclasses
from pathlib import Path

import numpy as np
import yaml
import pytest

from silvia.errors import ConfigError
from silvia.obstacles import Obstacle, obstacles_from
from silvia.plan import load_plan, write_plan
from silvia.robot import load_robot, resolve_robot_path
from silvia.scenario import load_scenario, scenario_from_dict
from silvia.verify import verify_plan
from silvia.yamlio import Validator, load_yaml_file

BASE_PLAN = Path(__file__).parent / "corpus" / "base_plan.yaml"
SCENARIOS = Path(__file__).resolve().parents[1] / "silvia" / "scenarios"


def _box(name: str, lo, hi) -> Obstacle:
    return obstacles_from(Validator([{"name": name, "box": {"min": list(lo), "max": list(hi)}}]))[0]


# -- geometry (core) -------------------------------------------------------------------------------
def test_depth_and_segment_depth_are_exact():
    o = _box("b", (0, 0, 0), (1, 2, 3))
    assert o.depth([0.5, 1.0, 1.0]) == pytest.approx(0.5)  # nearest face x = 0 or x = 1
    assert o.depth([0.5, 1.0, 3.0]) == pytest.approx(0.0)  # on the top face: touching is allowed
    assert o.depth([2.0, 1.0, 1.0]) == pytest.approx(-1.0)
    # a segment through the box along x at y = 1, z = 1: deepest point 0.5 inside
    assert o.segment_depth([-1, 1, 1], [2, 1, 1]) == pytest.approx(0.5)
    # a segment passing beside it, and one cutting only a corner region (both ends outside)
    assert o.segment_depth([-1, 3, 1], [2, 3, 1]) < 0
    assert o.segment_depth([-0.5, 0.25, 1.0], [0.25, -0.5, 1.0]) <= 0  # passes outside the corner
    assert o.segment_depth([-0.25, 0.5, 1.0], [0.5, -0.25, 1.0]) == pytest.approx(0.125)  # cuts it: ends outside


def test_batched_segment_depths_match_the_exact_one_and_a_dense_sampling():
    """The executor checks sampled links with segment_depths; it must be the exact depth."""
    o = obstacles_from(Validator([{"name": "w", "vertices": [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]]}]))[0]
    rng = np.random.default_rng(1)
    p0, p1 = rng.uniform(-0.5, 1.5, size=(2, 300, 3))
    batched = o.segment_depths(p0, p1)
    assert np.allclose(batched, [o.segment_depth(a, b) for a, b in zip(p0, p1)], atol=1e-12)
    t = np.linspace(0.0, 1.0, 2001)[:, None, None]
    dense = o.depth(p0[None] + t * (p1 - p0)[None]).max(axis=0)
    assert np.all(batched >= dense - 1e-12) and np.allclose(batched, dense, atol=2e-3)


def test_prism_and_vertices_give_the_same_volume():
    base = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]]
    a = obstacles_from(Validator([{"name": "p", "prism": {"base": base, "height": 0.5}}]))[0]
    b = _box("b", (0, 0, 0), (1, 1, 0.5))
    pts = np.random.default_rng(0).uniform(-0.5, 1.5, size=(200, 3))
    assert np.allclose(a.depth(pts), b.depth(pts))


# -- scenario schema -------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def steps_data():
    return load_yaml_file(SCENARIOS / "parallel-wall-steps.yaml")


@pytest.fixture(scope="module")
def robot():
    return load_robot(resolve_robot_path("silvia", field="robot"))


@pytest.mark.parametrize("mutate, field, words", [
    (lambda d: d["obstacles"][0].update(vertices=[[0, 0, 0]] * 4), "obstacles[0]", "exactly one of"),
    (lambda d: d["obstacles"][0]["box"]["max"].__setitem__(2, -0.05), "obstacles[0].box.max", "must exceed min"),
    (lambda d: d["obstacles"].__setitem__(0, {"name": "flat", "vertices": [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]]}),
     "obstacles[0].vertices", "do not span a volume"),
    (lambda d: d["obstacles"][1].update(name="brick_front"), "obstacles[1].name", "used twice"),
    (lambda d: d["obstacles"][0].update(colour="red"), "obstacles[0]", "colour"),
    (lambda d: d["planner"]["step_limits"]["foot_per_leg"].update(XX=0.1), "planner.step_limits.foot_per_leg", "XX"),
    (lambda d: d["planner"]["step_limits"]["foot_per_leg"].update(LF=-0.1), "planner.step_limits.foot_per_leg.LF", ">"),
    (lambda d: d["planner"]["weights"].update(force_l2=-1), "planner.weights.force_l2", ">= 0"),
    (lambda d: d["planner"].update(land_between_moves="yes"), "planner.land_between_moves", ""),
    (lambda d: d["planner"]["reach_radius_per_leg"].update(XX=0.4), "planner.reach_radius_per_leg", "XX"),
    (lambda d: d["planner"]["reach_radius_per_leg"].update(LM=0.0), "planner.reach_radius_per_leg.LM", ">"),
    (lambda d: d["planner"]["reach_radius_per_leg"].update(LF=0.35), "planner.reach_radius_per_leg.LF",
     "the initial stance already breaks it: LF toe is 0.3669 m from its hip, beyond its reach radius 0.3500 m"),
])
def test_schema_errors_name_the_field(steps_data, robot, mutate, field, words):
    data = copy.deepcopy(steps_data)
    mutate(data)
    with pytest.raises(ConfigError) as e:
        scenario_from_dict(data, robot, source="steps.yaml")
    assert f"steps.yaml: {field}" in str(e.value) and words in str(e.value)


def test_an_initial_toe_inside_an_obstacle_is_refused(steps_data, robot):
    data = copy.deepcopy(steps_data)
    data["obstacles"].append({"name": "rock", "box": {"min": [0.25, 0.40, -0.01], "max": [0.35, 0.50, 0.05]}})
    with pytest.raises(ConfigError, match=r"initial\.feet\.LF\.p: toe is 10\.0 mm inside obstacle 'rock'"):
        scenario_from_dict(data, robot, source="steps.yaml")


@pytest.mark.parametrize("name", ["parallel-wall-steps", "parallel-wall-steps-equal-friction", "parallel-wall-incline"])
def test_bundled_scenarios_load(name):
    sc = load_scenario(name)
    assert sc.obstacles and sc.planner.step_limits.foot_of("LF") == 0.2 and sc.planner.step_limits.foot_of("LM") == 0.6
    assert sc.planner.land_between_moves


def test_brick_friction_is_the_only_difference_of_the_equal_friction_variant():
    real, equal = load_scenario("parallel-wall-steps"), load_scenario("parallel-wall-steps-equal-friction")
    mu = {s.name: (s.mu, t.mu) for s, t in zip(real.surfaces, equal.surfaces)}
    assert mu["brick_front_top"] == (0.5, 1.0) and mu["left_wall"] == (1.0, 1.0)
    assert real.obstacles == equal.obstacles and real.planner == equal.planner


# -- verify: from the plan file alone --------------------------------------------------------------
@pytest.fixture(scope="module")
def base_plan():
    return load_plan(BASE_PLAN)


def test_verify_refuses_a_toe_inside_a_brick_naming_obstacle_and_leg(base_plan):
    lf = base_plan.rounds[0].legs["LF"].p  # (0.30, 0.46, 0.0), on the ground
    brick = _box("brick_front", lf + [-0.05, -0.05, -0.01], lf + [0.05, 0.05, 0.065])
    bad = verify_plan(dataclasses.replace(base_plan, obstacles=(brick,)))
    hits = [v for v in bad if v.check == "obstacle"]
    assert hits and hits[0].leg == "LF" and hits[0].round == 0
    assert "LF toe is 10.00 mm inside obstacle 'brick_front'" in str(hits[0])
    assert not verify_plan(base_plan)  # the same plan without it holds


def test_verify_refuses_a_link_through_an_obstacle_that_the_toe_misses(base_plan):
    r = base_plan.rounds[0]
    from silvia.kinematics import RobotKinematics, toe_world

    pts = toe_world(r.com, r.rpy, base_plan.robot.com, RobotKinematics(base_plan.robot)["LF"].chain_points(r.legs["LF"].q))
    mid = 0.5 * (pts[3] + pts[4])  # middle of the tibia (knee to toe)
    post = _box("post", mid - 0.01, mid + 0.01)
    bad = [v for v in verify_plan(dataclasses.replace(base_plan, obstacles=(post,))) if v.check == "obstacle"]
    assert [(v.round, v.leg) for v in bad] == [(0, "LF")] and "LF tibia passes" in bad[0].detail and "'post'" in bad[0].detail


def test_the_plan_file_carries_the_obstacles(base_plan, tmp_path):
    brick = _box("brick", (1.0, 1.0, 0.0), (1.2, 1.1, 0.065))
    path = write_plan(dataclasses.replace(base_plan, obstacles=(brick,)), tmp_path / "p.yaml")
    back = load_plan(path)
    assert [o.name for o in back.obstacles] == ["brick"]
    assert np.allclose(back.obstacles[0].halfspaces[1], brick.halfspaces[1])
    # and a plan file whose obstacle now swallows a toe is refused by verify alone
    import yaml

    data = yaml.safe_load(path.read_text())
    lf = base_plan.rounds[0].legs["LF"].p
    data["scenario"]["obstacles"][0]["vertices"] = [list(v) for v in _box("brick", lf - 0.05, lf + 0.05).vertices]
    path.write_text(yaml.safe_dump(data))
    assert any(v.check == "obstacle" and v.leg == "LF" for v in verify_plan(load_plan(path)))


def test_verify_checks_per_leg_step_limits_and_landing(base_plan):
    params = base_plan.parameters
    sl = dict(params.step_limits, foot_per_leg={"LF": 0.2})
    plan = dataclasses.replace(base_plan, parameters=dataclasses.replace(params, step_limits=sl))
    bad = [v for v in verify_plan(plan) if v.check == "step limit"]
    assert bad and all(v.leg == "LF" for v in bad) and "limit 0.2 m" in bad[0].detail
    # a leg moving in two consecutive rounds, with the landing rule on
    settings = dict(params.settings, land_between_moves=True)
    moved = {leg for leg, lr in base_plan.rounds[1].legs.items()
             if np.linalg.norm(lr.p - base_plan.rounds[0].legs[leg].p) > params.move_threshold}
    moved2 = {leg for leg, lr in base_plan.rounds[2].legs.items()
              if np.linalg.norm(lr.p - base_plan.rounds[1].legs[leg].p) > params.move_threshold}
    assert moved and not moved & moved2  # 3-3: nobody moves twice, so the rule holds
    plan = dataclasses.replace(base_plan, parameters=dataclasses.replace(params, settings=settings))
    assert not [v for v in verify_plan(plan) if v.check == "landing"]
    # a leg that stops in the air half-way in round 1 and goes on in round 2 never landed
    leg = sorted(moved)[0]
    r1 = plan.rounds[1]
    half = 0.5 * (plan.rounds[0].legs[leg].p + r1.legs[leg].p) + [0.0, 0.0, 0.05]
    legs = dict(r1.legs, **{leg: dataclasses.replace(r1.legs[leg], p=half)})
    hover = dataclasses.replace(plan, rounds=[plan.rounds[0], dataclasses.replace(r1, legs=legs), plan.rounds[2]])
    landing = [v for v in verify_plan(hover) if v.check == "landing"]
    assert [(v.round, v.leg) for v in landing] == [(2, leg)] and "without carrying load" in landing[0].detail


# -- the NLP ---------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def steps_problem():
    from planner.problem import build_problem

    sc = load_scenario("parallel-wall-steps").with_settings(rounds=4)
    return build_problem(sc)


def test_nlp_rows_exclude_a_toe_inside_a_brick_for_every_face_choice(steps_problem):
    pr = steps_problem
    sc = pr.scenario
    grp = pr.group("obstacle")
    i = pr.legs.index("LF")
    n = next(k for k, (j, ii, o) in enumerate(pr.obstacle_terms.items) if (j, ii, o) == (2, i, 0))
    row = next(r for r, (j, leg, d) in enumerate(grp.rows) if (j, leg) == (2, "LF") and d.startswith("brick_front: toe"))
    P = pr.parameters(sc.planner, 1.0)
    ix = pr.var.index

    def best_row(toe):
        vals = []
        for k in range(len(pr.obstacle_terms.faces[0][1])):
            x = np.zeros(pr.var.n)
            x[ix["p"][1, i]] = toe
            x[pr.obstacle_terms.index[n]] = 0.0
            x[pr.obstacle_terms.index[n, k]] = 1.0
            vals.append(pr.evaluate(x, P)["g"][grp.start + row])
        return max(vals)

    assert best_row([0.26, 0.56, 0.03]) < 0  # inside the brick: no face weights satisfy the row
    assert best_row([0.26, 0.56, 0.065]) == pytest.approx(0.0, abs=1e-12)  # on its top: allowed
    assert best_row([0.26, 0.45, 0.0]) > 0  # beside it


def test_force_l2_is_a_cost_term_with_its_weight(steps_problem):
    pr = steps_problem
    w = pr.parameters(pr.scenario.planner, 1.0)[pr.par.index["w"]]
    assert w[-1] == 0.0  # the steps scenario does not set it
    inc = load_scenario("parallel-wall-incline")
    assert inc.planner.weights.force_l2 == 1.0 and inc.planner.weights.rotation_step == 0.1
    x = np.zeros(pr.var.n)
    x[pr.var.index["F"][0, 0, 0]] = [0.1, 0.2, 0.3]
    assert pr.evaluate(x, pr.parameters(pr.scenario.planner, 1.0))["force_l2"] == pytest.approx(0.14)


def test_landing_products_exist_only_when_asked(steps_problem):
    from planner.problem import build_problem

    on = steps_problem
    off = build_problem(on.scenario.with_settings(land_between_moves=False))
    # per leg: |dp_(j+1)|·z_j for j = 1..M-1 and r_j·s_j for j = 2..M-1 (in the penalty)
    assert on.complementarity_products.numel() - off.complementarity_products.numel() == on.N * (2 * on.M - 3)
    assert on.structure.landing and not off.structure.landing
    assert "landing_z" in on.var.index and "landing_z" not in off.var.index


def _lf_on_its_stone(pr, load: float) -> np.ndarray:
    """A point of the M = 4 steps problem in which LF moves onto its stone in round 1, stays there
    in round 2 carrying ``load`` (of m g) and goes on to its goal in round 3; every other leg stays,
    and no other force acts, so every other complementarity product is zero."""
    from planner.stepping import stepping_stone

    sc = pr.scenario
    i = pr.legs.index("LF")
    p0 = np.array([sc.initial_feet[leg].p for leg in pr.legs])
    p = np.repeat(p0[None], pr.M, axis=0)  # rounds 1..M
    stone = stepping_stone(sc, "LF")
    p[0, i] = p[1, i] = stone
    p[2:, i] = sc.goal_feet["LF"].p
    x = np.zeros(pr.var.n)
    x[pr.var.index["p"]] = p
    s = next(k for k, surf in enumerate(pr.surfaces) if surf.name == "brick_front_top")
    x[pr.var.index["F"][2, i, s, 2]] = load
    return pr.landing_terms.canonical(pr, sc.planner, x)


def test_the_nlp_landing_rule_refuses_a_leg_that_waits_in_the_air_between_two_moves(steps_problem):
    """LF moves, waits on its stone unloaded for a round and moves again: no values of the landing
    memory (z, r, s) satisfy its rows with every product zero, the least penalty is that of the
    travel it took along. The same path with LF carrying load on the stone in between is
    complementary. (Consecutive rounds alone, the old rule, saw nothing wrong with either.)"""
    from scipy.optimize import minimize
    import casadi as ca

    pr = steps_problem
    settings = pr.scenario.planner
    P = pr.parameters(settings, 1.0, 1.0)
    stood = _lf_on_its_stone(pr, 0.3)
    assert pr.max_complementarity(stood, P) == pytest.approx(0.0, abs=1e-12)
    hover = _lf_on_its_stone(pr, 0.0)
    assert pr.max_complementarity(hover, P) > 0.01  # its canonical memory: 0.14 m in the air times 0.14 m
    # the best any memory can do: minimise the products over z, r, s within their rows and bounds
    lt = pr.landing_terms
    idx = np.concatenate([lt.z.ravel(), lt.r.ravel(), lt.s.ravel()])
    grp = pr.group("landing")
    g_fun = ca.Function("g", [pr.x, pr.P], [pr.g[grp.start:grp.stop]])
    c_fun = ca.Function("c", [pr.x, pr.P], [pr.complementarity_residual])
    lbx, ubx, _, _ = pr.bounds(settings)

    def at(v):
        x = hover.copy()
        x[idx] = v
        return x

    best = minimize(lambda v: float(c_fun(at(v), P)), hover[idx], method="SLSQP",
                    bounds=list(zip(lbx[idx], ubx[idx])),
                    constraints=[{"type": "ineq", "fun": lambda v: np.asarray(g_fun(at(v), P)).ravel()}])
    assert best.success and float(np.min(np.asarray(g_fun(at(best.x), P)))) > -1e-9
    assert best.fun > 0.01
    # the products the old consecutive-round rule had, |dp_j|·|dp_(j+1)|, are all zero here
    path = np.vstack([pr.scenario.initial_feet["LF"].p, hover[pr.var.index["p"]][:, pr.legs.index("LF")]])
    m = np.linalg.norm(np.diff(path, axis=0), axis=1)
    assert m[0] > 0.1 and m[1] == 0.0 and m[2] > 0.1 and not np.any(m[:-1] * m[1:])


def test_a_free_search_of_the_steps_scenario_lands_on_the_bricks_and_verifies():
    """`silvia plan parallel-wall-steps-equal-friction` with two starts (the bundled file has more):
    the stepping-stone starts give a recommended plan that passes verify (landing rule included)
    and keeps the margin, in which LF and LR each stand on their brick between two moves."""
    from planner.select import select_candidates
    from planner.solve import plan_transition

    sc = load_scenario("parallel-wall-steps-equal-friction").with_settings(starts=2)
    sel = select_candidates(sc, plan_transition(sc, workers=2, diagnose=False))
    assert sel.best is not None, (sel.status, sel.rejected)
    plan = sel.best.plan
    assert plan.parameters.settings["land_between_moves"] and not verify_plan(plan)
    assert sel.best.min_margin >= sel.limit - 1e-9
    for leg, brick in (("LF", "brick_front_top"), ("LR", "brick_rear_top")):
        moves = [r.index for prev, r in zip(plan.rounds, plan.rounds[1:])
                 if np.linalg.norm(r.legs[leg].p - prev.legs[leg].p) > plan.parameters.move_threshold]
        assert len(moves) == 2, (leg, moves)
        assert any(plan.rounds[k].legs[leg].surface == brick and plan.rounds[k].legs[leg].state == "stance"
                   for k in range(moves[0] + 1, moves[1]))


@pytest.mark.slow
def test_steps_sequences_change_with_the_brick_friction(tmp_path):
    """The paper's change, with the contacts imposed: 3-3-3 holds with the walls' friction on the
    bricks and fails with the real one; 3-1-2-2 (one more round) holds with the real one. Each plan
    that exists passes verify (obstacles, margins) from its file."""
    from planner.export import plan_from_candidate
    from planner.problem import ProblemStructure, build_problem
    from planner.results import PlanResult, to_candidate
    from planner.stepped import solve_stepping_sequence

    s333 = [["LF", "LR", "RM"], ["LM", "RF", "RR"], ["LF", "LR", "RM"]]
    s3122 = [["LF", "LR", "RM"], ["LM"], ["RF", "RR"], ["LF", "LR"]]
    out = {}
    for scn, seq, tag in (("parallel-wall-steps-equal-friction", s333, "equal 333"), ("parallel-wall-steps", s333, "real 333"),
                          ("parallel-wall-steps", s3122, "real 3122")):
        sc = load_scenario(scn).with_settings(rounds=len(seq), starts=1)
        pr = build_problem(sc)
        res = solve_stepping_sequence(pr, sc.planner, seq, retries=0 if tag == "real 333" else 2)
        out[tag] = res.success
        if res.success:
            cand = to_candidate(pr, sc.planner, res)
            plan = plan_from_candidate(sc, PlanResult("solved", [cand], [res], sc.planner,
                                                      ProblemStructure.from_settings(sc.planner), 0.0, 0.0), cand)
            back = load_plan(write_plan(plan, tmp_path / f"{tag}.yaml"))
            assert back.obstacles and not verify_plan(back), tag
            on_brick = back.rounds[2].legs["LF"]
            assert on_brick.state == "stance" and on_brick.surface == "brick_front_top"
            if tag == "real 3122":
                _assert_swings_clear_the_bricks(back)
    assert out == {"equal 333": True, "real 333": False, "real 3122": True}


def _assert_swings_clear_the_bricks(plan) -> None:
    """The executed swing (executor.yaml's clearance) keeps every moving toe 2 cm from the bricks
    (the nominal 0.04 m lift passes 10.5 mm from the brick's edge onto its top), less the spline's
    < 5 mm deviation from its straight line."""
    from drivers.servo_map import load_servo_map
    from silvia.execution import build_round_trajectories, joint_stiffness
    from silvia.execution.config import load_executor_config
    from silvia.execution.path import TrajectoryOptions
    from silvia.kinematics import RobotKinematics, toe_world

    robot = plan.robot
    sm = load_servo_map(resolve_robot_path("silvia"))
    opt = TrajectoryOptions(obstacle_clearance_m=load_executor_config().swing.obstacle_clearance_m)
    kin = RobotKinematics(robot)
    for tr in build_round_trajectories(plan, joint_stiffness(sm), load_robot("silvia"), sm, opt):
        for t in np.linspace(0.0, tr.duration_s, 300):
            s = tr.sample(t)
            if s.phase != "carry":
                continue
            for i, leg in enumerate(robot.leg_names):
                toe = toe_world(s.com, s.rpy, robot.com, kin[leg].fk(s.expected_rad[3 * i:3 * i + 3]))
                for o in plan.obstacles:
                    assert o.depth(toe) < -0.015 or np.linalg.norm(s.expected_forces[leg]) > 0, (tr.round, leg, o.name)


@pytest.mark.slow
def test_the_planner_moves_a_leg_around_an_obstacle(base_plan):
    """A post placed on the tibia of a leg that reached the wall in round 1 of the bundled 3-3 plan:
    that plan now fails verify; solving the same sequence with the post in the scenario gives a
    plan that avoids it (the body and the joints move; the toes are where they were)."""
    from planner.export import plan_from_candidate
    from planner.fixed import plan_sequence
    from silvia.kinematics import RobotKinematics, toe_world

    r = base_plan.rounds[1]
    leg = base_plan.lifted[0][0]
    pts = toe_world(r.com, r.rpy, base_plan.robot.com, RobotKinematics(base_plan.robot)[leg].chain_points(r.legs[leg].q))
    mid = 0.5 * (pts[3] + pts[4])
    post = _box("post", mid - 0.005, mid + 0.005)
    assert any(v.check == "obstacle" and v.leg == leg for v in verify_plan(dataclasses.replace(base_plan, obstacles=(post,))))
    sc = dataclasses.replace(load_scenario("parallel-wall"), obstacles=(post,))
    res = plan_sequence(sc, base_plan.lifted)
    assert res.best is not None, res.diagnosis
    plan = plan_from_candidate(sc, res, res.best)
    assert plan.obstacles == (post,) and not verify_plan(plan)


# -- a leg's own reach sphere (planner.reach_radius_per_leg; silvia.leg_reach) ---------------------
def test_the_steps_scenarios_give_the_left_legs_the_measured_reach_radius():
    """Each left leg's radius: 1 mm (rounded down to the mm) inside the distance of its wall goal
    from its hip in the ground stance's body pose (LF, LR 0.4460 m, LM 0.4161 m), so that from
    that pose none reaches its goal; every initial toe is within its radius."""
    from silvia.leg_reach import hip_world, reach_violations

    for name in ("parallel-wall-steps", "parallel-wall-steps-equal-friction"):
        sc = load_scenario(name)
        radii = dict(sc.planner.reach_radius_per_leg)
        assert radii == {"LF": 0.445, "LM": 0.415, "LR": 0.445}
        pose = (sc.initial_com, sc.initial_rpy)
        assert not reach_violations(sc.robot, radii, *pose, {leg: f.p for leg, f in sc.initial_feet.items()})
        for leg, r in radii.items():
            d = float(np.linalg.norm(np.asarray(sc.goal_feet[leg].p) - hip_world(sc.robot, leg, *pose)))
            assert 1e-3 <= d - r < 2e-3, (leg, d, r)


def test_nlp_reach_sphere_rows_bound_each_left_toe_by_its_own_radius(steps_problem):
    pr = steps_problem
    settings = pr.scenario.planner
    grp = pr.group("reach_leg")
    assert sorted({(j, leg) for j, leg, _ in grp.rows}) == [(j, leg) for j in range(1, pr.M + 1) for leg in ("LF", "LM", "LR")]
    _, _, lbg, ubg = pr.bounds(settings)
    radii = {"LF": 0.445, "LM": 0.415, "LR": 0.445}
    assert list(ubg[grp.start:grp.stop]) == pytest.approx([radii[leg] ** 2 for _, leg, _ in grp.rows])
    assert np.all(lbg[grp.start:grp.stop] == -np.inf)
    _, _, _, relaxed = pr.bounds(settings, relax=frozenset({"reach"}))
    assert list(relaxed[grp.start:grp.stop]) == pytest.approx([(10 * radii[leg]) ** 2 for _, leg, _ in grp.rows])
    # a body pose in round 2 (turned by yaw 0.3) and LM's toe 0.41 m / 0.42 m from its hip
    ix = pr.var.index
    com, rpy = np.array([0.02, 0.05, 0.2]), np.array([0.0, 0.0, 0.3])
    from silvia.leg_reach import hip_world

    hip = hip_world(pr.robot, "LM", com, rpy)
    row = grp.start + next(k for k, (j, leg, _) in enumerate(grp.rows) if (j, leg) == (2, "LM"))
    P = pr.parameters(settings, 1.0)
    for dist, ok in ((0.41, True), (0.42, False)):
        x = np.zeros(pr.var.n)
        x[ix["com"][1]], x[ix["rpy"][1]] = com, rpy
        x[ix["p"][1, pr.legs.index("LM")]] = hip + dist * np.array([0.0, 0.6, -0.8])
        g = pr.evaluate(x, P)["g"][row]
        assert g == pytest.approx(dist ** 2) and (g <= ubg[row]) == ok
    # the radii are data: another value fits the same NLP, no rebuild
    from planner.problem import fits

    assert fits(pr, pr.scenario.with_settings(reach_radius_per_leg=(("LF", 0.44), ("LM", 0.42), ("LR", 0.44))))
    assert not fits(pr, pr.scenario.with_settings(reach_radius_per_leg=()))


def test_the_starts_guesses_put_every_left_toe_inside_its_reach_sphere(steps_problem):
    """The guesses place the body at the feet's mean; with the left radii that left the left goals
    up to 27 mm outside their spheres, and the presolve and homotopy of such starts ran to their
    iteration caps. Every stepping-stone start's guess now satisfies the NLP's reach rows, and a
    body that is already inside every sphere is not moved."""
    import planner.leg_reach as leg_reach
    from planner.guess import initial_guess
    from planner.stepping_starts import _toes, stone_moves, stone_points

    pr = steps_problem
    settings = pr.scenario.planner
    grp = pr.group("reach_leg")
    _, _, _, ubg = pr.bounds(settings)
    P = pr.parameters(settings, 1.0)
    for start in range(settings.starts):
        p, moving = _toes(pr, stone_moves(pr, settings, start), stone_points(pr, settings, start))
        x = initial_guess(pr, settings, start, jitter=False, loaded=~moving, toes=p)
        g = pr.evaluate(x, P)["g"][grp.start:grp.stop]
        assert np.all(g <= ubg[grp.start:grp.stop] + 1e-9), start
    v = pr.unpack(x)
    com = np.vstack([pr.scenario.initial_com, v["com"]])
    rpy = np.vstack([pr.scenario.initial_rpy, v["rpy"]])
    toes = np.concatenate([np.array([[pr.scenario.initial_feet[leg].p for leg in pr.legs]]), v["p"]])
    assert np.array_equal(leg_reach.into_spheres(pr, settings, com, rpy, toes), com)


def test_three_round_stepping_starts_are_screened_and_step_on_the_wall_where_the_bricks_slip():
    """At M = 3 three of the six plausible stepping sequences need more friction on the bricks (mu 0.5)
    than they have (LF and LR on the bricks while a right leg braces the right wall): the screen's LP
    has no solution, and their presolves used to run to the iteration cap, then the homotopy to its
    own (3 of 8 starts converged). The starts after start 0 take only sequences the screen accepts,
    each with the first choice of stones it accepts (another surface's stone, here the left wall),
    and then the sequences again with their next choice; start 0 keeps its shortest-path stones."""
    from planner.problem import build_problem
    from planner.screen import screen_sequence
    from planner.stepping_starts import _toes, stone_loads, stone_moves, stone_points

    pr = build_problem(load_scenario("parallel-wall-steps"))
    settings = pr.scenario.planner
    assert pr.M == 3 and stone_points(pr, settings, 0) == {}
    rejected = 0
    for start in range(1, settings.starts):
        moves, stones = stone_moves(pr, settings, start), stone_points(pr, settings, start)
        loaded, last = stone_loads(pr, moves, False), np.array([moves[leg][-1] for leg in pr.legs])
        assert screen_sequence(pr, settings, last, loaded, toes=_toes(pr, moves, stones)[0]).ok, start
        if not screen_sequence(pr, settings, last, loaded, toes=_toes(pr, moves)[0]).ok:
            rejected += 1
            assert any(stones[leg][2] > 0.08 for leg in ("LF", "LR")), stones  # on the wall (the bricks: 65 mm)
    assert rejected >= 2


def test_verify_refuses_a_toe_outside_its_reach_radius_from_the_plan_file(base_plan, tmp_path):
    from silvia.leg_reach import hip_world

    dist = [float(np.linalg.norm(r.legs["LF"].p - hip_world(base_plan.robot, "LF", r.com, r.rpy))) for r in base_plan.rounds]
    far = (max(dist),)
    params = base_plan.parameters
    out = [(j, "LF") for j, d in enumerate(dist) if d > far[0] - 0.005 + 1e-4]
    assert 0 < len(out) < len(dist)
    for radius, expect in ((far[0] + 0.005, []), (far[0] - 0.005, out)):
        plan = dataclasses.replace(base_plan, parameters=dataclasses.replace(
            params, settings=dict(params.settings, reach_radius_per_leg={"LF": radius})))
        back = load_plan(write_plan(plan, tmp_path / "p.yaml"))  # the radii travel in the file
        assert back.parameters.settings["reach_radius_per_leg"] == {"LF": radius}
        bad = [v for v in verify_plan(back) if v.check == "reach"]
        assert [(v.round, v.leg) for v in bad] == expect
    assert any(f"LF toe is {far[0]:.4f} m from its hip, beyond its reach radius {far[0] - 0.005:.4f} m" in v.detail
               for v in bad)
    assert "planner.reach_radius_per_leg.LF" in bad[0].detail
    data = yaml.safe_load((tmp_path / "p.yaml").read_text())
    data["parameters"]["reach_radius_per_leg"] = {"XX": 0.4}
    (tmp_path / "q.yaml").write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match=r"parameters\.reach_radius_per_leg.*unknown leg\(s\) \['XX'\]"):
        load_plan(tmp_path / "q.yaml")


def test_an_imposed_steps_plan_keeps_the_left_toes_within_their_radius():
    """The 2-3-3 with its footholds imposed (planner.stepped), bricks mu 0.5: with the scenario's
    radii the plan verifies and every left toe stays within its radius in every round; without
    them (5 m: the same NLP, other bounds) the same solve puts some left toe beyond its radius."""
    from planner.export import plan_from_candidate
    from planner.problem import ProblemStructure, build_problem
    from planner.results import PlanResult, to_candidate
    from planner.stepped import solve_stepping_sequence
    from silvia.leg_reach import hip_world

    seq = [["LF", "LR"], ["LM", "RF", "RR"], ["LF", "LR", "RM"]]
    base = load_scenario("parallel-wall-steps").with_settings(starts=1)
    radii = dict(base.planner.reach_radius_per_leg)
    pr = build_problem(base)
    excess = {}
    for tag, sc in (("radii", base), ("none", base.with_settings(reach_radius_per_leg=tuple((leg, 5.0) for leg in radii)))):
        res = solve_stepping_sequence(pr, sc.planner, seq)
        assert res.success, (tag, res.status)
        cand = to_candidate(pr, sc.planner, res)
        plan = plan_from_candidate(sc, PlanResult("solved", [cand], [res], sc.planner,
                                                  ProblemStructure.from_settings(sc.planner), 0.0, 0.0), cand)
        assert not verify_plan(plan), tag
        excess[tag] = max(float(np.linalg.norm(r.legs[leg].p - hip_world(plan.robot, leg, r.com, r.rpy))) - radii[leg]
                          for r in plan.rounds for leg in radii)
    assert excess["radii"] <= 1e-4 and excess["none"] > 1e-3, excess
