"""The parallel wall with an incline (issue 10): toes pinned on a sloped patch, the stone-routed
presolve of the free search, and a plan that turns the body towards the incline and verifies."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from planner.export import plan_from_candidate
from planner.homotopy import solve_start
from planner.pinned import TOUCH_TOL, pinned_toe_rows
from planner.problem import ProblemStructure, build_problem
from planner.results import PlanResult, to_candidate
from planner.stepped import solve_stepping_sequence, solve_stone_routed, stepping_sequence_bounds, stone_routed_moves
from planner.guess import start_move_rounds
from silvia.plan import load_plan, write_plan
from silvia.scenario import load_scenario
from silvia.verify import verify_plan

S333 = [["LF", "LR", "RM"], ["LM", "RF", "RR"], ["LF", "LR", "RM"]]


@pytest.fixture(scope="module")
def incline():
    sc = load_scenario("parallel-wall-incline")
    pr = build_problem(sc)
    return sc, pr


def _moves(seq):
    out: dict[str, list[int]] = {}
    for j, legs in enumerate(seq, start=1):
        for leg in legs:
            out.setdefault(leg, []).append(j)
    return out


def test_pinned_toes_on_the_incline_lose_their_degenerate_rows(incline):
    """With LF and LR pinned on their stepping stones on the slope, their side rows (-F_n·d <= 0,
    d ~ 1e-17 by round-off) are dropped and their obstacle toe rows get the touching tolerance;
    a toe pinned on the flat ground keeps its rows as they were."""
    sc, pr = incline
    lbx, ubx, lbg, ubg = stepping_sequence_bounds(pr, sc.planner, _moves(S333))
    lo, hi = pinned_toe_rows(pr, lbx, ubx, lbg, ubg)
    side = pr.group("contact_region")
    obst = pr.group("obstacle")
    for leg in ("LF", "LR"):
        r = next(k for k, row in enumerate(side.rows) if row == (2, leg, "incline side"))
        assert ubg[side.start + r] == 0.0 and hi[side.start + r] == np.inf
        r = next(k for k, row in enumerate(obst.rows) if row == (2, leg, "wedge: toe outside"))
        assert lbg[obst.start + r] == 0.0 and lo[obst.start + r] == pytest.approx(-TOUCH_TOL)
    # LM stands on the ground in round 1, 1 cm beside the wedge: its toe row is untouched
    r = next(k for k, row in enumerate(obst.rows) if row == (1, "LM", "wedge: toe outside"))
    assert lo[obst.start + r] == lbg[obst.start + r] == 0.0
    changed = np.nonzero((lo != lbg) | (hi != ubg))[0]
    rows = {next((g.name,) + g.rows[k - g.start] for g in pr.groups if g.start <= k < g.stop) for k in changed}
    # side rows: every pinned toe on or above the plane (implied); toe rows: only the touching toes
    assert rows == {("contact_region", j, leg, "incline side") for j in (1, 2) for leg in ("LF", "LM", "LR")} | {
        ("obstacle", j, leg, "wedge: toe outside") for j in (1, 2) for leg in ("LF", "LR")}


@pytest.mark.parametrize("l2, rot", [(0.0, 1.0), (1.0, 0.1)], ids=["paper-cost", "incline-cost"])
def test_imposed_incline_333_solves_under_both_costs(l2, rot):
    """The imposed 3-3-3 (LF, LR on the incline in between) solves cleanly with and without the L2
    force cost; without planner.pinned the paper's cost ran into IPOPT's 500-iteration cap."""
    sc0 = load_scenario("parallel-wall-incline")
    w = dataclasses.replace(sc0.planner.weights, force_l2=l2, rotation_step=rot)
    sc = sc0.with_settings(rounds=3, starts=1, weights=w)
    pr = build_problem(sc)
    res = solve_stepping_sequence(pr, sc.planner, S333, retries=0)
    assert res.success and res.status == "Solve_Succeeded", res.status
    assert res.iterations < 200


def _first_routable_start(pr, settings) -> int:
    """The first start whose guessed sequence, routed through the stones, presolves (a smooth
    solve of at most 100 iterations; the others leave their start the raw guess)."""
    for k in range(1, settings.starts):
        mr = start_move_rounds(pr, settings, k)
        assert stone_routed_moves(pr, settings, mr) is not None  # LF and LR need a stone: every start is routed
        if solve_stone_routed(pr, settings, mr, k).success:
            return k
    raise AssertionError("no start's routed sequence presolves")


def test_a_free_start_on_the_incline_gives_a_verified_plan_that_rolls_towards_it(incline, tmp_path):
    """One start of the free search (its guess routed through the stones and presolved, then the
    homotopy): a plan that passes verify from its file, keeps the support margin, lands LF and LR
    on the incline, and rolls the body left side up (towards the incline) by the last round."""
    sc, pr = incline
    s = sc.planner
    k = _first_routable_start(pr, s)
    res = solve_start(pr, s, k)
    assert res.success, res.status
    cand = to_candidate(pr, s, res)
    result = PlanResult("solved", [cand], [res], s, ProblemStructure.from_settings(s), 0.0, 0.0)
    plan = load_plan(write_plan(plan_from_candidate(sc, result, cand), tmp_path / "incline.yaml"))
    assert not verify_plan(plan)
    assert min(r.margin for r in plan.rounds) >= plan.parameters.min_margin > 0
    on_incline = {leg for r in plan.rounds for leg, lr in r.legs.items() if lr.state == "stance" and lr.surface == "incline"}
    assert on_incline == {"LF", "LR"}
    roll = [float(r.rpy[0]) for r in plan.rounds]
    assert roll[0] == 0.0 and roll[-1] > np.radians(0.5)
