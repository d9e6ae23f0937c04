"""The transition planner: problem structure, constraint families, and the paper's behaviour.

Solves are shared through module fixtures; thresholds come from fixed-sequence feasibility
(planner.fixed) and from the free multi-start planner, never from tuned weights.
"""

import copy
import dataclasses

import numpy as np
import pytest

from planner.fixed import solve_fixed_sequence
from planner.problem import ProblemStructure, build_problem
from planner.solve import plan_transition
from planner.export import plan_from_candidate
from planner.select import select_candidates
from silvia.margin import round_margin
from silvia.scenario import load_scenario
from silvia.verify import verify_plan

TRIPOD = ({"LF", "LR", "RM"}, {"LM", "RF", "RR"})
CORNERS_FIRST = [["LF", "LR", "RF", "RR"], ["LM", "RM"]]
MIDDLES_FIRST = [["LM", "RM"], ["LF", "LR", "RF", "RR"]]


def lifted_sets(cand):
    return tuple(set(x) for x in cand.sequence.lifted)


def is_tripod(cand):
    s = lifted_sets(cand)
    return len(s) == 2 and (s == TRIPOD or s == TRIPOD[::-1])


@pytest.fixture(scope="module")
def scenario():
    return load_scenario("parallel-wall")


@pytest.fixture(scope="module")
def nominal(scenario):
    return plan_transition(scenario)


@pytest.fixture(scope="module")
def problem(scenario):
    return build_problem(scenario)


# -- the built problem, without solving ------------------------------------------------------------
def test_built_problem_has_the_constraint_families(scenario):
    pr = build_problem(scenario)
    names = {g.name for g in pr.groups}
    assert {"equilibrium_force", "equilibrium_moment", "kinematics", "non_penetration",
            "friction", "torque", "step_body", "step_rotation", "step_foot"} <= names
    # the penalty homotopy (default) has the complementarity products in its cost, not as rows
    assert not {"complementarity", "no_slip", "switchability"} & names
    M, N = pr.M, pr.N
    assert pr.group("equilibrium_force").stop - pr.group("equilibrium_force").start == 3 * (M + 1)
    assert pr.var.index["q"].shape == (M + 1, N, 3)
    # forces only where a foot can touch: round 0 on the surface it stands on, the last round on
    # the goal's wall, in between the ground or its own side's wall (the other is out of step reach)
    names_s = [x.name for x in pr.surfaces]
    assert pr.contacts[0][pr.legs.index("LF")] == (names_s.index("ground"),)
    assert pr.contacts[M][pr.legs.index("RM")] == (names_s.index("right_wall"),)
    assert set(pr.contacts[1][pr.legs.index("LR")]) == {names_s.index("ground"), names_s.index("left_wall")}
    lbx, ubx = pr.bounds(scenario.planner)[:2]
    F = pr.var.index["F"]
    assert np.all(ubx[F[1, pr.legs.index("LR"), names_s.index("right_wall")]] == 0.0)

    sch = scenario.with_settings(complementarity=scenario.planner.complementarity.__class__("scholtes", 1.0, 1e-8, 0.1, 1e-6))
    prs = build_problem(sch)
    assert {"complementarity", "no_slip", "switchability"} <= {g.name for g in prs.groups}
    assert prs.group("switchability").stop - prs.group("switchability").start == N * (M - 1)

    off = build_problem(scenario, ProblemStructure(2, False, "bound", "sphere", "norm"))
    names_off = {g.name for g in off.groups}
    assert "switchability" not in names_off and "torque" not in names_off
    assert {"force_bound", "reach_sphere"} <= names_off and "q" not in off.var.index
    # the common sphere's row is |toe - hip|^2 with the core's hip (silvia.leg_reach.hip_world):
    # one formula with a leg's own sphere (planner.leg_reach.sphere_rows)
    from silvia.leg_reach import hip_world

    grp, ix = off.group("reach_sphere"), off.var.index
    k = grp.start + next(k for k, (j, leg, _) in enumerate(grp.rows) if (j, leg) == (2, "RM"))
    com, rpy, toe = np.array([0.02, -0.03, 0.25]), np.array([0.05, -0.1, 0.3]), np.array([0.1, -0.4, 0.05])
    x = np.zeros(off.var.n)
    x[ix["com"][1]], x[ix["rpy"][1]], x[ix["p"][1, off.legs.index("RM")]] = com, rpy, toe
    g = off.evaluate(x, off.parameters(scenario.planner, 1.0))["g"][k]
    assert g == pytest.approx(float(np.sum((toe - hip_world(off.robot, "RM", com, rpy)) ** 2)), rel=1e-12)


