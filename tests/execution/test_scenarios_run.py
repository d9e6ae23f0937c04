"""A bundled scenario other than the parallel wall, executed end to end on the emulated servos with
the simulated robot body (lockstep): the ground-walk tripod cycle. A run that ends in a fall fails."""

from __future__ import annotations

import numpy as np
import pytest

from tests.execution.conftest import (assert_completed_without_a_fall, assert_planned_loads_reached,
                                      assert_toes_where_the_last_round_put_them, plan_scenario, run_stack)


@pytest.fixture(scope="module")
def walk_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("walk")
    plan = plan_scenario(d, "ground-walk", "--sequence", "LF LR RM / LM RF RR")
    return plan, run_stack(plan, tmp_path=d)


def test_ground_walk_cycle_executes_without_a_fall(walk_run):
    plan, run = walk_run
    assert_completed_without_a_fall(run, 2)
    end = run.states["after hold"]
    # the body walked with the plan: 0.15 m forward, every toe where the last round put it
    assert end.com[0] == pytest.approx(plan.rounds[-1].com[0], abs=0.01)
    assert_toes_where_the_last_round_put_them(plan, end)
    assert_planned_loads_reached(run, 0.15)             # the standing tripod carries the planned load


@pytest.mark.slow
def test_tube_to_platform_executes_without_a_fall(tmp_path):
    plan = plan_scenario(tmp_path, "tube-to-platform", "--sequence", "LF LR RM / LM RF RR")
    run = run_stack(plan, tmp_path=tmp_path, hold_after_s=0.5)
    assert_completed_without_a_fall(run, len(plan.rounds) - 1)
    end = run.states["after hold"]
    for leg, lr in plan.rounds[-1].legs.items():       # every toe on the platform where the plan put it
        assert end.surfaces[leg] is None or end.surfaces[leg].startswith("platform"), (leg, end.surfaces[leg])
        assert np.linalg.norm(np.asarray(end.toes[leg]) - lr.p) < 0.005, leg


@pytest.fixture(scope="module")
def wall_to_ground_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("w2g")
    plan = plan_scenario(d, "wall-to-ground", "--sequence", "LF RM RR / LM LR RF")
    released = []          # the body state at the first tick after the operator let go

    def on_tick(session, k, t):
        st = session.body_state()
        if not st.supported:
            released.append(st)

    run = run_stack(plan, tmp_path=d, hold_after_s=0, on_tick=on_tick)
    run.states["released"] = released[0]
    return plan, run


@pytest.mark.slow
def test_a_braced_start_is_held_until_the_settle_has_set_the_squeeze(wall_to_ground_run):
    """Released at torque-on with no squeeze, the braced body sagged about 39 mm before the settle
    pressed the toes in; held through the settle it stands at the planned pose, every toe loaded."""
    plan, run = wall_to_ground_run
    assert run.states["settle"].supported                 # held through the settle
    st = run.states["released"]
    assert st.fall is None and not st.supported
    assert np.linalg.norm(st.com - plan.rounds[0].com) < 0.002
    for leg, lr in plan.rounds[0].legs.items():
        assert np.linalg.norm(np.asarray(st.forces[leg]) - lr.f) < 0.1 * np.linalg.norm(lr.f) + 0.5, leg
    assert any(e.get("event") == "support_released" for e in run.events)


@pytest.mark.slow
def test_wall_to_ground_executes_without_a_fall(wall_to_ground_run):
    """Round 1 lifts three wall toes off the walls: they let go as they unload (before the slide
    model fixed its friction direction when a slide began, they slid up the wall past the 20 mm
    slip limit: a reported fall). The robot ends on the ground where the plan put it."""
    plan, run = wall_to_ground_run
    assert_completed_without_a_fall(run, 2)
    end = run.states[f"round {len(plan.rounds) - 1}"]
    for leg, lr in plan.rounds[-1].legs.items():
        if lr.state != "swing":
            assert end.surfaces[leg] == "ground", (leg, end.surfaces[leg])
            assert np.linalg.norm(np.asarray(end.toes[leg]) - lr.p) < 0.005, leg
        assert end.slip_m[leg] < 0.005, leg


@pytest.mark.slow
def test_ground_walk_two_cycles_execute_without_a_fall(tmp_path):
    """`silvia plan ground-walk-tripod --starts 8` (two cycles, M = 4) and its recommended plan run to the end
    (the search is the one test_scenarios_bundled.py reads: tests/shared_solves.py)."""
    from silvia.plan import load_plan
    from tests.shared_solves import search

    plan = load_plan(search("ground-walk-tripod", starts=8).write_recommended(tmp_path / "ground-walk-tripod.yaml"))
    run = run_stack(plan, tmp_path=tmp_path)
    assert_completed_without_a_fall(run, 4)
    end = run.states["after hold"]
    assert end.com[0] == pytest.approx(plan.rounds[-1].com[0], abs=0.01)
    assert_toes_where_the_last_round_put_them(plan, end)
