"""Fault -> abort -> hold on the bare emulator (lockstep): e-stop, a silent servo, hardware errors."""

from __future__ import annotations

import time

import numpy as np
import pytest

from tests.execution.conftest import LinearTrajectory


def _start(jb):
    return np.array([jb.goals_rad()[n] for n in jb.map.joint_names])


def test_can_estop_aborts_in_the_tick_it_arrives_and_holds(bare_rig):
    can = pytest.importorskip("can")
    from drivers.can_safety import OperatorStation, SafetyMonitor, encode_heartbeat

    emu, jb, clock, log_path, make = bare_rig
    robot_side = can.Bus(interface="virtual", channel="silvia-estop-test")
    operator_side = can.Bus(interface="virtual", channel="silvia-estop-test")
    monitor = SafetyMonitor(robot_side, heartbeat_timeout_s=0.25, clock=clock.now, watchdog=False).start()
    station = OperatorStation(operator_side)
    try:
        operator_side.send(encode_heartbeat(1))
        deadline = time.monotonic() + 2.0
        while not monitor.state().heartbeat_ok and time.monotonic() < deadline:
            time.sleep(0.005)
        assert monitor.state().heartbeat_ok
        ex = make(rate_hz=100, safety=monitor)
        q0 = _start(jb)
        traj = LinearTrajectory(q0, q0 + 0.2, 2.0)
        pressed = {}

        def press(k, t):
            if k == 50:
                station.press_estop()
                pressed["t"] = t
                end = time.monotonic() + 2.0          # the frame arrives during this tick's wait
                while not monitor.state().estop and time.monotonic() < end:
                    time.sleep(0.001)

        ex.on_tick = press
        out = ex.run_round(traj, "round 1")
    finally:
        monitor.stop()
        robot_side.shutdown()
        operator_side.shutdown()
    assert not out.completed and out.fault.kind.value == "estop"
    # simulated time from the e-stop frame to the abort: the same tick, well within 50 ms
    from silvia.execution.eventlog import read_event_log

    abort = next(e for e in read_event_log(log_path) if e["event"] == "abort")
    assert abort["t"] - pressed["t"] <= 1e-9
    assert out.stopped_at_s == pytest.approx(0.49)      # no goal sent in the e-stop's tick: tick 49 is held
    frame = ex.hold_for(1.0)
    q = np.array([frame[n].position_rad for n in jb.map.joint_names])
    assert np.max(np.abs(q - traj.sample(out.stopped_at_s).goal_rad)) < 0.02


def test_a_servo_that_stops_answering_aborts_naming_joint_and_id(bare_rig):
    emu, jb, clock, log_path, make = bare_rig
    ex = make(rate_hz=100)
    q0 = _start(jb)
    traj = LinearTrajectory(q0, q0 + 0.1, 1.5)
    ex.on_tick = lambda k, t: emu.faults.silence(11) if k == 20 else None
    out = ex.run_round(traj, "round 1")
    assert not out.completed
    f = out.fault
    assert f.kind.value == "comm_lost" and f.joint == "LM_knee" and f.servo_ids == (11,)
    assert "LM_knee" in f.message and "11" in f.message
    loss = jb.map.monitor.loss_window_s
    assert 0.2 + loss - 0.011 <= out.stopped_at_s <= 0.2 + loss + 0.03


def test_hardware_error_bits_abort_at_once(bare_rig):
    emu, jb, clock, log_path, make = bare_rig
    ex = make(rate_hz=100)
    q0 = _start(jb)
    ex.on_tick = lambda k, t: emu.faults.overload(5) if k == 30 else None
    out = ex.run_round(LinearTrajectory(q0, q0 + 0.1, 1.0), "round 1")
    assert not out.completed
    f = out.fault
    assert f.kind.value == "hardware_error" and f.joint == "LF_knee" and f.servo_ids == (5,)
    assert "overload" in f.message.lower()
    assert 0.3 <= out.stopped_at_s <= 0.32


def test_heartbeat_loss_and_estop_are_faults_with_their_values(config, servo_map):
    from drivers.can_safety import SafetyState
    from silvia.execution.monitors import Monitors

    m = Monitors(config.monitors, config.can, servo_map, torque_limit_nm=15.0)
    ok = SafetyState(estop=False, heartbeat_ok=True, heartbeat_age_s=0.01, heartbeats=5, malformed_frames=0, toe_forces={})
    assert m.check_safety(ok) == []
    lost = SafetyState(estop=False, heartbeat_ok=False, heartbeat_age_s=0.4, heartbeats=5, malformed_frames=0,
                       toe_forces={})
    (f,) = m.check_safety(lost)
    assert f.kind.value == "heartbeat_lost" and f.value == 0.4 and f.limit == config.can.heartbeat_timeout_s
    stop = SafetyState(estop=True, heartbeat_ok=True, heartbeat_age_s=0.01, heartbeats=5, malformed_frames=0,
                       toe_forces={})
    assert m.check_safety(stop)[0].kind.value == "estop"
