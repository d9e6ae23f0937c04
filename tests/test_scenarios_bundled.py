"""The bundled scenarios of issue 10 (wall-to-ground, ground-walk, tube-to-platform): each loads, solves
with few starts, verifies with its support margins, and gives the sequence the paper reports; the
gait is read from the plan's rounds (which legs move, which carry load), never typed in."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from planner.select import select_candidates
from planner.solve import plan_transition
from silvia.cli import main
from silvia.plan import load_plan
from silvia.scenario import bundled_scenarios, load_scenario
from silvia.verify import verify_plan

TRIPODS = (frozenset({"LF", "LR", "RM"}), frozenset({"LM", "RF", "RR"}))


def moved_sets(plan) -> list[frozenset[str]]:
    """Per round 1..M: the legs whose toe moved more than the plan's move threshold."""
    thr = plan.parameters.move_threshold
    out = []
    for prev, cur in zip(plan.rounds, plan.rounds[1:]):
        out.append(frozenset(leg for leg in cur.legs if np.linalg.norm(cur.legs[leg].p - prev.legs[leg].p) > thr))
    return out


def loaded_sets(plan) -> list[frozenset[str]]:
    """Per round 0..M: the legs carrying load."""
    thr = 1e-3 * plan.robot.weight
    return [frozenset(leg for leg, lr in r.legs.items() if np.linalg.norm(lr.f) > thr) for r in plan.rounds]


@pytest.fixture(scope="module")
def walk_selection():
    """ground-walk searched from 8 starts (the tripod and the 2-4 come from different ones), verified,
    measured and ranked as `silvia plan` does."""
    sc = load_scenario("ground-walk").with_settings(starts=8)
    return select_candidates(sc, plan_transition(sc, workers=2))


@pytest.fixture(scope="module")
def plans(walk_selection, tmp_path_factory):
    """`silvia plan NAME --starts 6` for the scenarios whose recommended plan the tests read."""
    d = tmp_path_factory.mktemp("bundled")
    out = {}
    for name in ("wall-to-ground",):
        path = d / f"{name}.yaml"
        assert main(["plan", name, "--starts", "6", "-o", str(path), "--quiet"]) == 0, name
        out[name] = load_plan(path)
    out["ground-walk"] = walk_selection.best.plan
    return out


def test_the_issue_10_scenarios_are_bundled_and_load():
    names = bundled_scenarios()
    for name in ("parallel-wall", "wall-to-ground", "ground-walk", "tube-to-platform"):
        assert name in names
        sc = load_scenario(name)
        assert sc.name == name and sc.planner.rounds >= 1


@pytest.mark.parametrize("name", ["wall-to-ground", "ground-walk"])
def test_recommended_plan_verifies_and_is_safe(plans, name):
    plan = plans[name]
    assert verify_plan(plan) == []
    limit = plan.robot.toe_contact.min_margin
    assert all(r.margin is not None and r.margin >= limit for r in plan.rounds), [r.margin for r in plan.rounds]


def test_wall_to_ground_is_the_parallel_wall_tripod_reversed(plans):
    """The paper: reversing the ground-to-wall sequence works. Parallel-wall's recommended tripod
    lifts one tripod onto the walls, then the other; down from the walls, the tripod that landed last
    (unloaded on the wall) lifts first, and each round keeps three supports."""
    plan = plans["wall-to-ground"]
    moved = moved_sets(plan)
    assert len(moved) == 2 and set(moved) == set(TRIPODS)
    loaded = loaded_sets(plan)
    assert len(loaded[1]) == 3 and loaded[1] == moved[1]     # on the walls, the other tripod holds
    surf = {s.name: s for s in plan.surfaces}
    for leg in moved[0]:                                     # the first to move step from a wall to the ground
        assert abs(surf[plan.rounds[0].legs[leg].surface].normal[2]) < 0.1
        assert plan.rounds[1].legs[leg].p[2] == pytest.approx(0.0, abs=1e-4)


