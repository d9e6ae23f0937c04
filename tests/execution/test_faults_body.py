"""Faults during the parallel-wall transition on the emulated robot with its body (lockstep).

Each test ends with no fall and the posture held (torque on at every servo that the fault did
not itself switch off)."""

from __future__ import annotations

import time

import numpy as np
import pytest

from tests.execution.conftest import run_stack


def _standing(run):
    for label, st in run.states.items():
        assert st.fall is None, f"the robot fell during {label}: {st.fall}"


def _held(run):
    """After the abort the robot stands still on the held goals: the goals are those of the abort's
    hold, and between 0.5 s and 1 s after it nothing moves (the servo lag is long over)."""
    hold = [e for e in run.events if e["event"] == "hold"][-1]
    goals = run.session.joint_bus.goals_rad()
    names = run.session.joint_bus.map.joint_names
    assert np.allclose([goals[n] for n in names], hold["held_rad"], atol=1e-3)
    a, b = run.states["held half"], run.states["after hold"]
    dq = max(abs(a.q[j] - b.q[j]) for j in a.q)
    assert dq < 0.002, f"the posture moved by {dq:.4f} rad while holding"
    dc = np.linalg.norm(np.asarray(a.com) - np.asarray(b.com))
    assert dc < 0.001, f"the body moved {dc * 1e3:.1f} mm while holding"


def _torque_on(session, ids):
    from drivers.dynamixel.tables import Reg

    emu = session.emulated.emulator
    return all(emu.servo(sid).read(Reg.TORQUE_ENABLE) == 1 for sid in ids)


def test_overheating_mid_round_aborts_before_the_servo_shuts_down(wall_plan, tmp_path, servo_map):
    sid = 9                                   # LM_hip_pitch, loaded through round 1
    limit = servo_map.bus.temperature_limit_c
    temps = []

    def heat(session, k, t):
        emu = session.emulated.emulator
        if k == 0 and not temps:
            emu.faults.heat(sid, 250.0)        # a heat burst (blocked fan): +4.6 °C/s from 60 °C
        temps.append(emu.servo(sid).sensed_temperature_c())

    run = run_stack(wall_plan, tmp_path=tmp_path, overrides={sid: {"initial_temperature_c": 58.0}}, on_tick=heat,
                    hold_after_s=0.0)
    _standing(run)
    res = run.result
    assert not res.completed and res.exit_code == 3
    f = res.final_fault
    assert f.kind.value == "temperature" and f.servo_ids == (sid,) and f.joint == "LM_hip_pitch"
    assert f.value < limit and f.limit == limit - 10
    assert max(temps) < limit                  # never reached the firmware's own limit
    ab = next(e for e in run.events if e["event"] == "abort")
    assert ab["fault"]["kind"] == "temperature" and ab["telemetry"]["temp"][4] >= f.limit


def test_a_joint_overloaded_past_its_torque_limit_aborts(wall_plan, tmp_path):
    run = run_stack(wall_plan, tmp_path=tmp_path, payload_kg=12.0)     # 22 kg on a 10 kg plan
    _standing(run)
    _held(run)
    f = run.result.final_fault
    assert not run.result.completed and f.kind.value == "torque"
    limit = wall_plan.parameters.tau_max / wall_plan.parameters.s_tau
    assert abs(f.value) > f.limit >= limit
    assert _torque_on(run.session, [i for j in run.session.joint_bus.map.joints for i in j.servo_ids])


def test_can_estop_aborts_within_50_ms_and_holds(wall_plan, tmp_path):
    can = pytest.importorskip("can")
    from drivers.can_safety import OperatorStation, SafetyMonitor, encode_heartbeat

    robot_side = can.Bus(interface="virtual", channel="silvia-estop-body")
    operator_side = can.Bus(interface="virtual", channel="silvia-estop-body")
    station = OperatorStation(operator_side)
    box = {}

    def press(session, k, t):
        if "monitor" not in box:
            return
        if box.get("label_k") is None and k == 80 and session.emulated.emulator.sim_time_s > 1.0:
            station.press_estop()
            box["pressed_t"] = t
            end = time.monotonic() + 2.0            # the frame arrives during this tick's wait
            while not box["monitor"].state().estop and time.monotonic() < end:
                time.sleep(0.001)
            box["label_k"] = k

    def attach(session):
        box["monitor"] = SafetyMonitor(robot_side, heartbeat_timeout_s=0.25, clock=session.clock.now,
                                       watchdog=False).start()
        operator_side.send(encode_heartbeat(1))
        end = time.monotonic() + 2.0
        while not box["monitor"].state().heartbeat_ok and time.monotonic() < end:
            time.sleep(0.002)

    class Safety:          # the monitor exists only once the session (and its clock) does
        def state(self):
            return box["monitor"].state()

    try:
        run = run_stack(wall_plan, tmp_path=tmp_path, safety=Safety(), session_hook=attach, on_tick=press)
    finally:
        if "monitor" in box:
            box["monitor"].stop()
        robot_side.shutdown()
        operator_side.shutdown()
    _standing(run)
    _held(run)
    f = run.result.final_fault
    assert f.kind.value == "estop"
    ab = next(e for e in run.events if e["event"] == "abort")
    assert ab["t"] - box["pressed_t"] <= 0.050        # simulated time from the frame to the hold