def test_limits_are_data_not_structure(problem, scenario):
    """Changing S_mu and S_tau changes parameters and bounds only: no rebuild."""
    a = scenario.planner
    b = scenario.with_settings(s_mu=2.0, s_tau=3.0).planner
    assert ProblemStructure.from_settings(a) == ProblemStructure.from_settings(b)
    tor = problem.group("torque")
    assert problem.bounds(a)[3][tor.start] == pytest.approx(27.0 / 1.8)
    assert problem.bounds(b)[3][tor.start] == pytest.approx(27.0 / 3.0)
    mu = problem.par.index["mu_eff"]
    assert problem.parameters(b, 1.0)[mu] == pytest.approx([0.5, 0.5, 0.5])


# -- each constraint family catches what it must ---------------------------------------------------
@pytest.fixture(scope="module")
def solved_point(problem, scenario):
    res = solve_fixed_sequence(problem, scenario.planner, [["LF", "LR", "RM"], ["LM", "RF", "RR"]])
    assert res.success, res.status
    return res.x


@pytest.fixture(scope="module")
def scholtes_problem(scenario):
    """The same variables with the Scholtes rows F·d <= sigma built (the penalty build has none)."""
    sch = scenario.planner.complementarity.__class__("scholtes", 1.0, 1e-8, 0.1, 1e-6)
    return build_problem(scenario.with_settings(complementarity=sch))


def _violated_groups(problem, scenario, x):
    lbx, ubx, lbg, ubg = problem.bounds(scenario.planner)
    P = problem.parameters(scenario.planner, 1e-6, 0.0)
    g = problem.evaluate(x, P)["g"]
    bad = (g < lbg - 1e-6) | (g > ubg + 1e-6)
    return {grp.name for grp in problem.groups if bad[grp.start:grp.stop].any()}


def test_scholtes_rows_hold_at_the_fixed_sequence_solution(scholtes_problem, scenario, solved_point):
    assert _violated_groups(scholtes_problem, scenario, solved_point) == set()
    assert scholtes_problem.max_complementarity(solved_point, scholtes_problem.parameters(scenario.planner, 1e-6)) < 1e-6


def test_solution_satisfies_every_family(problem, scenario, solved_point):
    assert _violated_groups(problem, scenario, solved_point) == set()


@pytest.mark.parametrize("perturb, family", [
    ("tangential", "friction"),
    ("scale_forces", "torque"),
    ("unbalance", "equilibrium_force"),
    ("move_loaded_foot", "no_slip"),
    ("foot_into_wall", "non_penetration"),
    ("load_far_foot", "complementarity"),
    ("jump_body", "step_body"),
])
def test_each_family_flags_its_violation(problem, scholtes_problem, scenario, solved_point, perturb, family):
    x = solved_point.copy()
    ix = problem.var.index
    legs, names = problem.legs, [s.name for s in problem.surfaces]
    F = ix["F"]
    ground, lwall = names.index("ground"), names.index("left_wall")
    if perturb == "tangential":  # round 1: RF stands on the ground; push sideways far beyond mu·f_n
        x[F[1, legs.index("RF"), ground, 0]] += 2.0
    elif perturb == "scale_forces":
        x[F[2]] *= 4.0
    elif perturb == "unbalance":
        x[F[1, legs.index("RR"), ground, 2]] += 0.2
    elif perturb == "move_loaded_foot":  # RR is loaded in round 1 and must not move from round 0
        x[ix["p"][0, legs.index("RR"), 0]] += 0.05
    elif perturb == "foot_into_wall":
        x[ix["p"][0, legs.index("LF"), 1]] = 0.65  # round 1: LF has moved to the left wall
    elif perturb == "load_far_foot":  # LM is on the ground in round 1: no force on the wall 0.1 m away
        x[F[1, legs.index("LM"), lwall, 2]] = 0.3
    elif perturb == "jump_body":
        x[ix["com"][0, 2]] += 0.5
    if family in ("no_slip", "complementarity"):  # rows of the Scholtes build; the penalty's products
        assert family in _violated_groups(scholtes_problem, scenario, x)
        assert problem.max_complementarity(x, problem.parameters(scenario.planner, 1.0, 1.0)) > 1e-3
    else:
        assert family in _violated_groups(problem, scenario, x)


