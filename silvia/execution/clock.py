"""Loop clocks: the same loop runs on wall time (the CLI, hardware) or in lockstep with a simulation.

A clock gives the loop its time (``now()``) and waits for the next absolute deadline
(``wait_until(t)``). Deadlines are absolute (``t0 + k / rate``), so late ticks never push the
schedule back: no drift.

* :class:`RealtimeClock`: ``time.perf_counter``; sleeps to just before the deadline, then spins the
  last ``spin_s`` (a sleep alone wakes up to ~1 ms late on a loaded machine).
* :class:`LockstepClock`: simulated time; ``wait_until(t)`` calls ``advance(t - now)`` (for the
  emulator: step the servos and the robot body by one period), so a test is deterministic and
  runs as fast as the host can compute.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Protocol

__all__ = ["LockstepClock", "LoopClock", "RealtimeClock"]


class LoopClock(Protocol):
    realtime: bool

    def now(self) -> float:
        """Current loop time [s]."""
        ...

    def wait_until(self, t: float) -> None:
        """Return at loop time ``t`` (at once if it has passed)."""
        ...


class RealtimeClock:
    """Wall time (monotonic, high resolution)."""

    realtime = True

    def __init__(self, *, spin_s: float = 0.0003) -> None:
        self.spin_s = spin_s

    def now(self) -> float:
        return time.perf_counter()

    def wait_until(self, t: float) -> None:
        remaining = t - time.perf_counter()
        if remaining > self.spin_s:
            time.sleep(remaining - self.spin_s)
        while time.perf_counter() < t:
            pass


class LockstepClock:
    """Simulated time that moves only when the loop waits: ``advance(dt)`` steps the simulation."""

    realtime = False

    def __init__(self, advance: Callable[[float], None], *, start_s: float = 0.0) -> None:
        self._advance = advance
        self._t = start_s

    def now(self) -> float:
        return self._t

    def wait_until(self, t: float) -> None:
        if t > self._t:
            self._advance(t - self._t)
            self._t = t
