"""The parallel-wall transition, end to end, on the emulated servos with the simulated robot body
(lockstep: deterministic). A run that ends in a fall fails, whatever else it asserts."""

from __future__ import annotations

import numpy as np
import pytest

from silvia.plan import load_plan
from tests.execution.conftest import run_stack

FORCE_TOLERANCE = 0.15      # |f_reached - f_commanded| / |f_commanded| per loaded leg, end of each round
TOE_TOLERANCE_M = 0.005


def _force_misses(plan, run):
    """Per round: {leg: relative force error} of the loaded legs, from the round reports (against the
    commanded end state: the plan's forces with the press of the toes the round put down)."""
    out = {}
    for rep in run.result.rounds:
        misses = {}
        for leg, fp in rep.commanded_forces.items():
            fp = np.asarray(fp)
            if np.linalg.norm(rep.planned_forces[leg]) > 1e-3 * plan.robot.weight:
                misses[leg] = float(np.linalg.norm(np.asarray(rep.reached_forces[leg]) - fp) / np.linalg.norm(fp))
        out[rep.index] = misses
    return out


def _assert_standing(run):
    for label, st in run.states.items():
        assert st.fall is None, f"the robot fell during {label}: {st.fall}"


@pytest.fixture(scope="module")
def nominal_run(wall_plan_file, tmp_path_factory):
    return run_stack(load_plan(wall_plan_file), tmp_path=tmp_path_factory.mktemp("nominal"))


def test_parallel_wall_transition_completes_with_planned_toes_and_forces(wall_plan, nominal_run):
    run = nominal_run
    _assert_standing(run)
    assert run.result.completed and run.result.exit_code == 0
    last = wall_plan.rounds[-1]
    st = run.states["after hold"]
    for leg in wall_plan.robot.leg_names:
        err = np.linalg.norm(np.asarray(st.toes[leg]) - last.legs[leg].p)
        assert err <= TOE_TOLERANCE_M, f"{leg} toe {err * 1e3:.1f} mm from its planned wall position"
    misses = _force_misses(wall_plan, run)
    print("\nforce miss with VJM (per round, per loaded leg):",
          {j: {leg: f"{m * 100:.1f}%" for leg, m in d.items()} for j, d in misses.items()})
    for j, d in misses.items():
        assert d, f"round {j} has no loaded leg?"
        for leg, m in d.items():
            assert m <= FORCE_TOLERANCE, f"round {j} {leg}: force {m * 100:.1f}% off the plan"


def test_the_log_records_the_run(nominal_run):
    kinds = [e["event"] for e in nominal_run.events]
    for kind in ("round_start", "phase", "telemetry", "round_end", "round_summary"):
        assert kind in kinds
    labels = [e["label"] for e in nominal_run.events if e["event"] == "round_end"]
    assert labels == ["settle", "round 1", "round 2", "spread"]


def test_without_vjm_offsets_the_forces_miss(wall_plan, nominal_run, tmp_path):
    from silvia.commands.run_cmd import ScriptedOperator

    # round 1 only: without offsets, round 2's wall legs press too little and slip once the ground
    # legs lift (a fall), and a test that ends in a fall fails whatever it asserts
    run = run_stack(wall_plan, tmp_path=tmp_path, vjm=False, operator=ScriptedOperator(decline=("round 2",)))
    _assert_standing(run)
    assert run.result.declined and [r.index for r in run.result.rounds] == [1]
    with_vjm = _force_misses(wall_plan, nominal_run)
    fell = [f"{label}: {st.fall}" for label, st in run.states.items() if st.fall is not None]
    reached = {}
    for label, st in run.states.items():
        reached[label] = {leg: np.round(st.forces[leg], 1).tolist() for leg in wall_plan.robot.leg_names}
    misses = _force_misses(wall_plan, run)
    print(f"\nwithout VJM offsets: completed={run.result.completed}, fell={fell}")
    print("  force miss per completed round:", {j: {leg: f"{m * 100:.0f}%" for leg, m in d.items()}
                                              for j, d in misses.items()})
    if run.result.rounds and not run.result.completed:
        print("  aborted:", run.result.final_fault.message if run.result.final_fault else None)
    print("  forces at the end of each motion:", reached)
    worst_vjm = max(m for d in with_vjm.values() for m in d.values())
    worst_off = max([m for d in misses.values() for m in d.values()] or [np.inf])
    # the offsets are what makes the forces: without them the loaded legs miss by far more
    assert worst_off > 10 * worst_vjm and worst_off > FORCE_TOLERANCE


def test_with_the_hidden_stiffness_20_percent_off_the_forces_miss_more(wall_plan, nominal_run, tmp_path, servo_map):
    from silvia.execution.stiffness import nominal_servo_stiffness

    smap = servo_map
    k = nominal_servo_stiffness(smap)
    soft = {sid: {"stiffness_nm_per_rad": 0.8 * k} for sid in smap.servo_ids}
    from silvia.commands.run_cmd import ScriptedOperator

    # round 1 only: in round 2 the wall legs' squeeze comes out wrong with this stiffness and LR
    # slides down the wall (the plan uses mu/S_mu fully): a fall, which the calibration issue is
    # for; a test that ends in a fall fails whatever it asserts
    run = run_stack(wall_plan, tmp_path=tmp_path, overrides=soft, operator=ScriptedOperator(decline=("round 2",)))
    misses = _force_misses(wall_plan, run)
    with_vjm = _force_misses(wall_plan, nominal_run)
    print(f"\nhidden stiffness 0.8 x nominal ({0.8 * k:.1f} N·m/rad per servo): completed={run.result.completed}")
    print("  force miss:", {j: {leg: f"{m * 100:.1f}%" for leg, m in d.items()} for j, d in misses.items()})
    print("  nominal   :", {j: {leg: f"{m * 100:.1f}%" for leg, m in d.items()} for j, d in with_vjm.items()})
    _assert_standing(run)
    worst = max(m for d in misses.values() for m in d.values())
    # round 1 against round 1 (the commanded end state: the plan's forces with the press)
    assert worst > 5 * max(with_vjm[1].values())
