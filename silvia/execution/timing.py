"""Cost of sampling a trajectory, for the streaming benchmarks (scripts/bench_trajectory.py,
scripts/bench_stream.py). Measures, never asserts: timing belongs in benchmarks, not tests."""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .trajectory import RoundTrajectory

__all__ = ["SamplingTiming", "measure_sampling"]


@dataclass(frozen=True)
class SamplingTiming:
    samples: int
    median_us: float
    p99_us: float
    max_us: float


def measure_sampling(trajectories: Sequence[RoundTrajectory], samples: int = 5000, seed: int = 0) -> SamplingTiming:
    """Wall time of one ``sample(t)`` call [µs] at random times over the given trajectories."""
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, len(trajectories), samples)
    times = [float(rng.uniform(0.0, trajectories[k].duration_s)) for k in picks]
    cost = np.empty(samples)
    clock = time.perf_counter_ns
    for i, (k, t) in enumerate(zip(picks, times)):
        tr = trajectories[k]
        t0 = clock()
        tr.sample(t)
        cost[i] = (clock() - t0) / 1000.0
    return SamplingTiming(samples, float(np.median(cost)), float(np.percentile(cost, 99)), float(cost.max()))
