"""Joint layer under the fault campaign of issue 11, and hold() / the owner thread of issue 6."""

from __future__ import annotations

import re
import threading

import pytest

from drivers.dynamixel.sdk_bus import DynamixelSdkBus
from drivers.emulator import FaultPlan
from drivers.dynamixel.tables import HW_ERR_INPUT_VOLTAGE, HW_ERR_OVERHEATING, Reg
from drivers.errors import DriverError, ServoFaultError, ServoLostError
from drivers.fault_text import FAULT_KINDS, fault_advice
from drivers.joints import JointBus


def test_hold_resends_the_last_goals_and_never_touches_torque(joints, emu) -> None:
    joints.enable_torque(["LF_knee"])
    goals = joints.goals_rad()
    goals["LF_knee"] += 0.1
    joints.command({"LF_knee": goals["LF_knee"]})
    joints.bus.ping(1)
    want = {sid: emu.servo(sid).read(Reg.GOAL_POSITION) for sid in emu.servo_ids}
    torque = {sid: emu.servo(sid).read(Reg.TORQUE_ENABLE) for sid in emu.servo_ids}
    for sid in (1, 2, 3, 30):              # as if a sync write had been lost or a goal overwritten
        emu.servo(sid).poke(Reg.GOAL_POSITION, want[sid] + 200)
    held = joints.hold()
    joints.bus.ping(1)                      # the emulator handles requests in order: the sync write is in
    assert held == pytest.approx(goals, abs=2 * 3.1416 / 4096)
    assert {sid: emu.servo(sid).read(Reg.GOAL_POSITION) for sid in emu.servo_ids} == want
    assert {sid: emu.servo(sid).read(Reg.TORQUE_ENABLE) for sid in emu.servo_ids} == torque
    knee = joints.map.joint("LF_knee").servo_ids
    assert all(torque[sid] == 1 for sid in knee) and sum(torque.values()) == 2   # LF_knee on, the rest off


def test_a_call_from_another_thread_names_both_threads(joints) -> None:
    caught: list[BaseException] = []

    def intruder() -> None:
        try:
            joints.hold()
        except BaseException as e:  # noqa: BLE001 - handed to the test thread
            caught.append(e)

    t = threading.Thread(target=intruder, name="intruder")
    t.start()
    t.join(5)
    assert len(caught) == 1 and isinstance(caught[0], DriverError)
    msg = str(caught[0])
    assert "'intruder'" in msg and repr(threading.current_thread().name) in msg and "one thread" in msg
    joints.hold()                                   # the owner still may


@pytest.mark.parametrize("seed", range(3))
def test_bring_up_survives_corrupted_and_lost_replies(emu, servo_map, seed: int) -> None:
    """3 % corrupted + 3 % lost replies (the 20-seed campaign is scripts/bench_bringup.py)."""
    emu.faults.apply_plan(FaultPlan(seed=seed, drop_rate=0.03, corrupt_rate=0.03))
    with DynamixelSdkBus(emu.port, 1_000_000, num_retry=servo_map.monitor.num_retry) as bus:
        report = JointBus(bus, servo_map).bring_up()
    assert len(report.servos) == 36


def test_corrupted_status_return_level_reply_is_retried(emu, servo_map) -> None:
    """The SRL write is bring-up's first write; one bad CRC in its reply used to refuse it all."""
    with DynamixelSdkBus(emu.port, 1_000_000, num_retry=2) as bus:
        orig = bus.write_raw
        hit: list[int] = []

        def write_raw(servo_id, address, data, **kw):        # corrupt exactly that write's reply
            if address == Reg.STATUS_RETURN_LEVEL.address and servo_id == 1 and not hit:
                hit.append(servo_id)
                emu.faults.corrupt_next(1, 1)
            return orig(servo_id, address, data, **kw)

        bus.write_raw = write_raw
        report = JointBus(bus, servo_map).bring_up()
        assert hit and emu.faults.corrupted == 1 and bus.comm_stats()[1].corrupt == 1
    assert len(report.servos) == 36


def test_every_fault_kind_has_its_own_text_and_no_unloaded_advice_to_reboot() -> None:
    texts = {k.cause for k in FAULT_KINDS.values()}
    assert len(texts) == len(FAULT_KINDS) == 5
    for bit, kind in FAULT_KINDS.items():
        advice = kind.advice.lower()
        assert "disable" not in advice and "torque off" not in advice
        if "reboot" in advice:
            assert "only once that joint carries no load" in advice
    # input voltage is not in the factory Shutdown mask (52): the servo still holds
    assert "still holds torque" in fault_advice(HW_ERR_INPUT_VOLTAGE)
    assert "switched that servo's torque off" in fault_advice(HW_ERR_OVERHEATING)
    assert "switched that servo's torque off" in fault_advice(HW_ERR_INPUT_VOLTAGE, shutdown_mask=0x35)


def test_input_voltage_fault_says_torque_is_still_on(joints, emu) -> None:
    joints.enable_torque()
    emu.faults.voltage_sag(9.0, ids=[7])
    emu.advance(0.05)
    frame = joints.read_telemetry()
    assert frame["LM_hip_yaw"].hardware_error & HW_ERR_INPUT_VOLTAGE
    assert emu.servo(7).read(Reg.TORQUE_ENABLE) == 1           # the firmware keeps torque on
    with pytest.raises(ServoFaultError) as info:
        frame.raise_for_faults()
    msg = str(info.value)
    assert "still holds torque" in msg and "switched that servo's torque off" not in msg
    assert "and reboot it" not in msg


def test_real_overheat_is_not_called_a_stuck_sensor(joints, emu) -> None:
    joints.enable_torque()
    emu.faults.overheat(23)
    emu.advance(0.05)
    frame = joints.read_telemetry()
    j = next(t for t in frame.joints.values() if 23 in t.servo_ids)
    assert j.hardware_error & HW_ERR_OVERHEATING
    assert not j.temperature_suspect
    assert not any("stuck sensor" in p for p in frame.problems())


def test_a_servo_sending_only_corrupted_replies_is_not_called_silent(sdk_bus, emu, servo_map, fake_clock) -> None:
    from dataclasses import replace

    fast = replace(servo_map, monitor=replace(servo_map.monitor, num_retry=0, loss_window_s=0.25))
    j = JointBus(sdk_bus, fast, clock=fake_clock)
    j.bring_up()
    emu.faults.corrupt_crc(1.0, ids=[11])
    fake_clock.t = 10.4
    frame = j.read_telemetry()
    assert frame["LM_knee"].lost
    with pytest.raises(ServoLostError, match=re.escape("[11] answering only with corrupted replies")):
        frame.raise_for_faults()
    assert "silent" not in " ".join(frame.problems())


def test_a_lost_reply_mid_sync_read_keeps_the_replies_after_it(joints, sdk_bus, emu) -> None:
    """Replies come in list order: one from a later servo proves the lost one; the read goes on
    and only the lost servo is asked again (one small request, no timeout for the rest)."""
    before_ok = {sid: s.ok for sid, s in sdk_bus.comm_stats().items()}
    requests, replies = emu.stats.requests, emu.stats.replies
    emu.faults.drop_next(5, 1)
    frame = joints.read_telemetry()
    assert not frame.failed and all(t.healthy for t in frame.joints.values())
    after = sdk_bus.comm_stats()
    assert emu.stats.requests - requests == 2                   # the read, then [5] alone
    assert emu.stats.replies - replies == 36                    # 35 + 1: nobody after 5 was asked again
    assert after[5].timeouts == 1 and after[6].ok == before_ok[6] + 1 and after[36].ok == before_ok[36] + 1
