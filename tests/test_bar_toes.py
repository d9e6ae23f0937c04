"""Bar toes (toe_contact model bar): schema, the margin LP by hand, silvia verify, the planner, the gate."""

from __future__ import annotations

import copy
import dataclasses

import numpy as np
import pytest
import yaml

from silvia.errors import ConfigError
from silvia.margin import Contact, support_margin
from silvia.robot import bundled_robot_path, load_robot, robot_from_dict
from silvia.scenario import load_scenario, scenario_from_dict

FLAT = np.eye(3)
M, G = 10.0, 9.81
LEG_ORDER = ("LF", "LM", "LR", "RF", "RM", "RR")


def _robot_data(name: str = "silvia-bar-toes") -> dict:
    return yaml.safe_load(bundled_robot_path(name).read_text())


# -- schema ------------------------------------------------------------------------------------------
def test_the_variant_differs_from_silvia_only_in_name_and_toes():
    a, b = _robot_data("silvia"), _robot_data("silvia-bar-toes")
    for d in (a, b):
        d.pop("name"), d.pop("toe_contact")
    assert a == b
    bar = load_robot("silvia-bar-toes").toe_contact.bar
    assert bar is not None and bar.legs == ("LM", "RM") and bar.length == pytest.approx(0.10)


@pytest.mark.parametrize("edit, field, words", [
    (lambda tc: tc.pop("bar"), "toe_contact.bar", "model: bar needs"),
    (lambda tc: tc.update(model="point"), "toe_contact.bar", "needs model: bar"),
    (lambda tc: tc["bar"].update(length=-0.1), "toe_contact.bar.length", "> 0"),
    (lambda tc: tc["bar"].update(length=3.0), "toe_contact.bar.length", "<= 1"),
    (lambda tc: tc["bar"].update(axis=[0.0, 2.0, 0.0]), "toe_contact.bar.axis", "unit vector"),
    (lambda tc: tc["bar"].update(max_tilt=1.2), "toe_contact.bar.max_tilt", "<= 0.5"),
    (lambda tc: tc["bar"].update(legs=["LM", "XX"]), "toe_contact.bar.legs", "unknown leg"),
    (lambda tc: tc["bar"].update(lenght=0.1), "toe_contact.bar.lenght", "did you mean 'length'"),
    (lambda tc: tc.update(model="disc"), "toe_contact.model", "must be one of"),
])
def test_bad_bar_fields_are_named(edit, field, words):
    data = _robot_data()
    edit(data["toe_contact"])
    with pytest.raises(ConfigError) as e:
        robot_from_dict(data, source="bar.yaml")
    assert e.value.field == field and words in str(e.value) and "bar.yaml" in str(e.value)


def test_bar_legs_default_to_every_leg():
    data = _robot_data()
    del data["toe_contact"]["bar"]["legs"]
    assert robot_from_dict(data).toe_contact.bar_legs() == LEG_ORDER


# -- the margin LP, by hand ---------------------------------------------------------------------------
def _two_feet(a: float, bar_length: float | None, mu: float = 2.0, **kw) -> list[Contact]:
    """Two feet at (0, ±a, 0) on flat ground; bars (if any) along x."""
    half = None if bar_length is None else np.array([bar_length / 2, 0.0, 0.0])
    return [Contact(np.array([0.0, y, 0.0]), FLAT, mu, bar_half=half, **kw) for y in (-a, a)]


def test_two_point_toes_have_zero_margin_two_bars_resist_the_tip_about_their_line():
    """a = 0.2, h = 0.2, L = 0.28, bars 0.1 m along x: a twist t·m·g·L about y is held while the
    centre of pressure stays on the bars, t·m·g·L <= (0.1/2)·m·g, so t = 0.05/0.28; every other
    limit comes later (push along x: 0.05/h = 0.25, along y: a/h = 1, twist about x: a/L = 0.71)."""
    assert support_margin(_two_feet(0.2, None), [0, 0, 0.2], M, G, 0.28).margin == 0.0
    r = support_margin(_two_feet(0.2, 0.1), [0, 0, 0.2], M, G, 0.28)
    assert r.balanced and r.margin == pytest.approx(0.05 / 0.28, abs=1e-6)
    assert r.weakest in {"+My", "-My"}