# -- nominal case -----------------------------------------------------------------------------------
@pytest.mark.slow
def test_nominal_recommends_the_tripod_with_every_margin_above_the_robots(nominal, scenario):
    """`silvia plan parallel-wall`: the recommended plan is a 3-3 tripod, safe in every round; the cheaper
    4-2 and 2-4 stand on two legs in some round and are refused; nothing fails verification."""
    res = copy.copy(nominal)
    sel = select_candidates(scenario, res)
    assert sel.status == "solved" and sel.rejected == []
    assert is_tripod(sel.best.candidate), [c.candidate.sequence.lifted for c in sel.ranked]
    limit = scenario.robot.toe_contact.min_margin
    assert min(sel.best.margins) > limit and sel.limit == limit
    assert verify_plan(plan_from_candidate(scenario, res, sel.best.candidate)) == []
    assert all(r.min_margin >= limit for r in sel.ranked)
    assert any(lifted_sets(r.candidate) == tuple(set(x) for x in CORNERS_FIRST) for r in sel.below)
    assert all(r.min_margin < limit for r in sel.below)
    # the two tripods are mirror images: one entry
    assert len(sel.best.mirrors) == 1 and is_tripod(sel.best.mirrors[0])


@pytest.mark.slow
def test_min_margin_zero_still_finds_the_four_two_and_flags_it(nominal, scenario):
    s0 = scenario.with_settings(min_margin=0.0)
    res = copy.copy(nominal)
    res.settings = s0.planner
    sel = select_candidates(s0, res)
    assert sel.below == [] and is_tripod(sel.best.candidate)  # the safe plan still ranks first
    corners = [r for r in sel.ranked if lifted_sets(r.candidate) == tuple(set(x) for x in CORNERS_FIRST)]
    assert corners and corners[0].min_margin == 0.0 and corners[0].rounds_below(sel.robot_limit) == [1]
    for r in sel.ranked:
        assert verify_plan(plan_from_candidate(s0, res, r.candidate)) == []
        assert r.candidate.max_friction_use <= 1 + 1e-6 and r.candidate.max_torque_use <= 1 + 1e-6


@pytest.mark.slow
def test_nominal_candidates_are_distinct_and_sorted(nominal):
    costs = [c.cost for c in nominal.candidates]
    assert costs == sorted(costs)
    assert len({c.sequence.lifted for c in nominal.candidates}) == len(nominal.candidates)


@pytest.mark.slow
def test_rounds_on_two_legs_have_zero_margin_and_tripods_do_not(nominal, scenario):
    """The tipping flag and the support margin agree on every plan the search found."""
    seen_tripod = False
    for c in nominal.candidates:
        plan = plan_from_candidate(scenario, nominal, c)
        for j in range(1, len(plan.rounds)):
            m = round_margin(plan.robot, plan.surfaces, plan.rounds[j], plan.parameters.s_mu, plan.parameters.s_tau)
            if j in c.sequence.tipping_rounds():
                # zero to the LP's tolerance (HiGHS returned 2.7e-9 for one two-support round)
                assert m.margin < 1e-6, (c.sequence.lifted, j)
            elif is_tripod(c):
                seen_tripod = True
                assert m.margin > 0.2, (c.sequence.lifted, j, m)
    assert seen_tripod


