"""The parallel wall with an incline (issue 10) executed on the emulated robot (lockstep): the
planner's 2-3-3 (LF, LR on the incline in between). The plan is stored (data/; written by
``silvia plan parallel-wall-incline``, ~65 s to solve) so the run costs seconds.

Before the fix the body reported a slip fall in round 3's lift: the unloading incline toes crept
downhill along their own friction (a rejected slide left where it went), their legs wound up,
and a 20 mm slide of a toe at < 1 N ended the run (docs/sim.md, "Light toes")."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from silvia.plan import load_plan
from tests.execution.conftest import run_stack

PLAN = Path(__file__).parent / "data" / "parallel_wall_incline_233.plan.yaml"


@pytest.fixture(scope="module")
def incline_run(tmp_path_factory):
    plan = load_plan(PLAN)
    return plan, run_stack(plan, tmp_path=tmp_path_factory.mktemp("incline"), hold_after_s=0.5)


def test_the_incline_233_executes_without_a_fall_and_ends_on_the_walls(incline_run):
    plan, run = incline_run
    assert plan.sequence == "2-3-3"
    for label, st in run.states.items():
        assert st.fall is None, f"the robot fell during {label}: {st.fall}"
    assert run.result.completed and [r.index for r in run.result.rounds] == [1, 2, 3]
    end = run.states["after hold"]
    for leg, lr in plan.rounds[-1].legs.items():          # every toe on its wall where the plan put it
        assert end.surfaces[leg] in ("left_wall", "right_wall"), (leg, end.surfaces[leg])
        assert np.linalg.norm(np.asarray(end.toes[leg]) - lr.p) < 0.002, leg
    for rep in run.result.rounds:                          # the loaded legs carry the load commanded (plan + press)
        for leg, fp in rep.commanded_forces.items():
            fp = np.asarray(fp)
            if np.linalg.norm(rep.planned_forces[leg]) > 1.0:
                assert np.linalg.norm(np.asarray(rep.reached_forces[leg]) - fp) < 0.10 * np.linalg.norm(fp), leg


def test_the_incline_toes_stand_on_the_incline_in_round_2(incline_run):
    """Round 2 stands on LF, LR (incline) and RM (ground): the incline toes carry their planned load
    there without sliding off the slope."""
    plan, run = incline_run
    st = run.states["round 2"]
    for leg in ("LF", "LR"):
        assert st.surfaces[leg] == "incline" and st.slip_m[leg] < 0.002, (leg, st.slip_m[leg])
