"""The run's JSONL event log: one JSON object per line, written so that a killed process leaves a
log that parses up to its last line.

Each event is written with ONE ``os.write`` of a complete line on a file opened with
``O_APPEND`` (no user-space buffer that a SIGKILL could lose half of, and no half line left
behind by a buffer flushed mid-line). :meth:`EventLog.sync` fsyncs; the executor calls it at
every round boundary and every abort, so those survive a power cut too.

Every line has ``event`` (its kind), ``seq`` (0, 1, ...), ``wall_time`` (UTC ISO 8601) and
``t`` (loop time [s]) when the loop gives one. Kinds: ``run_start`` (plan, robot, calibration
with sha256), ``round_start``, ``phase``, ``telemetry`` (decimated), ``warning``, ``abort``,
``hold``, ``operator_choice``, ``round_end``, ``run_end``.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["EventLog", "read_event_log"]


def _default(x: Any) -> Any:
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if hasattr(x, "as_dict"):
        return x.as_dict()
    if hasattr(x, "value") and isinstance(getattr(x, "value"), str):   # enums
        return x.value
    if isinstance(x, Path):
        return str(x)
    raise TypeError(f"{type(x).__name__} is not JSON serialisable")


def _clean(x: Any) -> Any:
    """JSON has no NaN or infinity: they become null."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    return x


class EventLog:
    """Append-only JSONL log. ``path=None`` keeps the events in memory only (``.events``)."""

    def __init__(self, path: str | os.PathLike[str] | None, *, keep_in_memory: bool = False) -> None:
        self.path = Path(path) if path is not None else None
        self._fd: int | None = None
        self._seq = 0
        self.events: list[dict[str, Any]] | None = [] if (keep_in_memory or path is None) else None
        if self.path is not None:
            if not self.path.parent.exists():
                from silvia.errors import ConfigError
                raise ConfigError(f"folder {self.path.parent} does not exist; create it first", source=str(self.path),
                                  field="--log")
            self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_APPEND, 0o644)

    def write(self, event: str, t: float | None = None, **fields: Any) -> dict[str, Any]:
        rec: dict[str, Any] = {"event": event, "seq": self._seq,
                               "wall_time": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="microseconds")}
        if t is not None:
            rec["t"] = t
        rec.update(fields)
        rec = json.loads(json.dumps(rec, default=_default))   # plain types only (what a reader will get)
        rec = _clean(rec)
        self._seq += 1
        if self.events is not None:
            self.events.append(rec)
        if self._fd is not None:
            line = (json.dumps(rec, allow_nan=False, separators=(",", ":")) + "\n").encode()
            view = memoryview(line)
            while view:                      # a regular file takes it in one write; loop for safety
                n = os.write(self._fd, view)
                view = view[n:]
        return rec

    def sync(self) -> None:
        """fsync the log (round boundaries and aborts)."""
        if self._fd is not None:
            os.fsync(self._fd)

    def close(self) -> None:
        if self._fd is not None:
            os.fsync(self._fd)
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> "EventLog":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_event_log(path: str | os.PathLike[str]) -> Iterator[dict[str, Any]]:
    """Parse a JSONL event log line by line; a malformed line raises ValueError naming its number."""
    with open(path, encoding="utf-8") as f:
        for k, line in enumerate(f, start=1):
            if not line.endswith("\n"):
                raise ValueError(f"{path}: line {k} is incomplete (no newline): {line[:80]!r}")
            try:
                yield json.loads(line)
            except json.JSONDecodeError as e:
                raise ValueError(f"{path}: line {k} is not JSON: {e}") from None
