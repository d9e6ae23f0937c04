"""CAN safety channel on python-can's virtual interface (one unique channel per test)."""

from __future__ import annotations

import threading
import time
import uuid
from collections.abc import Iterator

import can
import pytest

from drivers.can_safety import (
    ESTOP_ID,
    HEARTBEAT_ID,
    EventKind,
    EventQueue,
    OperatorStation,
    SafetyEvent,
    SafetyMonitor,
    decode_toe_force,
    encode_estop,
    encode_heartbeat,
    encode_toe_force,
)


class FakeClock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


@pytest.fixture
def channel() -> str:
    return f"safety-{uuid.uuid4().hex}"


@pytest.fixture
def buses(channel: str) -> Iterator[tuple[can.BusABC, can.BusABC]]:
    robot = can.Bus(interface="virtual", channel=channel)
    operator = can.Bus(interface="virtual", channel=channel)
    yield robot, operator
    operator.shutdown()
    robot.shutdown()


def _next(mon: SafetyMonitor, kind: EventKind, timeout: float = 2.0):
    while True:
        e = mon.get_event(timeout)
        assert e is not None, f"no {kind} event within {timeout} s"
        if e.kind is kind:
            return e


def test_frame_layouts_match_the_documented_table() -> None:
    assert encode_estop(True, 7).arbitration_id == ESTOP_ID == 0x001
    assert bytes(encode_estop(True, 7).data) == bytes([0xA5, 7])
    assert bytes(encode_estop(False, 8).data) == bytes([0x5A, 8])
    hb = encode_heartbeat(300, estop_pressed=True)
    assert hb.arbitration_id == HEARTBEAT_ID and not hb.is_extended_id
    assert bytes(hb.data) == bytes([300 & 0xFF, 0x01])
    toe = encode_toe_force("RM", (1.5, -2.25, 80.0), contact=True, counter=3)
    assert toe.arbitration_id == 0x104 and len(toe.data) == 8
    assert bytes(toe.data[:2]) == (150).to_bytes(2, "little", signed=True)
    back = decode_toe_force(toe, 0.0)
    assert back.leg == "RM" and back.force_n == pytest.approx((1.5, -2.25, 80.0)) and back.contact
    with pytest.raises(ValueError, match="does not fit"):
        encode_toe_force("LF", (400.0, 0, 0), contact=False)


def test_estop_latches_until_release_and_heartbeat_flag_holds_it(buses) -> None:
    robot, operator = buses
    clock = FakeClock()
    with SafetyMonitor(robot, heartbeat_timeout_s=0.5, clock=clock, watchdog=False) as mon:
        operator.send(encode_heartbeat(1))
        _next(mon, EventKind.HEARTBEAT_OK)
        assert mon.state().safe_to_move
        operator.send(encode_estop(True, 1))
        assert "STOP" in _next(mon, EventKind.ESTOP).detail
        assert not mon.state().safe_to_move
        operator.send(encode_heartbeat(2, estop_pressed=True))
        operator.send(encode_estop(False, 2))          # button still pressed per heartbeat: ignored
        operator.send(encode_heartbeat(3, estop_pressed=False))
        operator.send(encode_estop(False, 3))
        _next(mon, EventKind.ESTOP_RELEASED)
        assert mon.state().safe_to_move


def test_malformed_estop_frame_is_treated_as_stop(buses) -> None:
    robot, operator = buses
    with SafetyMonitor(robot, heartbeat_timeout_s=0.5, watchdog=False) as mon:
        operator.send(can.Message(arbitration_id=ESTOP_ID, is_extended_id=False, data=[0x00]))
        got = {e.kind: e for e in (mon.get_event(2.0), mon.get_event(2.0))}   # the ESTOP is served first
        assert set(got) == {EventKind.MALFORMED, EventKind.ESTOP}
        assert "treated as STOP" in got[EventKind.ESTOP].detail
        assert mon.state().estop and mon.state().malformed_frames == 1


def test_heartbeat_loss_after_timeout_and_repeated_counter_is_not_life(buses) -> None:
    robot, operator = buses
    clock = FakeClock()
    with SafetyMonitor(robot, heartbeat_timeout_s=0.2, clock=clock, watchdog=False) as mon:
        mon.check_heartbeat()
        assert mon.get_event(0.05) is None           # not yet timed out since start
        operator.send(encode_heartbeat(5))
        _next(mon, EventKind.HEARTBEAT_OK)
        clock.t += 0.15
        mon.on_message_received(encode_heartbeat(5))   # same counter: a frozen sender, not a heartbeat
        mon.on_message_received(encode_heartbeat(5))
        assert mon.state().heartbeats == 1
        clock.t += 0.1
        mon.check_heartbeat()
        lost = _next(mon, EventKind.HEARTBEAT_LOST)
        assert "0.250 s" in lost.detail
        assert not mon.state().heartbeat_ok
        mon.check_heartbeat()                        # reported once, not every check
        assert mon.get_event(0.05) is None
        operator.send(encode_heartbeat(6))
        _next(mon, EventKind.HEARTBEAT_OK)
        assert mon.state().heartbeat_ok