def test_ground_walk_recommends_the_tripod_gait(plans):
    plan = plans["ground-walk"]
    moved, loaded = moved_sets(plan), loaded_sets(plan)
    assert set(moved) == set(TRIPODS), moved                 # 3-3: one tripod, then the other
    legs = frozenset(plan.robot.leg_names)
    assert loaded[1] == legs - moved[0] and loaded[2] == legs - moved[1]   # the standing tripod holds the body
    assert plan.rounds[-1].com[0] == pytest.approx(0.15, abs=1e-6)   # the body came along (goal.com)


def test_ground_walk_finds_the_2_4_gait_from_other_starts_and_flags_it(walk_selection):
    """The paper: from other initial guesses the planner converges to the repeated 2-4 gait (the
    middles, then the four corners). It stands on two legs in its second round: margin 0, not
    recommended, listed with the command that writes it."""
    sel = walk_selection
    assert sel.status == "solved" and set(moved_sets(sel.best.plan)) == set(TRIPODS)
    middles, corners = frozenset({"LM", "RM"}), frozenset({"LF", "LR", "RF", "RR"})
    two_four = [r for r in sel.below if moved_sets(r.plan) == [middles, corners]]
    assert two_four, [moved_sets(r.plan) for r in sel.below]
    assert two_four[0].margins[2] == pytest.approx(0.0, abs=1e-6)
    assert loaded_sets(two_four[0].plan)[2] == middles


def test_tube_to_platform_surfaces_are_a_ring_of_facets_and_bounded_platform_patches():
    sc = load_scenario("tube-to-platform")
    walls = [s for s in sc.surfaces if s.name.startswith("wall_")]
    platform = [s for s in sc.surfaces if s.name.startswith("platform")]
    assert len(walls) == 12 and platform and all(s.bounds is not None for s in walls + platform)
    for s in walls:                                          # inward normals, horizontal
        o, n = np.asarray(s.origin), np.asarray(s.normal)
        assert abs(n[2]) < 1e-9 and float(o[:2] @ n[:2]) < 0
    for leg, fs in sc.initial_feet.items():
        assert fs.surface.startswith("wall_")
        assert sc.goal_feet[leg].surface.startswith("platform")
        # a goal toe stands outside the tube's hole, on the platform around the rim
        assert np.hypot(*sc.goal_feet[leg].p[:2]) > max(np.hypot(*np.asarray(v)[:2]) for s in walls for v in s.bounds)


@pytest.fixture(scope="module")
def tube_tripod(tmp_path_factory):
    """The tube's tripod with its contacts imposed (one smooth solve: fast); the free search is the
    slow test below; the file is shared with tests/execution/test_scenarios_run.py: tests/shared_solves.py)."""
    from tests.shared_solves import plan_file

    return load_plan(plan_file(tmp_path_factory.mktemp("tube"), "tube-to-platform", "--sequence", "LF LR RM / LM RF RR"))


def test_tube_tripod_climbs_out_verified_and_safe(tube_tripod):
    plan = tube_tripod
    assert verify_plan(plan) == []
    assert min(r.margin for r in plan.rounds) >= plan.robot.toe_contact.min_margin
    loaded = loaded_sets(plan)
    surf = {s.name: s for s in plan.surfaces}
    # round 1: braced in the tube on the other tripod; round 2: standing on the platform
    assert all(plan.rounds[1].legs[leg].surface.startswith("wall_") for leg in loaded[1])
    assert all(plan.rounds[2].legs[leg].surface.startswith("platform") for leg in loaded[2])
    for leg in loaded[2]:
        assert surf[plan.rounds[2].legs[leg].surface].contains(plan.rounds[2].legs[leg].p)


@pytest.mark.slow
def test_tube_free_search_recommends_the_tripod(tmp_path):
    path = tmp_path / "tube.yaml"
    assert main(["plan", "tube-to-platform", "--starts", "4", "-o", str(path), "--quiet"]) == 0
    plan = load_plan(path)
    assert set(moved_sets(plan)) == set(TRIPODS) and verify_plan(plan) == []