def test_a_push_tips_the_bars_at_half_their_length_over_the_com_height():
    """h = 0.3, L = 0.1: a push t·m·g along x at the COM makes t·m·g·h about y, held up to
    t = 0.05/0.3 (twist about y: 0.05/L = 0.5, along y: a/h = 0.67, come later)."""
    r = support_margin(_two_feet(0.2, 0.1), [0, 0, 0.3], M, G, 0.1)
    assert r.margin == pytest.approx(0.05 / 0.3, abs=1e-6)
    assert r.weakest in {"+Fx", "-Fx"}


def test_the_joints_cap_the_contact_torque():
    """An 'ankle' joint at each toe about y holds exactly the bar's moment about y (J_p = 0,
    J_w = y): with its limit at 1 N·m the two bars give at most 2 N·m, so t = 2/(m·g·L)."""
    feet = _two_feet(0.2, 0.1, jacobian=np.zeros((3, 1)), tau_limit=1.0, angular_jacobian=np.array([[0.0], [1.0], [0.0]]))
    r = support_margin(feet, [0, 0, 0.2], M, G, 0.28)
    assert r.margin == pytest.approx(2.0 / (M * G * 0.28), abs=1e-6)


# -- plans: planner, verify, plan files ------------------------------------------------------------------
def _bar_scenario(com_dx: float = 0.0, body_step_x: float | None = None):
    sc0 = load_scenario("parallel-wall")
    data = copy.deepcopy(sc0.data)
    data["robot"] = "silvia-bar-toes"
    data["initial"]["com"][0] += com_dx
    if body_step_x is not None:
        data["planner"]["step_limits"]["body"][0] = body_step_x
    return data


CORNERS_FIRST = [["LF", "LR", "RF", "RR"], ["LM", "RM"]]


@pytest.fixture(scope="module")
def bar_plan():
    """The paper's 4-2 (corners first, then LM RM) for the bar-toe robot."""
    from planner.export import plan_from_candidate
    from planner.fixed import plan_sequence

    sc = scenario_from_dict(_bar_scenario(), load_robot("silvia-bar-toes"))
    res = plan_sequence(sc, CORNERS_FIRST)
    assert res.status == "solved"
    return plan_from_candidate(sc, res, res.best)


def test_bar_toes_make_the_two_support_round_safe(bar_plan):
    from silvia.margin import round_margin
    from silvia.verify import verify_plan

    assert verify_plan(bar_plan) == []
    assert bar_plan.rounds[1].margin == pytest.approx(0.05 / np.hypot(0.22, 0.17), abs=1e-3)  # (L_bar/2)/L
    point = dataclasses.replace(bar_plan, robot=load_robot("silvia"))
    assert round_margin(point.robot, point.surfaces, point.rounds[1], 1.1, 1.8).margin == 0.0


def _violations(plan):
    from silvia.verify import verify_plan

    return [v for v in verify_plan(plan) if v.check in ("contact torque", "bar tilt")]


def _with_tau(plan, j, leg, tau):
    r = plan.rounds[j]
    legs = {**r.legs, leg: dataclasses.replace(r.legs[leg], tau=np.asarray(tau, dtype=float))}
    rounds = list(plan.rounds)
    rounds[j] = dataclasses.replace(r, legs=legs)
    return dataclasses.replace(plan, rounds=rounds)


