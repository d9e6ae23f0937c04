"""Per-tick statistics of the streaming loop: period, jitter, compute time (split), overruns.

Times are recorded per tick in preallocated-size lists of floats (no allocation per tick beyond a
list append); :meth:`TickStats.summary` turns them into percentiles. ``jitter`` is the lateness
of a tick's start against its absolute deadline; ``compute`` is the wall time of the tick's work
(trajectory sample, packet build and sync write, telemetry read, monitors) whatever the clock.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["StatsSummary", "TickStats"]

PARTS = ("sample", "command", "telemetry", "monitors")


@dataclass
class StatsSummary:
    ticks: int
    rate_hz: float                       # achieved: ticks / (last start - first start)
    period_s: dict[str, float]           # p50, p99, max
    jitter_s: dict[str, float]           # p50, p99, max of start - deadline
    compute_s: dict[str, float]          # p50, p99, max of the whole tick's work
    parts_s: dict[str, dict[str, float]]  # per part: p50, p99, max
    overruns: int                        # ticks whose work ended after the next deadline (wall clock only)
    slips: int = 0                       # times the schedule was shifted (a tick > one period late)

    def as_dict(self) -> dict[str, object]:
        return {"ticks": self.ticks, "rate_hz": self.rate_hz, "period_s": self.period_s, "jitter_s": self.jitter_s,
                "compute_s": self.compute_s, "parts_s": self.parts_s, "overruns": self.overruns,
                "slips": self.slips}


def _pct(x: np.ndarray) -> dict[str, float]:
    if x.size == 0:
        return {"p50": float("nan"), "p99": float("nan"), "max": float("nan")}
    return {"p50": float(np.percentile(x, 50)), "p99": float(np.percentile(x, 99)), "max": float(np.max(x))}


@dataclass
class TickStats:
    """Collects one record per tick; ``period_s`` is the nominal period."""

    period_s: float
    realtime: bool = True                # overruns mean something only on wall time
    starts: list[float] = field(default_factory=list)
    lateness: list[float] = field(default_factory=list)
    compute: list[float] = field(default_factory=list)
    parts: dict[str, list[float]] = field(default_factory=lambda: {p: [] for p in PARTS})
    overruns: int = 0
    slips: int = 0                       # schedule shifts: a tick more than one period late

    def record(self, start: float, deadline: float, compute_s: float, parts: dict[str, float]) -> None:
        self.starts.append(start)
        self.lateness.append(start - deadline)
        self.compute.append(compute_s)
        for p in PARTS:
            self.parts[p].append(parts.get(p, 0.0))
        if self.realtime and start + compute_s > deadline + self.period_s:
            self.overruns += 1

    def recent_rate_hz(self, window: int = 50) -> float:
        """Rate over the last ``window`` ticks (for the live display)."""
        if len(self.starts) < 2:
            return float("nan")
        s = self.starts[-window:]
        return (len(s) - 1) / (s[-1] - s[0]) if s[-1] > s[0] else float("nan")

    def summary(self) -> StatsSummary:
        starts = np.asarray(self.starts)
        periods = np.diff(starts) if starts.size > 1 else np.empty(0)
        span = starts[-1] - starts[0] if starts.size > 1 else 0.0
        return StatsSummary(
            ticks=int(starts.size), rate_hz=float((starts.size - 1) / span) if span > 0 else float("nan"),
            period_s=_pct(periods), jitter_s=_pct(np.asarray(self.lateness)), compute_s=_pct(np.asarray(self.compute)),
            parts_s={p: _pct(np.asarray(v)) for p, v in self.parts.items()}, overruns=self.overruns, slips=self.slips)
