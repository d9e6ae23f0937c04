"""The streaming loop and the stop path on the bare emulator (lockstep, no robot body)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.execution.conftest import LinearTrajectory


def _names(jb):
    return jb.map.joint_names


def test_loop_streams_at_the_rate_and_ends_at_the_goal(bare_rig):
    emu, jb, clock, log_path, make = bare_rig
    ex = make(rate_hz=100)
    q0 = np.array([jb.goals_rad()[n] for n in _names(jb)])
    q1 = q0 + 0.1
    out = ex.run_round(LinearTrajectory(q0, q1, 1.0), "round 1")
    assert out.completed and out.fault is None
    assert out.stats.ticks == 101                       # t = 0, 0.01, ..., 1.0
    assert out.stats.period_s["max"] == pytest.approx(0.01, abs=1e-9)   # lockstep: exact deadlines
    assert emu.sim_time_s == pytest.approx(1.0, abs=1e-6)
    held = ex.hold_for(0.5)
    q = np.array([held[n].position_rad for n in _names(jb)])
    assert np.max(np.abs(q - q1)) < 0.01
    from silvia.execution.eventlog import read_event_log
    kinds = [e["event"] for e in read_event_log(log_path)]
    assert kinds[0] == "round_start" and kinds[-1] == "round_end" and "phase" in kinds and "telemetry" in kinds


def test_telemetry_every_nth_tick(bare_rig):
    emu, jb, clock, log_path, make = bare_rig
    reads = []
    orig = jb.read_telemetry

    def counting():
        reads.append(1)
        return orig()

    jb.read_telemetry = counting
    ex = make(rate_hz=100, telemetry_every=5)
    q0 = np.array([jb.goals_rad()[n] for n in _names(jb)])
    out = ex.run_round(LinearTrajectory(q0, q0, 1.0), "round 1")
    assert out.completed
    assert len(reads) == 21                             # ticks 0, 5, ..., 100


def test_a_rate_above_the_wire_limit_is_refused_with_the_limit_and_the_fix(bare_rig):
    from silvia.errors import ConfigError

    emu, jb, clock, log_path, make = bare_rig
    with pytest.raises(ConfigError) as e:
        make(rate_hz=1000)
    msg = str(e.value)
    assert "wire limit" in msg and "baud_rate" in msg and "Hz" in msg


def test_overheating_servo_aborts_and_holds_with_torque_on(bare_rig):
    from drivers.dynamixel.tables import Reg

    emu, jb, clock, log_path, make = bare_rig
    ex = make(rate_hz=100)
    q0 = np.array([jb.goals_rad()[n] for n in _names(jb)])
    q1 = q0 + 0.2
    traj = LinearTrajectory(q0, q1, 2.0)
    abort_c = ex.monitors.temperature_abort_c

    def heat(k, t):
        if k == 50:
            emu.faults.stick_temperature(9, abort_c + 1)     # LM_hip_pitch, servo 1 of 2

    ex.on_tick = heat
    out = ex.run_round(traj, "round 1")
    assert not out.completed
    f = out.fault
    assert f.kind.value == "temperature" and f.joint == "LM_hip_pitch" and f.servo_ids == (9,)
    assert f.value >= f.limit
    assert 0.5 <= out.stopped_at_s <= 0.52               # the tick that read it
    frame = ex.hold_for(1.0)
    # held where it stopped, torque on everywhere
    q_stop = traj.sample(out.stopped_at_s).goal_rad
    q = np.array([frame[n].position_rad for n in _names(jb)])
    assert np.max(np.abs(q - q_stop)) < 0.02
    assert all(emu.servo(sid).read(Reg.TORQUE_ENABLE) == 1 for sid in jb.map.servo_ids)
    from silvia.execution.eventlog import read_event_log
    ev = list(read_event_log(log_path))
    abort = next(e for e in ev if e["event"] == "abort")
    assert abort["fault"]["kind"] == "temperature" and abort["fault"]["servo_ids"] == [9]
    assert abort["telemetry"]["temp"][4] >= abort_c
    assert any(e["event"] == "hold" for e in ev)


def test_retreat_after_an_abort_returns_to_the_start(bare_rig):
    emu, jb, clock, log_path, make = bare_rig
    ex = make(rate_hz=100)
    q0 = np.array([jb.goals_rad()[n] for n in _names(jb)])
    traj = LinearTrajectory(q0, q0 + 0.3, 2.0)
    ex.on_tick = lambda k, t: ex.request_stop() if k == 100 else None
    out = ex.run_round(traj, "round 1")
    assert not out.completed and out.fault.kind.value == "operator"
    ex.on_tick = None
    back = ex.retreat()
    assert back.completed and ex.state.value == "idle"
    frame = ex.hold_for(0.5)
    q = np.array([frame[n].position_rad for n in _names(jb)])
    assert np.max(np.abs(q - q0)) < 0.01


def test_executor_refuses_calls_from_another_thread(bare_rig):
    import threading

    from drivers.errors import DriverError

    emu, jb, clock, log_path, make = bare_rig
    ex = make(rate_hz=100)
    q0 = np.array([jb.goals_rad()[n] for n in _names(jb)])
    errors = []

    def other():
        try:
            ex.run_round(LinearTrajectory(q0, q0, 0.1), "round 1")
        except DriverError as e:
            errors.append(e)

    th = threading.Thread(target=other)
    th.start()
    th.join()
    assert errors and "owns" in str(errors[0])
