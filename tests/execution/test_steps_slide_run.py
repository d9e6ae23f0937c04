"""The parallel wall with steps (issue 10): the planner's 3-1-2-2 (LF and LR onto the bricks in
round 1, LM to the wall, then LF and LR from the bricks to the wall, then RF and RR) executed on
the emulated robot in lockstep. The plan is stored (data/, the plan `silvia plan
parallel-wall-steps --rounds 4` wrote on main 1364ed9) so the run costs seconds.

Before the body's slide model solved Coulomb's law with the body (docs/sim.md, "Friction"), round
3 reported a slip fall: "LF's toe slid 20.1 mm along brick_front_top" as LF unloaded on its brick
(a slide that went along its own friction left where it went, step after step)."""

from __future__ import annotations

from pathlib import Path

import pytest

from silvia.plan import load_plan
from tests.execution.conftest import assert_completed_without_a_fall, assert_toes_where_the_last_round_put_them, run_stack

PLAN = Path(__file__).parent / "data" / "parallel_wall_steps_3122.plan.yaml"


@pytest.fixture(scope="module")
def steps_run(tmp_path_factory):
    plan = load_plan(PLAN)
    return plan, run_stack(plan, tmp_path=tmp_path_factory.mktemp("steps"), hold_after_s=0.5)


def test_the_steps_3122_executes_without_a_fall_and_ends_where_the_plan_put_the_toes(steps_run):
    plan, run = steps_run
    assert plan.sequence == "3-1-2-2"
    assert_completed_without_a_fall(run, 4)
    end = run.states["after hold"]
    assert_toes_where_the_last_round_put_them(plan, end, tol_m=0.002)
    for leg, lr in plan.rounds[-1].legs.items():
        if lr.state != "swing":
            assert end.surfaces[leg] == lr.surface, (leg, end.surfaces[leg])


def test_the_brick_toes_hold_on_the_bricks_while_they_carry_the_robot(steps_run):
    """Rounds 2 (LF, LR on the bricks carrying the robot with RF, RR): the brick toes carry their
    planned load and slide less than a millimetre while they do."""
    plan, run = steps_run
    st = run.states["round 2"]
    for leg in ("LF", "LR"):
        assert st.surfaces[leg].startswith("brick_") and st.slip_m[leg] < 0.001, (leg, st.surfaces[leg], st.slip_m[leg])
        assert st.forces[leg][2] > 10.0, (leg, st.forces[leg])