def test_a_bounded_surface_is_in_reach_by_its_polygon_not_its_plane():
    """A tube facet across the tube lies on a plane close to every toe, but its polygon is out of
    the foot step limit: it gets no force variables (the tube's contact table was 54 per round)."""
    from planner.problem import contact_table

    sc = load_scenario("tube-to-platform")
    table = contact_table(sc, sc.planner)
    names = [s.name for s in sc.surfaces]
    lm = sc.robot.leg_names.index("LM")
    reach = {names[s] for s in table[1][lm]}
    assert "wall_03" in reach and "platform_left" in reach       # its own facet, the platform beside it
    assert not reach & {"wall_08", "wall_09", "wall_10", "platform_right"}   # the far side of the tube
    assert sum(len(a) for a in table[1]) < 30


@pytest.fixture(scope="module")
def walk4_selection():
    """ground-walk-tripod (two cycles, M = 4, 0.30 m) searched from 8 starts, selected as `silvia plan` does
    (the search is shared with tests/execution/test_scenarios_run.py: tests/shared_solves.py)."""
    from tests.shared_solves import search

    return search("ground-walk-tripod", starts=8).selection


def test_two_cycles_give_the_repeated_tripod_gait(walk4_selection):
    """Two cycles (M = 4, 0.30 m, toe step limit 0.2 m: every leg steps twice): the recommended plan
    is the repeated 3-3 tripod, the two tripods taking turns as the moving and the standing set, and
    every safe plan keeps three supports in each round."""
    sel = walk4_selection
    assert sel.status == "solved" and sel.ranked
    best = sel.best.plan
    legs = frozenset(best.robot.leg_names)
    moved = moved_sets(best)
    assert len(moved) == 4 and all(m in TRIPODS for m in moved), moved
    assert all(a == legs - b for a, b in zip(moved, moved[1:])), moved        # 3-3-3-3, alternating
    assert loaded_sets(best)[1:] == [legs - m for m in moved]                  # the other tripod stands
    for r in sel.ranked:
        assert verify_plan(r.plan) == [] and min(r.margins) >= sel.limit
        assert all(len(s) == 3 for s in loaded_sets(r.plan)[1:])
    assert best.rounds[-1].com[0] == pytest.approx(0.30, abs=1e-6)


def test_two_cycles_find_the_repeated_2_4_gait_and_flag_it(walk4_selection):
    """From other starts, the repeated 2-4 (the middles, then the corners, twice): margin 0 in the
    rounds on the middles alone, so it is listed below the limit, not recommended."""
    middles, corners = frozenset({"LM", "RM"}), frozenset({"LF", "LR", "RF", "RR"})
    two_four = [r for r in walk4_selection.below if moved_sets(r.plan) == [middles, corners] * 2]
    assert two_four, [moved_sets(r.plan) for r in walk4_selection.below]
    assert two_four[0].margins[2] == pytest.approx(0.0, abs=1e-6) and two_four[0].margins[4] == pytest.approx(0.0, abs=1e-6)


def test_two_four_gait_is_safe_with_bar_toes_on_the_middle_legs():
    """With bar toes on LM and RM (silvia-bar-toes), the 2-4 gait's round on the middles alone
    resists the tip about their line: margin above the robot's limit, so it is recommendable. With
    point toes the same round has margin 0 (test above)."""
    sc = load_scenario("ground-walk-bar-toes").with_settings(starts=8)
    sel = select_candidates(sc, plan_transition(sc, workers=2))
    assert sel.status == "solved"
    middles, corners = frozenset({"LM", "RM"}), frozenset({"LF", "LR", "RF", "RR"})
    two_four = [r for r in sel.ranked if moved_sets(r.plan) == [middles, corners]]
    assert two_four, [moved_sets(r.plan) for r in sel.ranked]
    r = two_four[0]
    assert verify_plan(r.plan) == [] and loaded_sets(r.plan)[2] == middles
    assert r.margins[2] >= r.plan.robot.toe_contact.min_margin > 0
