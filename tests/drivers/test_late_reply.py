"""A status packet that arrives after its timeout is never taken as the answer to a later request.

Protocol 2.0 status packets carry no sequence number: a late reply that lands in the next
transaction of the same servo and length looks exactly like the fresh answer. The emulator's
``late_replies`` fault (``FaultInjector.delay_next``) holds a reply until the next request
arrives and sends it, in the same write, just before that request's replies: the worst case,
byte for byte, and deterministic (lockstep emulator, no timing in the assertions).
"""

from __future__ import annotations

import pytest

from drivers.dynamixel.sdk_bus import DynamixelSdkBus
from drivers.dynamixel.tables import INDIRECT_DATA_1, Reg
from drivers.emulator.faults import parse_fault_plan
from drivers.errors import CommTimeout
from drivers.joints import TELEMETRY_LENGTH
from silvia.errors import ConfigError

LATENCY_MS = 50.0       # reply timeout ~0.1 s: a held reply costs that; a loaded host rarely exceeds it


def _move(emu, sid: int, d_rad: float) -> int:
    """Turn the shaft of servo ``sid`` by ``d_rad`` now; its new raw Present Position."""
    with emu.lock:
        shaft = emu.shaft(sid)
        shaft.angle_rad += d_rad
        shaft.refresh(emu.sim_time_s)
        return int(emu.servo(sid).read(Reg.PRESENT_POSITION))


def _raw(frame, sid: int):
    for j in frame.joints.values():
        for s in j.servos:
            if s.servo_id == sid:
                return s
    raise AssertionError(f"servo {sid} not in the frame")


def test_a_late_reply_is_not_taken_as_the_next_reads_answer(emu) -> None:
    with DynamixelSdkBus(emu.port, 1_000_000, num_retry=0, latency_ms=LATENCY_MS) as bus:
        old = bus.read(5, Reg.PRESENT_POSITION)
        emu.faults.delay_next(5)
        with pytest.raises(CommTimeout, match=r"id 5"):
            bus.read(5, Reg.PRESENT_POSITION)
        new = _move(emu, 5, 0.2)
        assert new != old
        # the late 4-byte reply (old position) arrives first in this transaction
        assert bus.read(5, Reg.PRESENT_POSITION, num_retry=3) == new
        assert bus.read(5, Reg.PRESENT_POSITION) == new          # and nothing is left over for later
    assert emu.faults.delayed == 1


def test_a_late_read_reply_is_not_taken_as_a_writes_acknowledgement(emu) -> None:
    """The SDK's writeTxRx would take the late 4-byte read status as the write's empty one."""
    with DynamixelSdkBus(emu.port, 1_000_000, num_retry=0, latency_ms=LATENCY_MS) as bus:
        emu.faults.delay_next(5)
        with pytest.raises(CommTimeout):
            bus.read(5, Reg.PRESENT_POSITION)
        corrupt = bus.comm_stats()[5].corrupt
        bus.write(5, Reg.GOAL_POSITION, 2100, num_retry=3)
        assert bus.comm_stats()[5].corrupt > corrupt            # the stale status was refused, not taken
        assert bus.read(5, Reg.GOAL_POSITION) == 2100


def test_a_timed_late_reply_goes_out_when_its_simulated_delay_has_passed(emu) -> None:
    """``delay_s``: written by the serve thread once simulated time has moved past it (lockstep:
    ``advance``), into an idle line; the next read still gets the present position."""
    import time

    with DynamixelSdkBus(emu.port, 1_000_000, num_retry=0, latency_ms=LATENCY_MS) as bus:
        emu.faults.delay_next(5, delay_s=0.05)
        with pytest.raises(CommTimeout):
            bus.read(5, Reg.PRESENT_POSITION)
        out = emu.stats.bytes_out
        emu.advance(0.06)
        deadline = time.monotonic() + 10.0          # generous: the serve thread polls every few ms
        while emu.stats.bytes_out == out and time.monotonic() < deadline:
            time.sleep(0.005)
        assert emu.stats.bytes_out == out + 15      # the late 4-byte read status, on the wire now
        new = _move(emu, 5, -0.1)
        assert bus.read(5, Reg.PRESENT_POSITION, num_retry=3) == new