def test_verify_refuses_a_contact_torque_beyond_the_bar(bar_plan):
    r1 = bar_plan.rounds[1].legs["LM"]
    fn = float(r1.f[2])
    too_much = 1.2 * 0.05 * fn  # about y (across LM's bar, which lies along x)
    bad = _violations(_with_tau(bar_plan, 1, "LM", [0.0, too_much, 0.0]))
    assert [(v.round, v.leg) for v in bad] == [(1, "LM")]
    assert "exceeds (L/2)·f_n" in bad[0].detail and bad[0].amount == pytest.approx(0.2 * 0.05 * fn, rel=1e-3)
    within = _violations(_with_tau(bar_plan, 1, "LM", [0.0, 0.9 * 0.05 * fn, 0.0]))
    assert within == []
    rolls = _violations(_with_tau(bar_plan, 1, "LM", [0.5, 0.0, 0.0]))
    assert [(v.round, v.leg) for v in rolls] == [(1, "LM")] and "own axis" in rolls[0].detail
    # torsion: at most (mu/S_mu)·(L/2)·f_n, both ends sliding across the bar at the full cone
    torsion = _violations(_with_tau(bar_plan, 1, "LM", [0.0, 0.0, 1.1 * (1.0 / 1.1) * 0.05 * fn]))
    assert [(v.round, v.leg) for v in torsion] == [(1, "LM")] and "friction cone" in torsion[0].detail
    point_leg = _violations(_with_tau(bar_plan, 1, "LF", [0.0, 0.1, 0.0]))  # LF swings in round 1
    assert [(v.round, v.leg) for v in point_leg] == [(1, "LF")] and "swing" in point_leg[0].detail
    point_stance = _violations(_with_tau(bar_plan, 0, "LF", [0.0, 0.1, 0.0]))
    assert [(v.round, v.leg) for v in point_stance] == [(0, "LF")] and "point toe" in point_stance[0].detail


def test_plan_files_carry_the_contact_torques(bar_plan, tmp_path):
    from silvia.plan import load_plan, write_plan

    path = write_plan(_with_tau(bar_plan, 1, "LM", [0.0, 0.5, 0.0]), tmp_path / "bar.yaml")
    again = load_plan(path)
    np.testing.assert_allclose(again.rounds[1].legs["LM"].tau, [0.0, 0.5, 0.0])
    data = yaml.safe_load(path.read_text())
    assert all("tau_c" in lr for r in data["rounds"] for lr in r["legs"].values())
    del data["rounds"][1]["legs"]["LM"]["tau_c"]
    (tmp_path / "missing.yaml").write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError) as e:
        load_plan(tmp_path / "missing.yaml")
    assert e.value.field == "rounds[1].legs.LM.tau_c" and "bar toe" in str(e.value)


def test_the_planner_uses_the_bars_moment_only_within_its_limits():
    """COM 15 mm ahead of the LM-RM line and the body held (2 mm per round): standing on LM and RM
    needs about m·g·13 mm of moment from the bars. Point toes cannot; bar toes do, within (L/2)·f_n."""
    from planner.export import plan_from_candidate
    from planner.fixed import plan_sequence
    from silvia.verify import verify_plan

    data = _bar_scenario(com_dx=0.015, body_step_x=0.002)
    point = copy.deepcopy(data)
    point["robot"] = "silvia"
    assert plan_sequence(scenario_from_dict(point, load_robot("silvia")), CORNERS_FIRST).status != "solved"
    sc = scenario_from_dict(data, load_robot("silvia-bar-toes"))
    res = plan_sequence(sc, CORNERS_FIRST)
    assert res.status == "solved"
    plan = plan_from_candidate(sc, res, res.best)
    assert [str(v) for v in verify_plan(plan)] == []
    r1 = plan.rounds[1]
    moment = sum(abs(r1.legs[leg].tau[1]) for leg in ("LM", "RM"))
    assert moment == pytest.approx(M * G * (r1.com[0] - 0.0), rel=0.05) and moment > M * G * 0.012
    for leg in ("LM", "RM"):
        assert abs(r1.legs[leg].tau[1]) <= 0.05 * r1.legs[leg].f[2] + 1e-6
    assert all(np.allclose(r1.legs[leg].tau, 0.0) for leg in ("LF", "LR", "RF", "RR"))


