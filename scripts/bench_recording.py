"""Does recording slow the control loop? Tick jitter and per-tick compute with and without a
RunRecorder on the executor (``silvia run --record``), on the emulated robot with its body.

    PYTHONPATH=. python scripts/bench_recording.py [--pairs 3] [--rate 100]

Runs the tripod parallel-wall transition (settle + 2 rounds) alternately without and with the
recorder (A/B then B/A pairs after one warm-up run, so load drifts and order effects hit both), realtime and in lockstep, and prints the
medians over pairs of the executor's own statistics: jitter p50/p99 (tick start vs its absolute
deadline, realtime) and compute p50/p99 (the tick's work, lockstep: no waiting). Also the
recorder's dropped samples. ``recording_overhead()`` is importable (e.g. by bench_stream.py).
"""

from __future__ import annotations

import argparse
import io
import statistics
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np


def _plan(tmp: Path) -> Any:
    from silvia.cli import main
    from silvia.plan import load_plan

    out = tmp / "tripod.yaml"
    assert main(["plan", "parallel-wall", "--sequence", "LF LR RM / LM RF RR", "--workers", "1", "-o", str(out)]) == 0
    return load_plan(out)


def _one_run(plan: Any, *, record: Path | None, lockstep: bool, rate: float) -> dict[str, Any]:
    from silvia.commands.run_cmd import ScriptedOperator, _recorder_tap, execute_transition, open_emulated_session, prepare
    from silvia.execution.eventlog import EventLog
    from silvia.execution.executor import Executor

    prep = prepare(plan, rate_hz=rate)
    session = open_emulated_session(plan, prep.servo_map, lockstep=lockstep)
    log = EventLog(None)
    tap = _recorder_tap(record, prep, session)
    try:
        ex = Executor(tap.bus(session.joint_bus) if tap else session.joint_bus, prep.config, session.clock,
                      torque_limit_nm=1e9, log=log, rate_hz=prep.rate_hz, telemetry_every=prep.telemetry_every,
                      on_tick=tap.on_tick if tap else None)
        if tap:
            tap.wrap_executor(ex)
        res = execute_transition(prep, session, ex, ScriptedOperator(), out=io.StringIO())
    finally:
        dropped = tap.recorder.dropped if tap else 0
        if tap:
            tap.recorder.close()
        session.close()
    ticks = [e for e in log.events if e["event"] == "round_end"]
    jit = np.concatenate([[e["stats"]["jitter_s"]["p50"], e["stats"]["jitter_s"]["p99"]] for e in ticks]).reshape(-1, 2)
    comp = np.concatenate([[e["stats"]["compute_s"]["p50"], e["stats"]["compute_s"]["p99"]] for e in ticks]).reshape(-1, 2)
    return {"completed": res.completed, "jitter_p50_ms": 1e3 * float(np.median(jit[:, 0])),
            "jitter_p99_ms": 1e3 * float(np.max(jit[:, 1])), "compute_p50_ms": 1e3 * float(np.median(comp[:, 0])),
            "compute_p99_ms": 1e3 * float(np.max(comp[:, 1])), "dropped": dropped}


def recording_overhead(pairs: int = 3, rate: float = 100.0, lockstep: bool = False) -> dict[str, dict[str, float]]:
    """Medians over A/B pairs of the executor's tick statistics without / with the recorder."""
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        plan = _plan(tmp)
        runs: dict[str, list[dict[str, Any]]] = {"without": [], "with": []}
        _one_run(plan, record=None, lockstep=lockstep, rate=rate)  # warm-up (imports, caches), not counted
        for k in range(pairs):  # A B, B A, ...: an order effect cancels out
            order = ("without", "with") if k % 2 == 0 else ("with", "without")
            for name in order:
                rec = tmp / f"r{k}.rrd" if name == "with" else None
                runs[name].append(_one_run(plan, record=rec, lockstep=lockstep, rate=rate))
    return {name: {key: statistics.median(r[key] for r in rs) for key in rs[0] if key != "completed"}
            | {"completed": float(sum(r["completed"] for r in rs)), "runs": float(len(rs))}
            for name, rs in runs.items()}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--pairs", type=int, default=3)
    ap.add_argument("--rate", type=float, default=100.0)
    a = ap.parse_args()
    import os

    print(f"load average at start: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    for lockstep in (False, True):
        res = recording_overhead(a.pairs, a.rate, lockstep)
        print(f"{'lockstep' if lockstep else 'realtime'} at {a.rate:g} Hz, medians over {a.pairs} A/B pairs:")
        for name, r in res.items():
            print(f"  {name:>7} recorder: jitter p50 {r['jitter_p50_ms']:.3f} ms, p99 {r['jitter_p99_ms']:.2f} ms; "
                  f"compute p50 {r['compute_p50_ms']:.2f} ms, p99 {r['compute_p99_ms']:.2f} ms; "
                  f"dropped {r['dropped']:.0f}; completed {r['completed']:.0f}/{r['runs']:.0f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
