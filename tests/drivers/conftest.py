"""Shared fixtures for the driver tests.

The autouse ``no_leaks`` fixture fails a test that leaves a servo bus open or a thread running:
an open port or a stray emulator thread would make later tests flaky.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from drivers.bus import ServoBus
from silvia.robot import resolve_robot_path

ROBOT_YAML = resolve_robot_path("silvia")


@pytest.fixture(autouse=True)
def no_leaks(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    opened: list[ServoBus] = []
    original_open = ServoBus.open

    def tracking_open(self: ServoBus) -> ServoBus:
        result = original_open(self)
        opened.append(self)
        return result

    monkeypatch.setattr(ServoBus, "open", tracking_open)
    threads_before = set(threading.enumerate())
    yield
    leaked_buses = [b for b in opened if b.is_open]
    for b in leaked_buses:
        b.close()
    deadline = time.monotonic() + 3.0
    while True:
        extra = [t for t in threading.enumerate() if t not in threads_before and t.is_alive()]
        if not extra or time.monotonic() > deadline:
            break
        time.sleep(0.01)
    problems = []
    if leaked_buses:
        problems.append(f"servo bus(es) left open: {[b.describe_port() for b in leaked_buses]}")
    if extra:
        problems.append(f"thread(s) left running: {[t.name for t in extra]}")
    if problems:
        pytest.fail("; ".join(problems))


@pytest.fixture
def robot_yaml() -> Path:
    return ROBOT_YAML


class FakeClock:
    """A settable clock [s] for loss-window tests (the joint layer takes ``clock=``)."""

    def __init__(self, t: float = 0.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


@pytest.fixture
def fake_clock() -> FakeClock:
    return FakeClock(10.0)


@pytest.fixture
def servo_map():
    from drivers.servo_map import load_servo_map

    return load_servo_map(ROBOT_YAML)


@pytest.fixture
def make_emulator():
    """``make_emulator(**kw)`` -> a started emulator (deterministic clock), stopped after the test."""
    from drivers.emulator import emulator_for_robot

    started = []

    def make(**kw):
        kw.setdefault("realtime", False)
        emu = emulator_for_robot(ROBOT_YAML, **kw)
        emu.start()
        started.append(emu)
        return emu

    yield make
    for emu in started:
        emu.stop()


@pytest.fixture
def emu(make_emulator):
    return make_emulator()


@pytest.fixture
def sdk_bus(emu):
    """dynamixel-sdk connected to the emulator's pty, exactly as to a U2D2."""
    from drivers.dynamixel.sdk_bus import DynamixelSdkBus

    with DynamixelSdkBus(emu.port, 1_000_000, num_retry=1) as bus:
        yield bus


@pytest.fixture
def joints(sdk_bus, servo_map):
    """The 18 joints, brought up (torque still off)."""
    from drivers.joints import JointBus

    j = JointBus(sdk_bus, servo_map)
    j.bring_up()
    return j