def test_five_percent_dropped_replies_still_complete_the_transition(wall_plan, tmp_path, monkeypatch):
    from drivers.emulator import FaultPlan

    # the emulator's pty has no USB adapter: its missing replies need not wait the SDK's 16 ms USB
    # latency constant twice (it only makes this test slow; the loop's behaviour is the same)
    import dynamixel_sdk.port_handler as ph

    monkeypatch.setattr(ph, "LATENCY_TIMER", 2)
    run = run_stack(wall_plan, tmp_path=tmp_path, faults=FaultPlan(seed=5, drop_rate=0.05))
    _standing(run)
    assert run.result.completed, run.result.final_fault
    stats = run.session.joint_bus.comm_stats()
    timeouts = sum(s.timeouts for s in stats.values())
    print(f"\n5 % dropped replies: {timeouts} timed-out replies over the transition, completed")
    assert timeouts > 100                              # the drops did happen (retried within the tick)
    last = wall_plan.rounds[-1]
    st = run.states["after hold"]
    for leg in wall_plan.robot.leg_names:
        assert np.linalg.norm(np.asarray(st.toes[leg]) - last.legs[leg].p) <= 0.005


def test_a_servo_that_stops_answering_aborts_naming_joint_and_id(wall_plan, tmp_path, monkeypatch):
    import dynamixel_sdk.port_handler as ph

    monkeypatch.setattr(ph, "LATENCY_TIMER", 2)
    sid = 24                                         # RF_knee, servo 2 of 2: loaded in round 1

    def silence(session, k, t):
        if k == 60 and session.emulated.emulator.sim_time_s > 1.0:
            session.emulated.emulator.faults.silence(sid)

    run = run_stack(wall_plan, tmp_path=tmp_path, on_tick=silence)
    _standing(run)
    _held(run)
    f = run.result.final_fault
    assert f.kind.value == "comm_lost" and f.joint == "RF_knee" and f.servo_ids == (sid,)
    assert "RF_knee" in f.message and str(sid) in f.message


def test_retry_after_an_abort_completes_the_transition(wall_plan, tmp_path):
    from silvia.commands.run_cmd import ScriptedOperator

    ex = []

    def stop(session, k, t):
        if k == 120 and ex[0].current_label == "round 1":
            ex[0].request_stop()

    run = run_stack(wall_plan, tmp_path=tmp_path, on_tick=stop, executor_out=ex,
                    operator=ScriptedOperator(abort_choices=["retry"]))
    _standing(run)
    assert run.result.completed, run.result.final_fault
    labels = [e["label"] for e in run.events if e["event"] == "round_end"]
    assert labels == ["settle", "round 1", "round 1 retry", "round 2", "spread"]
    last = wall_plan.rounds[-1]
    st = run.states["after hold"]
    for leg in wall_plan.robot.leg_names:
        assert np.linalg.norm(np.asarray(st.toes[leg]) - last.legs[leg].p) <= 0.005


def test_retreat_after_an_abort_returns_to_the_round_start(wall_plan, tmp_path):
    from silvia.commands.run_cmd import ScriptedOperator

    ex = []

    def stop(session, k, t):
        if k == 150 and ex[0].current_label == "round 1":
            ex[0].request_stop()

    run = run_stack(wall_plan, tmp_path=tmp_path, on_tick=stop, executor_out=ex,
                    operator=ScriptedOperator(abort_choices=["retreat"], after_retreat_choice="stop"))
    _standing(run)
    assert not run.result.completed and run.result.exit_code == 3
    labels = [e["label"] for e in run.events if e["event"] == "round_end"]
    assert labels == ["settle", "round 1", "round 1 retreat"]
    start = run.states["settle"]
    back = run.states["round 1 retreat"]
    for leg in wall_plan.robot.leg_names:
        assert np.linalg.norm(np.asarray(back.toes[leg]) - np.asarray(start.toes[leg])) <= 0.002
        assert np.linalg.norm(np.asarray(back.forces[leg]) - np.asarray(start.forces[leg])) <= 0.05 * wall_plan.robot.weight
    assert any(e["event"] == "operator_choice" and e["choice"] == "retreat" for e in run.events)


def test_round_2_again_after_its_retreat_completes_the_transition(wall_plan, tmp_path):
    """Abort round 2 late in its place phase, retreat (the swing toes come down, the load goes back
    onto them), run round 2 again from its start: the unloading ground toes let go as the first
    time (no false slip fall of a toe with no normal force) and the transition completes."""
    from silvia.commands.run_cmd import ScriptedOperator

    ex = []

    def stop(session, k, t):
        if k == 209 and ex[0].current_label == "round 2":
            ex[0].request_stop()

    run = run_stack(wall_plan, tmp_path=tmp_path, on_tick=stop, executor_out=ex, hold_after_s=0.0,
                    operator=ScriptedOperator(abort_choices=["retreat"], after_retreat_choice="retry"))
    _standing(run)
    labels = [e["label"] for e in run.events if e["event"] == "round_end"]
    assert labels == ["settle", "round 1", "round 2", "round 2 retreat", "round 2 retry", "spread"], labels
    assert run.result.completed, run.result.final_fault
    last = wall_plan.rounds[-1]
    st = run.states["spread"]
    for leg in wall_plan.robot.leg_names:
        assert np.linalg.norm(np.asarray(st.toes[leg]) - last.legs[leg].p) <= 0.005