# -- the executor's gate ---------------------------------------------------------------------------------
def test_the_gate_refuses_plans_for_other_toes(bar_plan):
    from drivers.servo_map import load_servo_map
    from silvia.execution import PlanRejected, check_plan_for_execution

    point_robot, bar_robot = load_robot("silvia"), load_robot("silvia-bar-toes")
    servo_map = load_servo_map(bundled_robot_path("silvia"))
    with pytest.raises(PlanRejected) as e:
        check_plan_for_execution(bar_plan, point_robot, servo_map)
    assert any("bar toes on LM RM" in r and "point toes on every leg" in r for r in e.value.reasons)
    point_plan = dataclasses.replace(bar_plan, robot=point_robot)
    with pytest.raises(PlanRejected) as e:
        check_plan_for_execution(point_plan, bar_robot, servo_map)
    assert any("made for other toes" in r for r in e.value.reasons)
    check_plan_for_execution(bar_plan, bar_robot, servo_map)


def test_the_gate_lets_through_what_a_bar_gives_passively_and_refuses_more(bar_plan):
    """The bars are passive: a contact torque within (L/2)·f_n runs (its J_w^T tau goes into the VJM
    goals); beyond it, about the bar's own axis, or on a point toe, the gate refuses it, by more
    than the executor config's contact_torque.tolerance_nm."""
    from drivers.servo_map import load_servo_map
    from silvia.execution import PlanRejected, check_plan_for_execution
    from silvia.execution.config import load_executor_config

    bar_robot = load_robot("silvia-bar-toes")
    servo_map = load_servo_map(bundled_robot_path("silvia-bar-toes"))
    tol = load_executor_config().contact_torque.tolerance_nm
    assert tol == 0.05
    fn = float(bar_plan.rounds[1].legs["LM"].f[2])
    cap = 0.5 * bar_robot.toe_contact.bar.length * fn          # about y, across LM's bar (along x)

    def gate_reasons(plan, **kw):
        try:
            check_plan_for_execution(plan, bar_robot, servo_map, **kw)
        except PlanRejected as e:
            return [r for r in e.reasons if not r.startswith("silvia verify")]
        return []

    # within the bar: the gate's own check passes (this plan is then out of moment balance: verify says so)
    assert gate_reasons(_with_tau(bar_plan, 1, "LM", [0.0, 0.9 * cap, 0.0])) == []
    over = gate_reasons(_with_tau(bar_plan, 1, "LM", [0.0, cap + 0.03, 0.0]), contact_torque_tol_nm=0.01)
    assert len(over) == 1 and "round 1 LM" in over[0] and "cannot give passively" in over[0] and "(L/2)·f_n" in over[0]
    assert gate_reasons(_with_tau(bar_plan, 1, "LM", [0.0, cap + 0.03, 0.0]), contact_torque_tol_nm=tol) == []
    roll = gate_reasons(_with_tau(bar_plan, 1, "LM", [0.5, 0.0, 0.0]))
    assert len(roll) == 1 and "own axis" in roll[0]
    point = gate_reasons(_with_tau(bar_plan, 0, "LF", [0.0, 0.1, 0.0]))
    assert len(point) == 1 and "round 0 LF" in point[0] and "point toe" in point[0]