def test_toe_force_frames_update_state_and_sensor_fault_is_an_event(buses) -> None:
    robot, operator = buses
    with SafetyMonitor(robot, watchdog=False) as mon:
        operator.send(encode_toe_force("LF", (0.0, 0.0, 12.34), contact=True))
        operator.send(encode_toe_force("RR", (0.0, 0.0, 0.0), contact=False, sensor_fault=True))
        e = _next(mon, EventKind.TOE_SENSOR_FAULT)
        assert "RR" in e.detail
        st = mon.state()
        assert st.toe_forces["LF"].force_n[2] == pytest.approx(12.34) and st.toe_forces["LF"].contact
        assert st.toe_forces["RR"].sensor_fault


def test_operator_station_heartbeat_and_estop_end_to_end(buses) -> None:
    """Real threads: the station's send_periodic heartbeat keeps the monitor happy; stopping it is loss."""
    robot, operator = buses
    seen: list[EventKind] = []
    with SafetyMonitor(robot, heartbeat_timeout_s=0.3, on_event=lambda e: seen.append(e.kind)) as mon:
        station = OperatorStation(operator, period_s=0.01)
        with station:
            _next(mon, EventKind.HEARTBEAT_OK)
            station.press_estop()
            _next(mon, EventKind.ESTOP)
            station.release_estop()
            _next(mon, EventKind.ESTOP_RELEASED)
            assert mon.state().heartbeats >= 2
        _next(mon, EventKind.HEARTBEAT_LOST, timeout=3.0)
        assert not mon.state().safe_to_move
    assert EventKind.HEARTBEAT_OK in seen and seen[-1] is EventKind.HEARTBEAT_LOST   # callback saw them too


# -- issue 11: ordering, bounds, heartbeat flag -------------------------------------------------
def _malformed_toe() -> can.Message:
    return can.Message(arbitration_id=0x100, is_extended_id=False, data=[1, 2, 3])


def test_estop_is_delivered_ahead_of_queued_events_off_the_receive_thread(buses) -> None:
    robot, _ = buses
    gate = threading.Event()
    seen: list[tuple[EventKind, str]] = []

    def slow_consumer(e) -> None:
        gate.wait(5.0)                      # the first callback blocks until the burst is queued
        seen.append((e.kind, threading.current_thread().name))

    with SafetyMonitor(robot, watchdog=False, on_event=slow_consumer, queue_capacity=64) as mon:
        receive = threading.current_thread().name          # we play the receive thread here
        for _ in range(1000):
            mon.on_message_received(_malformed_toe())
        mon.on_message_received(encode_estop(True, 1))
        assert mon.state().estop                            # state shows it at once
        gate.set()
        deadline = time.monotonic() + 5.0
        while not any(k is EventKind.ESTOP for k, _ in seen) and time.monotonic() < deadline:
            time.sleep(0.01)
    kinds = [k for k, _ in seen]
    assert EventKind.ESTOP in kinds and kinds.index(EventKind.ESTOP) <= 1   # at most the blocked one before it
    assert all(name != receive for _, name in seen)
    assert len(seen) <= 64 + 2                              # bounded: the rest was dropped and counted
    assert mon.state().dropped_events >= 1000 - 64 - 1


def test_event_queue_never_drops_an_estop() -> None:
    q = EventQueue(capacity=2, priority_capacity=3)
    for k in range(10):
        q.put(SafetyEvent(EventKind.MALFORMED, k, "x"))
    q.put(SafetyEvent(EventKind.ESTOP, 1, "stop"))
    for k in range(10):
        q.put(SafetyEvent(EventKind.HEARTBEAT_OK, k, "ok"))
    out = []
    while (e := q.get(0)) is not None:
        out.append(e.kind)
    assert out[0] is EventKind.ESTOP and out.count(EventKind.MALFORMED) == 2 and len(out) == 5
    assert q.dropped == 8 + 8


def test_heartbeat_estop_flag_is_honoured_in_stale_and_malformed_frames() -> None:
    bus = can.Bus(interface="virtual", channel=f"hb-{uuid.uuid4().hex}")
    try:
        stale = encode_heartbeat(5, estop_pressed=True)                       # counter did not advance
        wrong_length = can.Message(arbitration_id=HEARTBEAT_ID, is_extended_id=False, data=[6, 1, 0])
        for second in (stale, wrong_length):
            mon = SafetyMonitor(bus, watchdog=False)
            mon.on_message_received(encode_heartbeat(5))
            mon.on_message_received(second)
            assert mon.state().estop, second
    finally:
        bus.shutdown()


def test_replaying_two_heartbeats_alternately_is_a_lost_link() -> None:
    bus = can.Bus(interface="virtual", channel=f"hb-{uuid.uuid4().hex}")
    try:
        clock = FakeClock()
        mon = SafetyMonitor(bus, heartbeat_timeout_s=0.2, clock=clock, watchdog=False)
        mon._started_at = clock.t
        a, b = encode_heartbeat(40), encode_heartbeat(41)
        for k in range(20):
            mon.on_message_received(a if k % 2 == 0 else b)
            clock.t += 0.05
            mon.check_heartbeat()
        st = mon.state()
        assert not st.heartbeat_ok and st.heartbeats == 2 and st.stale_heartbeats == 18
        kinds = [e.kind for e in iter(lambda: mon.get_event(0), None)]
        assert EventKind.HEARTBEAT_LOST in kinds
    finally:
        bus.shutdown()
