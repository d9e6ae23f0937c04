"""`silvia plan --sequence` with a repeated cycle: a leg may move more than once when the sequence
repeats a cycle that moves every leg once (each move covers 1/k of its way), e.g. the two gait
cycles of ground-walk-tripod; any other double move is refused saying what is allowed."""

from __future__ import annotations

import numpy as np
import pytest

from planner.fixed import base_cycle, parse_sequence, plan_sequence
from silvia.scenario import load_scenario
from silvia.verify import verify_plan

TWO_CYCLES = "LF LR RM / LM RF RR / LF LR RM / LM RF RR"


def test_base_cycle_finds_the_repeat():
    lifted = [["LF", "LR", "RM"], ["LM", "RF", "RR"]]
    assert base_cycle(lifted * 2) == (lifted, 2)
    assert base_cycle(lifted) == (lifted, 1)
    assert base_cycle([["LF"], ["LR"], ["LF"]])[1] == 1   # not a repeat: LF twice in one "cycle"


def test_two_gait_cycles_are_imposed_and_verify():
    from planner.export import plan_from_candidate

    sc = load_scenario("ground-walk-tripod")
    lifted = parse_sequence(TWO_CYCLES, sc.robot.leg_names)
    res = plan_sequence(sc, lifted)
    assert res.best is not None, res.diagnosis
    plan = plan_from_candidate(sc, res, res.best)
    assert plan.sequence == "3-3-3-3" and verify_plan(plan) == []
    assert min(r.margin for r in plan.rounds) >= plan.parameters.min_margin
    for leg in sc.robot.leg_names:   # half way after the first cycle, on the ground
        half = 0.5 * (np.asarray(sc.initial_feet[leg].p) + np.asarray(sc.goal_feet[leg].p))
        np.testing.assert_allclose(plan.rounds[2].legs[leg].p, half, atol=1e-6)


def test_a_double_move_that_is_not_a_repeated_cycle_is_refused():
    with pytest.raises(ValueError, match="moves twice: \\['LF', 'LR'\\].*repeat such a cycle"):
        parse_sequence("LF LR RM / LM RF RR / LF LR", load_scenario("ground-walk-tripod").robot.leg_names)
