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

ROBOT_YAML = Path(__file__).resolve().parents[2] / "silvia" / "robots" / "silvia.yaml"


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
