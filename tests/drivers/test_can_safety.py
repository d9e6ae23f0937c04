"""CAN safety channel on python-can's virtual interface (one unique channel per test)."""

from __future__ import annotations

import uuid
from collections.abc import Iterator

import can
import pytest

from drivers.can_safety import (
    ESTOP_ID,
    HEARTBEAT_ID,
    EventKind,
    OperatorStation,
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
        _next(mon, EventKind.MALFORMED)
        assert "treated as STOP" in _next(mon, EventKind.ESTOP).detail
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
