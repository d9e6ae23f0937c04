"""The parallel wall with steps: the 3-1-2-2 plan that ``silvia plan parallel-wall-steps --rounds 4``
recommends (stored: data/parallel_wall_steps_3122.plan.yaml; LF LR RM / LM / LF LR / RF RR), executed
end to end on the emulated servos with the simulated robot body (lockstep).

RM lands on the right wall in round 1 with zero force and stays unloaded through round 2 while the
body moves 22 mm towards that wall; it waits 10 mm off the wall (silvia.execution.idle) and touches
down in round 3. On main 1364ed9 this run fell in round 3 (LF's toe slid 20.1 mm along
brick_front_top) after RM's light toe had slid 16 mm up the wall along its own friction in round 2
(13.6 N on RM, RF and RR 29 % short): the body sim's slide model, replaced on branch ``slide``
(merged here). With that model the run completes with the idle toe on the wall or off it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from silvia.plan import load_plan
from tests.execution.conftest import (assert_completed_without_a_fall, assert_planned_loads_reached,
                                      assert_toes_where_the_last_round_put_them, run_stack)

STEPS_PLAN = Path(__file__).parent / "data" / "parallel_wall_steps_3122.plan.yaml"


@pytest.fixture(scope="module")
def steps_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("steps")
    plan = load_plan(STEPS_PLAN)
    ticks = []                # (label, body state, tick of that motion) every tick

    def on_tick(session, k, t):
        ticks.append((executor[0].current_label, session.body_state(), k))

    executor: list = []
    run = run_stack(plan, tmp_path=d, on_tick=on_tick, executor_out=executor, hold_after_s=0.4)
    return plan, run, ticks


def test_steps_3122_executes_without_a_fall(steps_run):
    plan, run, _ = steps_run
    assert plan.sequence == "3-1-2-2"
    assert_completed_without_a_fall(run, 4)
    end = run.states["after hold"]
    assert_toes_where_the_last_round_put_them(plan, end)
    for leg, lr in plan.rounds[-1].legs.items():       # each on the surface the plan puts it on
        if lr.state != "swing":
            assert end.surfaces[leg] == lr.surface, (leg, end.surfaces[leg])
    # LF and LR's 1.1 N planned on the wall in round 4 is within the noise of a placed toe (one count
    # of goal rounding ~0.5 N); commanded 3.9 N there, they take the reaction of RF and RR's press
    assert_planned_loads_reached(run, 0.15, min_force_n=2.0)


def test_the_idle_wall_toe_stays_off_the_wall_and_the_load_stays_where_planned(steps_run):
    plan, run, ticks = steps_run
    r2 = [st for label, st, _ in ticks if label == "round 2"]
    clear_end = next(i for i, st in enumerate(r2) if st.modes["RM"] == "swing")
    assert clear_end < 30                                         # it leaves the wall in the clear phase
    assert all(st.modes["RM"] == "swing" for st in r2[clear_end:])  # and never touches it again in round 2
    rep2 = run.result.rounds[1]
    for leg in ("RF", "RR"):      # the planned support gets the planned load (was 29 % short)
        fp = np.asarray(rep2.planned_forces[leg])
        assert np.linalg.norm(np.asarray(rep2.reached_forces[leg]) - fp) < 0.05 * np.linalg.norm(fp), leg
    st3 = run.states["round 3"]                                   # back on the wall where the plan has it
    assert st3.modes["RM"] != "swing" and st3.surfaces["RM"] == "right_wall"
    assert np.linalg.norm(np.asarray(st3.toes["RM"]) - plan.rounds[3].legs["RM"].p) < 0.002
    assert max(max(st.slip_m.values()) for _, st, _ in ticks) < 0.005  # no toe slid more than 5 mm anywhere


def test_the_brick_toes_hold_on_the_bricks_while_they_carry_the_robot(steps_run):
    """Round 2 (LF, LR on the bricks carrying the robot with RF, RR): the brick toes carry their
    planned load and slide less than a millimetre while they do."""
    plan, run, _ = steps_run
    st = run.states["round 2"]
    for leg in ("LF", "LR"):
        assert st.surfaces[leg].startswith("brick_") and st.slip_m[leg] < 0.001, (leg, st.surfaces[leg], st.slip_m[leg])
        assert st.forces[leg][2] > 10.0, (leg, st.forces[leg])


def _use(plan, st, leg):
    """|f_t| / (mu f_n) of a toe pressed on its surface by 1 N or more in the body state (None otherwise)."""
    if st.modes[leg] == "swing" or st.surfaces[leg] is None:
        return None
    srf = plan.surface(st.surfaces[leg])
    f = np.asarray(st.forces[leg])
    fn = float(f @ srf.normal)
    return None if fn < 1.0 else float(np.linalg.norm(f - fn * np.asarray(srf.normal))) / (srf.mu * fn)


def test_placing_toes_keeps_the_stance_toes_friction_within_the_plans_margin(steps_run):
    """Round 3 puts LF and LR on the left wall; LM, on that wall too, is at the plan's friction limit
    (0.91 of mu = 1/S_mu). With the press a position (0.5 mm into the wall) its reaction went where the
    joint stiffness sent it and LM reached 1.00 of mu until round 4's transfer. Commanded as a force
    distribution, the press's reaction goes where friction allows (RM's squeeze on the right wall):
    from the place's end until the next transfer (the operator confirms meanwhile) no stance toe uses
    more of mu than it did in the round's swing before the place (the sim's own 0.015 above the plan
    included), and the placed toes carry their press."""
    plan, run, ticks = steps_run
    rate = run.executor.rate_hz
    legs = plan.robot.leg_names
    for j in (1, 2, 3, 4):
        label = f"round {j}"
        start = next(e for e in run.events if e["event"] == "round_start" and e["label"] == label)
        phases = {p["name"]: p for p in start["phases"]}
        swing = [st for lb, st, k in ticks if lb == label and phases["lift"]["t_start"] < (k - 1) / rate
                 < phases["place"]["t_end"]]
        after = [st for lb, st, k in ticks if lb == label and (k - 1) / rate >= phases["press"]["t_start"]]
        after.append(run.states[label])                    # the end of the round, held until the next one
        for leg in legs:
            if plan.rounds[j].legs[leg].state != "stance":
                continue
            before = max((u for u in (_use(plan, st, leg) for st in swing) if u is not None), default=0.0)
            worst = max((u for u in (_use(plan, st, leg) for st in after) if u is not None), default=0.0)
            assert worst <= max(before, 1.0 / plan.parameters.s_mu) + 0.01, (j, leg, before, worst)
    end3 = run.states["round 3"]
    assert _use(plan, end3, "LM") < 0.93                   # 1.00 with the 0.5 mm position press
    for leg in ("LF", "LR"):                               # pressed on with about swing.place_force_n (3 N)
        assert 2.0 < float(np.asarray(end3.forces[leg]) @ plan.surface("left_wall").normal) < 4.0, leg
