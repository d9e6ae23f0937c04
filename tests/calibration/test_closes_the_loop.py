"""After calibration, the executor's contact forces on the emulated robot with off-nominal hidden
stiffness are back within 15 % of the planned forces, where with the nominal stiffness they were
not: both in one test, the same hidden robot, the same plan.

Hidden truth: the servos of legs LF, LR and RM are 40 %, 35 % and 30 % softer than the nominal
41.1 N·m/rad the executor assumes from the P gain. The stiffness routine measures those 9 joints on
the emulated calibration stand; the other joints fall back to nominal (which is their truth). The
executor then runs the settle move (from the adopted posture to round 0's VJM goals, six legs on
the ground: a statically indeterminate stance, so its forces depend on k) and holds; the body's
contact forces are compared with the plan's round-0 forces, leg by leg.
"""

from __future__ import annotations

import io

import numpy as np
import pytest

from calibration.rig import EmulatorRig
from calibration.settings import load_settings
from calibration.stiffness import apply_stiffness_results, measure_stiffness
from drivers.dynamixel.sdk_bus import DynamixelSdkBus
from drivers.joints import JointBus
from drivers.servo_map import load_servo_map
from silvia.calibration_data import CalibrationStore, nominal_calibration
from silvia.commands.calibrate_cmd import emulated_stand
from silvia.commands.run_cmd import ScriptedOperator, execute_transition, open_emulated_session, prepare
from silvia.execution.eventlog import EventLog
from silvia.execution.executor import Executor
from silvia.plan import load_plan
from tests.shared_solves import plan_file

SOFT = {"LF": 0.60, "LR": 0.65, "RM": 0.70}
NOMINAL_SERVO_K = 41.1   # N·m/rad: what the P gain implies (docs/execution.md); the hidden truth differs


class SettleOnly(ScriptedOperator):
    """Runs the settle move, then declines round 1 (the robot keeps holding round 0)."""

    def confirm_round(self, label: str, description: str) -> bool:
        return False


def _hidden(robot, smap):
    return {sid: {"stiffness_nm_per_rad": NOMINAL_SERVO_K * SOFT[leg.name]}
            for leg in robot.legs if leg.name in SOFT for j in leg.joints for sid in smap.joint(j.name).servo_ids}


def _force_errors(plan, calibration, hidden, tmp_path, tag):
    prep = prepare(plan, calibration_path=calibration)
    session = open_emulated_session(plan, prep.servo_map, lockstep=True, emulator_kwargs={"overrides": hidden})
    log = EventLog(tmp_path / f"{tag}.jsonl")
    try:
        ex = Executor(session.joint_bus, prep.config, session.clock,
                      torque_limit_nm=plan.parameters.tau_max / plan.parameters.s_tau, log=log,
                      rate_hz=prep.rate_hz, telemetry_every=prep.telemetry_every)
        outcomes = []
        run_round = ex.run_round

        def recorded(traj, label):
            outcomes.append(run_round(traj, label))
            return outcomes[-1]

        ex.run_round = recorded
        result = execute_transition(prep, session, ex, SettleOnly(), out=io.StringIO())
        ex.hold_for(0.5)
        state = session.body_state()
    finally:
        log.close()
        session.close()
    assert result.declined and [o.label for o in outcomes] == ["settle"] and outcomes[0].completed
    assert state.fall is None
    errs = {}
    for leg, lr in plan.rounds[0].legs.items():
        fp = np.asarray(lr.f, dtype=float)
        errs[leg] = float(np.linalg.norm(state.forces[leg] - fp) / np.linalg.norm(fp))
    return errs, prep


def test_calibrated_stiffness_brings_the_contact_forces_back_to_the_plan(tmp_path, robot):
    plan = load_plan(plan_file(tmp_path, "parallel-wall", "--sequence", "LF LR RM / LM RF RR", "--workers", "1"))
    smap = load_servo_map(robot.source)
    hidden = _hidden(robot, smap)
    names = [j.name for leg in robot.legs if leg.name in SOFT for j in leg.joints]

    # calibrate the stiffness on the stand (same hidden robot), into a store
    st = load_settings()
    er = emulated_stand(robot, overrides=hidden)
    port = er.start()
    try:
        with DynamixelSdkBus(port, smap.bus.baud_rate, num_retry=1, latency_ms=er.emulator.reply_latency_ms) as bus:
            jb = JointBus(bus, smap)
            jb.bring_up()
            jb.enable_torque(names)
            res = measure_stiffness(jb, EmulatorRig(er.emulator, lambda text: None), robot, names, st.stiffness,
                                    st.monitor)
    finally:
        er.stop()
    assert all(r.ok for r in res), [(r.joint, r.reason) for r in res]
    base = nominal_calibration(robot)
    store = CalibrationStore(tmp_path / "calibrations")
    store.add(base.with_joints(apply_stiffness_results(base, res), routine="stiffness"))

    nominal, prep_n = _force_errors(plan, None, hidden, tmp_path, "nominal")
    calibrated, prep_c = _force_errors(plan, store.folder, hidden, tmp_path, "calibrated")
    report = "  ".join(f"{leg}: {nominal[leg]:.1%} -> {calibrated[leg]:.1%}" for leg in nominal)
    print(f"contact force error against the plan, nominal -> calibrated k: {report}")
    assert prep_n.calibration["kind"] == "nominal" and prep_c.calibration["kind"] == "calibrated"
    assert prep_c.stiffness.of("LF_knee") == pytest.approx(2 * NOMINAL_SERVO_K * SOFT["LF"], rel=0.05)
    assert max(nominal.values()) > 0.15, f"nominal k should miss the planned forces: {report}"
    assert max(calibrated.values()) <= 0.15, f"calibrated k should meet the planned forces: {report}"


@pytest.fixture(scope="module")
def robot():
    from silvia.robot import load_robot

    return load_robot("silvia")


def test_the_run_refuses_a_calibration_of_another_robot(tmp_path, robot):
    import yaml

    from silvia.calibration_data import write_calibration

    p = tmp_path / "c.yaml"
    write_calibration(nominal_calibration(robot), p)
    d = yaml.safe_load(p.read_text())
    d["robot"]["name"] = "other"
    q = tmp_path / "other.yaml"
    q.write_text(yaml.safe_dump(d))
    wall = plan_file(tmp_path, "parallel-wall", "--sequence", "LF LR RM / LM RF RR", "--workers", "1")
    from silvia.errors import ConfigError

    with pytest.raises(ConfigError, match="robot.name"):
        prepare(load_plan(wall), calibration_path=q)