@pytest.mark.parametrize("where", ["alone", "last"])
def test_a_late_telemetry_reply_is_never_the_next_frames_sample(joints, sdk_bus, emu, where: str) -> None:
    """The executor's telemetry: a servo whose reply came after the read gave up is read fresh
    (or reported stale) next cycle, never with the old cycle's values. ``alone``: the late reply
    is to a read of that servo alone (a retry), the next read is the full frame; ``last``: the
    last servo of the full read is late."""
    ids = list(joints.map.servo_ids)
    sid = ids[0] if where == "alone" else ids[-1]
    emu.faults.delay_next(sid)
    result = sdk_bus.sync_read(INDIRECT_DATA_1, TELEMETRY_LENGTH, [sid] if where == "alone" else ids,
                               num_retry=0)
    assert sid in result.failed
    new = _move(emu, sid, 0.2)
    frame = joints.read_telemetry()
    s = _raw(frame, sid)
    assert s.fresh, frame.failed
    assert s.raw_position == new
    for other in ids:                       # nobody else got an old block either
        t = _raw(frame, other)
        if t.fresh:
            with emu.lock:
                assert t.raw_position == emu.servo(other).read(Reg.PRESENT_POSITION)


def test_a_dead_servo_still_fails_fast_and_is_named(joints, sdk_bus, emu) -> None:
    """Recovery after a failure adds no transaction: a silent servo costs its tries and no more."""
    n = joints.map.monitor.num_retry
    emu.faults.silence(7)
    requests = emu.stats.requests
    frame = joints.read_telemetry()
    assert set(frame.failed) == {7}
    assert emu.stats.requests - requests == 1 + n          # the read, then [7] alone n times
    assert any("LM_hip_yaw" in p and "stale" in p for p in frame.problems())
    requests = emu.stats.requests
    with pytest.raises(CommTimeout, match=r"id 7 \(LM_hip_yaw, servo 1 of 2\).*after 2 tries") as e:
        sdk_bus.read(7, Reg.PRESENT_POSITION, num_retry=1)
    assert e.value.servo_id == 7
    assert emu.stats.requests - requests == 2
    frame = joints.read_telemetry()                         # the others stay fresh
    assert all(s.fresh for j in frame.joints.values() for s in j.servos if s.servo_id != 7)


def test_a_flaky_bus_recovers_and_never_serves_an_old_sample(joints, sdk_bus, emu) -> None:
    """Late, lost and corrupted replies at random: every fresh sample is the present truth, and
    once the faults stop the next frame is complete."""
    ids = list(joints.map.servo_ids)
    emu.faults.delay_replies(0.02)
    emu.faults.drop_replies(0.01)
    emu.faults.corrupt_crc(0.01)
    for cycle in range(12):
        for sid in ids[cycle % 6::6]:
            _move(emu, sid, 0.01 * (1 + cycle % 3))
        frame = joints.read_telemetry()
        with emu.lock:
            truth = {sid: emu.servo(sid).read(Reg.PRESENT_POSITION) for sid in ids}
        for sid in ids:
            s = _raw(frame, sid)
            if s.fresh:
                assert s.raw_position == truth[sid], f"cycle {cycle}: servo {sid} served an old sample"
    assert emu.faults.delayed > 0 and sdk_bus.recovery.settles > 0
    emu.faults.delay_replies(0.0)
    emu.faults.drop_replies(0.0)
    emu.faults.corrupt_crc(0.0)
    frame = joints.read_telemetry()
    assert not frame.failed and all(s.fresh for j in frame.joints.values() for s in j.servos)


def test_late_replies_in_a_faults_file_are_validated_by_field(emu) -> None:
    plan = parse_fault_plan({"late_replies": {"rate": 0.1, "ids": [3], "delay_s": 0.05}})
    assert (plan.late_rate, plan.late_ids, plan.late_delay_s) == (0.1, (3,), 0.05)
    assert parse_fault_plan({"late_replies": {"rate": 0.1}}).late_delay_s is None
    for bad, field in (({"rate": 0.1, "delay_s": -1}, "late_replies.delay_s"),
                       ({"rate": 2}, "late_replies.rate"),
                       ({"rate": 0.1, "after": 1}, "late_replies")):
        with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
            parse_fault_plan({"late_replies": bad}, source="f.yaml")
    with pytest.raises(ConfigError, match=r"late_replies\.ids\[0\]"):
        emu.faults.apply_plan(parse_fault_plan({"late_replies": {"rate": 0.1, "ids": [99]}}))
    with pytest.raises(ValueError, match="delay_s"):
        emu.faults.delay_next(3, delay_s=0.0)
