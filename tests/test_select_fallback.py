"""The selection's fallback (planner.select): imposed sequences when the free search found no safe plan,
at M >= 3 with switchability too."""

from __future__ import annotations

import numpy as np

from planner.screen import load_pattern
from planner.select import select_candidates, supported_sequences
from planner.solve import plan_transition
from silvia.scenario import load_scenario
from silvia.verify import verify_plan


def test_three_round_candidates_keep_switchability_and_three_supports():
    """With switchability no leg is loaded in two consecutive rounds from round 1 on, so with six legs
    and three supports the loaded sets alternate X / X' / X: X moves in round 2, X' in rounds 1 and 3.
    Only 1-3-2 and 2-3-1 sequences can do that; each candidate's alternating loads (what the
    fixed-sequence solve imposes) keep three supports and switchability in every round."""
    sc = load_scenario("parallel-wall").with_settings(rounds=3)
    legs = list(sc.robot.leg_names)
    cands = supported_sequences(sc, 3)
    assert cands and cands[0][0] > 0.1  # the best one is worth a solve (it must beat the margin limit)
    for _, lifted in cands:
        assert sorted(len(r) for r in lifted) == [1, 2, 3] and len(lifted[1]) == 3
        mr = np.array([next(j for j, r in enumerate(lifted, 1) if leg in r) for leg in legs])
        loaded = load_pattern(mr, 3, alternate=True)
        assert (loaded[1:].sum(axis=1) >= 3).all()
        assert not (loaded[1:-1] & loaded[2:]).any()  # rounds (1, 2), (2, 3): switchability
        assert not (loaded & (np.arange(4)[:, None] == mr[None])).any()  # no load in its move round
    # every such sequence is listed: X any 3 of the 6 legs (20 ways), X' split over rounds 1 and 3 (6 ways)
    assert len({tuple(map(frozenset, lifted)) for _, lifted in cands}) == len(cands) == 20 * 6


def test_no_move_once_candidates_when_a_leg_must_step_twice():
    """parallel-wall-steps: LF and LR are 0.25 m from their goals at a 0.2 m step, so no sequence that
    moves each leg once is admissible; the fallback solves none of them."""
    assert supported_sequences(load_scenario("parallel-wall-steps"), 3) == []


def test_the_fallback_finds_a_safe_three_round_plan_the_search_missed():
    """One start at M = 3 converges to a 2-4 whose round 2 stands on two legs (margin 0). The
    fallback then imposes the best-scored switchable sequence and finds a safe plan that verifies,
    switchability included (silvia.verify checks it)."""
    sc = load_scenario("parallel-wall").with_settings(rounds=3, starts=1)
    res = plan_transition(sc, workers=1, diagnose=False)
    sel = select_candidates(sc, res)
    assert sel.status == "solved" and sel.fallback, sel.fallback  # the search alone had no safe plan
    assert sel.below and all(r.min_margin < sel.limit for r in sel.below)
    best = sel.best
    assert sel.fallback[-1].endswith(f"least margin {best.min_margin:.3f}")  # the imposed solve that succeeded
    assert best.min_margin >= sel.limit and verify_plan(best.plan) == []
    assert best.plan.parameters.switchability
    stance = np.array([[r.legs[leg].state == "stance" for leg in sc.robot.leg_names] for r in best.plan.rounds])
    assert not (stance[1:-1] & stance[2:]).any()
