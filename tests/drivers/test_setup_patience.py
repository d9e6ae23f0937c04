"""A loaded host must not refuse a healthy robot: what the flaky-under-load tests showed.

* The SDK reads, finds a reply incomplete, THEN tests its clock: a thread descheduled in between
  declared a timeout with the reply already waiting. The port now reads waiting bytes first.
* Bring-up and enable_torque are not on the control loop's clock: a transaction that times out is
  tried again for SETUP_PATIENCE_S once the bus has answered (the first servo too, in a second
  pass), so replies starved for longer than 6 tries x 34 ms do not refuse the robot; a servo that
  never answers still does. Lost replies are emulator faults here (deterministic), not load.
"""

from __future__ import annotations

import os
import select
import tty

import pytest

from drivers.dynamixel.sdk_bus import DynamixelSdkBus, _PortHandler
from drivers.errors import BringUpError
from drivers.joints import BRING_UP_RETRIES, JointBus


def test_a_reply_waiting_in_the_buffer_is_not_a_timeout():
    master, slave = os.openpty()
    tty.setraw(slave)
    port = _PortHandler(os.ttyname(slave))
    try:
        assert port.setBaudRate(1_000_000)
        port.packet_start_time = port.getCurrentTime() - 50.0     # 50 ms ago ...
        port.packet_timeout = 34.0                               # ... with a 34 ms timeout
        assert port.isPacketTimeout()                            # nothing arrived: timed out
        port.packet_start_time, port.packet_timeout = port.getCurrentTime() - 50.0, 34.0
        os.write(master, b"\xff\xff\xfd\x00")                    # the reply came while we were away
        select.select([port.ser.fileno()], [], [], 10.0)         # (the pty delivers it asynchronously)
        assert not port.isPacketTimeout()
        assert port.readPort(4) == b"\xff\xff\xfd\x00"
        port.packet_start_time, port.packet_timeout = port.getCurrentTime() - 400.0, 34.0
        os.write(master, b"\x00")                                # bounded: a stream of garbage still times out
        select.select([port.ser.fileno()], [], [], 10.0)
        assert port.isPacketTimeout()
    finally:
        port.closePort()
        os.close(master)
        os.close(slave)


@pytest.mark.parametrize("servo_id", [1, 5], ids=["first servo", "later servo"])
def test_bring_up_outlasts_replies_lost_for_longer_than_its_retries(make_emulator, servo_map, servo_id):
    emu = make_emulator()
    emu.faults.drop_next(servo_id, BRING_UP_RETRIES + 3)   # more than a whole round of retries lost
    with DynamixelSdkBus(emu.port, 1_000_000, num_retry=1) as bus:
        j = JointBus(bus, servo_map)
        j.bring_up()
        j.enable_torque()
    assert all(emu.servo(i).torque_enabled for i in emu.servo_ids)


def test_a_silent_servo_still_refuses_bring_up(make_emulator, servo_map):
    emu = make_emulator()
    emu.faults.silence(7)
    with DynamixelSdkBus(emu.port, 1_000_000, num_retry=1) as bus:
        with pytest.raises(BringUpError, match="id 7 .*no reply to ping"):
            JointBus(bus, servo_map).bring_up()