@pytest.mark.slow
def test_same_inputs_and_seed_give_the_same_plan(scenario):
    s = scenario.with_settings(starts=2)
    a, b = plan_transition(s, workers=1), plan_transition(s, workers=2)
    assert [c.sequence.lifted for c in a.candidates] == [c.sequence.lifted for c in b.candidates]
    np.testing.assert_array_equal(a.best.p, b.best.p)
    np.testing.assert_array_equal(a.best.f, b.best.f)


# -- the paper's phase structure --------------------------------------------------------------------
@pytest.mark.slow
def test_raising_s_mu_leaves_only_four_corners_first(scenario, problem):
    slippery = scenario.with_settings(s_mu=5.5)
    assert not solve_fixed_sequence(problem, slippery.planner, [["LF", "LR", "RM"], ["LM", "RF", "RR"]]).success
    assert solve_fixed_sequence(problem, slippery.planner, CORNERS_FIRST).success
    res = plan_transition(slippery.with_settings(starts=8), diagnose=False)
    assert res.status == "solved"
    assert not any(is_tripod(c) for c in res.candidates)
    assert lifted_sets(res.best) == tuple(set(x) for x in CORNERS_FIRST)


@pytest.mark.slow
def test_lowering_s_tau_makes_middles_first_feasible(scenario, problem):
    weak = scenario.with_settings(s_tau=7.6)
    strong = scenario.with_settings(s_tau=6.8)
    assert not solve_fixed_sequence(problem, weak.planner, MIDDLES_FIRST).success
    assert solve_fixed_sequence(problem, strong.planner, MIDDLES_FIRST).success
    res = plan_transition(strong.with_settings(starts=8), diagnose=False)
    assert any(lifted_sets(c) == tuple(set(x) for x in MIDDLES_FIRST) for c in res.candidates)


@pytest.mark.slow
def test_without_switchability_four_support_sequences_exist(scenario):
    s = scenario.with_settings(rounds=3, switchability=False, min_support_legs=4, starts=6, min_margin=0.0)
    res = plan_transition(s, diagnose=False)
    assert res.status == "solved"
    for c in res.candidates:
        assert min(len(x) for x in c.sequence.loaded[1:]) >= 4
        assert verify_plan(plan_from_candidate(s, res, c)) == []
    # with switchability on, no three rounds can keep four loaded legs each (6 legs, disjoint pairs)
    on = plan_transition(s.with_settings(switchability=True, starts=2), diagnose=False)
    assert on.status == "infeasible"


@pytest.mark.slow
def test_bound_model_with_the_papers_constant_is_infeasible_for_torque(scenario):
    res = plan_transition(scenario.with_settings(torque_model="bound", starts=2))
    assert res.status == "infeasible"
    assert res.diagnosis.blocking == ["torque"]
    assert res.diagnosis.needs["torque"] > 1.0
    assert "force bound" in res.diagnosis.message


@pytest.mark.slow
def test_warm_start_from_other_limits_finds_the_same_best_plan(nominal, scenario):
    """Re-planning at S_tau 2.0 from the nominal result (what a sweep or the daemon does) reaches
    the cold run's best cost, with plans that pass exact verification."""
    s = scenario.with_settings(s_tau=2.0, starts=8)
    cold = plan_transition(s, diagnose=False)
    warm = plan_transition(s, diagnose=False, warm_start=nominal)
    assert warm.status == cold.status == "solved"
    # to the tie band (1e-4): the reported cost is exact and a split move no cheaper (it was 2e-3 when
    # the step smoothing paid eps per split move; measured now: the same 4-2 to 4e-8)
    assert warm.best.cost <= cold.best.cost + 1e-4
    plan = plan_from_candidate(s, warm, warm.best)
    assert verify_plan(dataclasses.replace(plan, parameters=dataclasses.replace(plan.parameters, min_margin=0.0))) == []
