"""Fixtures for the calibration routines on the emulator (lockstep, deterministic).

Every test builds its emulator with hidden per-servo truths (overrides) and tears it down; the
autouse leak check fails a test that leaves a bus open or a thread running.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

import pytest

from drivers.dynamixel.sdk_bus import DynamixelSdkBus
from drivers.joints import JointBus
from drivers.servo_map import load_servo_map
from silvia.robot import load_robot


@pytest.fixture(autouse=True)
def no_leaks() -> Iterator[None]:
    before = set(threading.enumerate())
    yield
    deadline = time.monotonic() + 3.0
    while True:
        extra = [t for t in threading.enumerate() if t not in before and t.is_alive()]
        if not extra or time.monotonic() > deadline:
            break
        time.sleep(0.01)
    if extra:
        pytest.fail(f"thread(s) left running: {[t.name for t in extra]}")


@pytest.fixture(scope="session")
def robot():
    return load_robot("silvia")


class Collect:
    """A rig output that keeps the progress lines."""

    def __init__(self) -> None:
        self.lines: list[str] = []

    def __call__(self, text: str) -> None:
        self.lines.append(text)


@contextmanager
def joint_bus(emulator, robot, calibration=None, torque_joints=None):
    """JointBus on the emulator's port, brought up, torque on for ``torque_joints`` (default all)."""
    port = emulator.start() if not emulator.running else emulator.port
    try:
        smap = load_servo_map(robot.source, calibration)
        # a lockstep emulator's reply latency: host load cannot time out a healthy servo
        with DynamixelSdkBus(port, smap.bus.baud_rate, num_retry=1, latency_ms=emulator.reply_latency_ms) as bus:
            j = JointBus(bus, smap)
            j.bring_up()
            j.enable_torque(torque_joints)
            yield j
    finally:
        emulator.stop()


@pytest.fixture
def tools():
    """(Collect, joint_bus) for the routine tests."""
    return Collect, joint_bus