def test_point_toes_build_the_same_problem_and_files_as_before(tmp_path):
    """No bar variable, no bar row and no tau_c key for a point-toe robot (plans stay as they were)."""
    from planner.export import plan_from_candidate
    from planner.fixed import plan_sequence
    from planner.problem import build_problem

    sc = load_scenario("parallel-wall")
    p = build_problem(sc)
    assert "D" not in p.var.index and not [g for g in p.groups if g.name.startswith("bar_")]
    bar = build_problem(scenario_from_dict(_bar_scenario(), load_robot("silvia-bar-toes")))
    assert {g.name for g in bar.groups} - {g.name for g in p.groups} == {"bar_friction", "bar_flat"}
    from silvia.plan import write_plan

    res = plan_sequence(sc, CORNERS_FIRST)
    path = write_plan(plan_from_candidate(sc, res, res.best), tmp_path / "point.yaml")
    data = yaml.safe_load(path.read_text())
    assert not any("tau_c" in lr for r in data["rounds"] for lr in r["legs"].values())


@pytest.mark.slow
def test_the_free_planner_with_bar_toes_recommends_a_safe_two_support_round():
    """`silvia plan parallel-wall-bar-toes` (6 starts here): the safe plans it keeps include one with a
    round on two bars whose margin keeps the robot's limit; every kept plan verifies."""
    from planner.select import select_candidates
    from planner.solve import plan_transition

    sc = load_scenario("parallel-wall-bar-toes")
    sc = dataclasses.replace(sc, planner=dataclasses.replace(sc.planner, starts=6))
    sel = select_candidates(sc, plan_transition(sc))
    assert sel.best is not None
    safe = sel.ranked
    two = [r for r in safe if any(sum(lr.state == "stance" for lr in rnd.legs.values()) == 2 for rnd in r.plan.rounds)]
    assert two, [r.candidate.sequence.name for r in safe]
    assert all(r.min_margin >= 0.1 - 1e-9 for r in safe)


def test_the_exact_bar_check_accepts_what_two_ends_in_their_cones_carry_and_refuses_more():
    """Random end forces inside the exact cone (mu 0.8) on a wall: their sum and moment pass
    check_bar_contact; the same with the moment across the bar 30 % beyond (L/2)·f_n does not."""
    from silvia.bartoe import bar_frame, check_bar_contact
    from silvia.robot import BarToe

    n = np.array([0.0, -1.0, 0.0])
    t1 = np.array([1.0, 0.0, 0.0])
    rot = np.column_stack([t1, np.cross(n, t1), n])
    bar = BarToe(0.1, (0.0, 1.0, 0.0), 0.1, ("LM",))
    rng = np.random.default_rng(7)
    for _ in range(25):
        axis = rot @ np.array([np.cos(th := rng.uniform(0, np.pi)), np.sin(th), np.tan(rng.uniform(-0.09, 0.09))])
        frame = bar_frame(axis / np.linalg.norm(axis), n)
        ends = []
        for _ in range(2):
            fn = rng.uniform(0.0, 40.0)
            ang, r = rng.uniform(0, 2 * np.pi), 0.8 * fn * np.sqrt(rng.uniform(0, 1))
            ends.append(rot @ np.array([r * np.cos(ang), r * np.sin(ang), fn]))
        f = ends[0] + ends[1]
        tau = np.cross(0.05 * frame.axis, ends[0] - ends[1])
        assert check_bar_contact(f, tau, frame, bar, rot, 0.8, torque_tol=1e-6, force_tol=1e-6) == [], (f, tau)
        fn_tot = float(np.dot(f, n))
        over = tau + (1.3 * 0.05 * fn_tot - float(np.dot(tau, frame.across))) * frame.across
        bad = check_bar_contact(f, over, frame, bar, rot, 0.8, torque_tol=1e-6, force_tol=1e-6)
        assert [c.check for c in bad] == ["contact torque"] and "(L/2)·f_n" in bad[0].detail
    tilted = bar_frame(rot @ np.array([1.0, 0.0, 0.2]) / np.hypot(1.0, 0.2), n)  # 11.3° > max_tilt 5.7°
    assert [c.check for c in check_bar_contact(rot @ [0, 0, 10.0], np.zeros(3), tilted, bar, rot, 0.8,
                                               torque_tol=1e-6, force_tol=1e-6)] == ["bar tilt"]
