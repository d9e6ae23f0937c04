"""Streaming-loop benchmark: achieved rate, jitter and per-tick compute of the executor on the
emulator with wire timing (default 3 Mbps), in real time.

    PYTHONPATH=. .venv/bin/python scripts/bench_stream.py [--rates 100 200] [--seconds 8] [--runs 3]
                                                         [--baud 3000000] [--body] [--record] [--json]

What runs: the parallel-wall plan (fixed 3-3 sequence), its round-1 trajectory streamed forward
then backward (its retreat) for ``--seconds``, by :class:`silvia.execution.executor.Executor` with
the realtime clock: per tick one sync write of the 36 goals and one telemetry sync read, judged
by every monitor. The emulator answers on its pty after the wire time of every byte at
``--baud``. ``--body`` adds the simulated robot body behind the emulator (its equilibrium solve
runs in the emulator's clock thread, in this same process, competing for the GIL).

``--record`` runs every rate in A/B pairs, without and with the rerun recorder that ``silvia run
--record`` uses (a :class:`silvia.recording.RunRecorder` fed through its ``RecorderTap``: the loop
only hands each tick to a bounded queue, a writer thread does the rerun calls), alternating the
order (A B, B A, ...) so load drift hits both, and prints both medians and their difference (the
issue's "recording never slows the control loop", measured in the loop itself).

Reported per rate (the median over ``--runs`` of each statistic): achieved rate, period and
jitter (start - deadline) p50/p99/max, the tick's compute split (trajectory sample = spline
evaluation; command = packet building + the sync write; monitors) and the telemetry read (mostly
waiting for the wire), and overruns. Targets (issue 6): p99 jitter <= 1 ms at 100 Hz, compute
<= 2 ms per tick. Timings on a shared, loaded machine are noisy: say so with the numbers.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


TARGET_JITTER_P99_S = 1e-3
TARGET_COMPUTE_S = 2e-3


class _Alternate:
    """Round 1 forward, then back along its retreat, ... until ``seconds`` have been streamed."""

    def __init__(self, traj, seconds: float) -> None:
        self.parts = []
        t, fwd = 0.0, True
        back = traj.reverse(traj.duration_s)
        while t < seconds:
            part = traj if fwd else back
            self.parts.append((t, part))
            t += part.duration_s
            fwd = not fwd
        self.duration_s = t
        self.phases = []

    def sample(self, t: float):
        k = len(self.parts) - 1
        while k > 0 and self.parts[k][0] > t:
            k -= 1
        t0, part = self.parts[k]
        return part.sample(t - t0)

    def reverse(self, until_t: float):
        raise NotImplementedError("the benchmark does not abort")


def _plan():
    from planner.export import plan_from_candidate
    from planner.fixed import parse_sequence, plan_sequence
    from silvia.scenario import load_scenario

    sc = load_scenario("parallel-wall")
    res = plan_sequence(sc, parse_sequence("LF LR RM / LM RF RR", sc.robot.leg_names))
    if res.status != "solved":
        raise SystemExit("the parallel-wall plan did not solve")
    return plan_from_candidate(sc, res, res.best)


class _Aborted(Exception):
    """The benchmark motion was aborted by a monitor (e.g. the emulator starved on a loaded host)."""


def _run_counted(aborts: list, *args) -> dict:
    """One run; an aborted one is counted and run again (up to 3 times), then the bench gives up."""
    for _ in range(3):
        try:
            return one_run(*args)
        except _Aborted as e:
            aborts.append(str(e))
            print(f"(a run aborted and is repeated: {e})", file=sys.stderr)
    raise SystemExit(f"the benchmark motion aborted 3 times: {aborts[-1]}")


def one_run(plan, prep, rate: float, seconds: float, baud: int, body: bool, record: Path | None = None) -> dict:
    from drivers.dynamixel.sdk_bus import DynamixelSdkBus
    from drivers.emulator import emulator_for_robot
    from drivers.joints import JointBus
    from silvia.execution.clock import RealtimeClock
    from silvia.execution.eventlog import EventLog
    from silvia.execution.executor import Executor
    from silvia.execution.trajectory import settle_trajectory

    if body:
        from silvia.sim import emulated_robot

        er = emulated_robot(plan.robot, plan.surfaces, plan.rounds[0], realtime=True, baud=baud)
        emu = er.emulator
    else:   # the bare servos, started at the plan's initial joint angles
        q0 = {j.name: float(q) for leg in plan.robot.legs for j, q in zip(leg.joints, plan.rounds[0].legs[leg.name].q)}
        start = {sid: {"initial_shaft_angle_rad": q0[j.name]} for j in prep.servo_map.joints for sid in j.servo_ids}
        emu = emulator_for_robot(plan.robot.data, baud=baud, realtime=True, overrides=start)
    port = emu.start()
    clock = RealtimeClock()
    bus = DynamixelSdkBus(port, baud, num_retry=1)
    bus.open()
    tap = None
    try:
        jb = JointBus(bus, prep.servo_map, clock=clock.now)
        jb.bring_up()
        jb.enable_torque()
        log = EventLog(None)
        if record is not None:  # exactly what silvia run --record wires (run_cmd._recorder_tap)
            from silvia.recording import RecorderTap, RunRecorder

            recorder = RunRecorder(record, prep.robot, joint_names=prep.servo_map.joint_names, plan=plan).start()
            tap = RecorderTap(recorder, rate, body_state=er.body.state if body else None)
        ex = Executor(tap.bus(jb) if tap else jb, prep.config, clock, torque_limit_nm=1e9,
                      log=tap.log(log) if tap else log, rate_hz=rate, telemetry_every=1,
                      on_tick=tap.on_tick if tap else None)
        if tap:
            tap.wrap_executor(ex)
        names = ex.joint_names
        g = jb.goals_rad()
        settle = settle_trajectory(np.array([g[n] for n in names]), plan, prep.stiffness, prep.robot, prep.servo_map)
        ex.run_round(settle, "settle")
        out = ex.run_round(_Alternate(prep.trajectories[0], seconds), "bench")
        if not out.completed:
            raise _Aborted(out.fault.message)
        stats = out.stats.as_dict()
        stats["recovery"] = dict(vars(bus.recovery))   # the port's late-reply guard (drivers.md, Late replies)
        if tap:
            tap.flush()
            stats["dropped"] = tap.recorder.dropped
        return stats
    finally:
        if tap:
            tap.recorder.close()
        bus.close()
        emu.stop()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rates", type=float, nargs="+", default=[100.0, 200.0])
    ap.add_argument("--seconds", type=float, default=8.0)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--baud", type=int, default=3_000_000)
    ap.add_argument("--body", action="store_true", help="the robot body behind the emulator")
    ap.add_argument("--record", action="store_true",
                    help="A/B pairs without and with the rerun recorder (silvia run --record); prints the difference")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    from silvia.commands.run_cmd import prepare

    plan = _plan()
    prep = prepare(plan)
    load = os.getloadavg()
    results = {}
    recorded = {}
    aborts: list[str] = []
    tmp = tempfile.TemporaryDirectory(prefix="bench-stream-")
    for rate in args.rates:
        runs, with_rec = [], []
        for k in range(args.runs):
            order = (False, True) if k % 2 == 0 else (True, False)
            for rec in (order if args.record else (False,)):
                path = Path(tmp.name) / f"r{rate:g}-{k}.rrd" if rec else None
                (with_rec if rec else runs).append(_run_counted(aborts, plan, prep, rate, args.seconds, args.baud,
                                                                args.body, path))
        if with_rec:
            recorded[rate] = _summary(with_rec)
            recorded[rate]["dropped"] = statistics.median(r["dropped"] for r in with_rec)
        results[rate] = _summary(runs)
    tmp.cleanup()
    if args.json:
        print(json.dumps({"baud": args.baud, "body": args.body, "loadavg": load, "results": results,
                          "recorded": recorded, "aborted_runs": aborts}, indent=1))
        return 0
    print(f"executor stream benchmark: wire timing {args.baud} bit/s, {'with' if args.body else 'without'} the robot "
          f"body, {args.runs} runs x {args.seconds:g} s per rate (medians); load average {load[0]:.1f} "
          f"{load[1]:.1f} {load[2]:.1f} on {os.cpu_count()} cores")
    for rate, r in results.items():
        _print_rate(rate, r, "")
        if rate in recorded:
            w = recorded[rate]
            _print_rate(rate, w, f" WITH the recorder ({w['dropped']:.0f} samples dropped)")
            print(f"   recording's effect at {rate:g} Hz (with - without, medians over {args.runs} pairs): jitter "
                  f"p50 {w['jitter_ms']['p50'] - r['jitter_ms']['p50']:+.3f} ms, "
                  f"p99 {w['jitter_ms']['p99'] - r['jitter_ms']['p99']:+.3f} ms; tick compute "
                  f"p50 {w['compute_ms_p50'] - r['compute_ms_p50']:+.3f} ms; achieved rate "
                  f"{w['rate_hz'] - r['rate_hz']:+.2f} Hz")
    print(f"load average at the end: {os.getloadavg()[0]:.1f}; {len(aborts)} aborted runs repeated"
          + (f" (e.g. {aborts[0]})" if aborts else ""))
    return 0


def _summary(runs: list) -> dict:
    """Medians over runs of each statistic."""
    def med(f):
        return statistics.median(f(r) for r in runs)

    res = {
        "rate_hz": med(lambda r: r["rate_hz"]),
        "ticks": med(lambda r: r["ticks"]),
        "overruns": med(lambda r: r["overruns"]),
        "slips": med(lambda r: r["slips"]),
        "period_ms": {k: med(lambda r, k=k: r["period_s"][k]) * 1e3 for k in ("p50", "p99", "max")},
        "jitter_ms": {k: med(lambda r, k=k: r["jitter_s"][k]) * 1e3 for k in ("p50", "p99", "max")},
        "tick_ms": {k: med(lambda r, k=k: r["compute_s"][k]) * 1e3 for k in ("p50", "p99", "max")},
        "parts_ms": {p: {k: med(lambda r, p=p, k=k: r["parts_s"][p][k]) * 1e3 for k in ("p50", "p99", "max")}
                     for p in ("sample", "command", "telemetry", "monitors")},
    }
    res["compute_ms_p50"] = sum(res["parts_ms"][p]["p50"] for p in ("sample", "command", "monitors"))
    res["recovery"] = {k: sum(r["recovery"][k] for r in runs) for k in runs[0]["recovery"]}
    return res


def _print_rate(rate: float, r: dict, what: str) -> None:
    j, pm = r["jitter_ms"], r["parts_ms"]
    ok_j = "meets" if rate != 100 or j["p99"] <= TARGET_JITTER_P99_S * 1e3 else "MISSES"
    print(f"{rate:5.0f} Hz{what}: achieved {r['rate_hz']:.2f} Hz, {r['overruns']:.0f} overruns and {r['slips']:.0f} "
          f"schedule slips in {r['ticks']:.0f} ticks")
    print(f"   period  p50 {r['period_ms']['p50']:.3f}  p99 {r['period_ms']['p99']:.3f}  max {r['period_ms']['max']:.3f} ms")
    print(f"   jitter  p50 {j['p50']:.3f}  p99 {j['p99']:.3f}  max {j['max']:.3f} ms"
          + (f"   ({ok_j} the 1 ms p99 target)" if rate == 100 else ""))
    print(f"   tick    p50 {r['tick_ms']['p50']:.3f}  p99 {r['tick_ms']['p99']:.3f} ms (incl. the telemetry read)")
    for p, what_ in (("sample", "spline evaluation"), ("command", "packet building + sync write"),
                     ("monitors", "monitors"), ("telemetry", "telemetry read (wire + host)")):
        print(f"   {what_:<30} p50 {pm[p]['p50']:.3f}  p99 {pm[p]['p99']:.3f}  max {pm[p]['max']:.3f} ms")
    ok_c = "meets" if r["compute_ms_p50"] <= TARGET_COMPUTE_S * 1e3 else "MISSES"
    print(f"   compute (sample + command + monitors) p50 {r['compute_ms_p50']:.3f} ms ({ok_c} the 2 ms target)")
    rec = r["recovery"]
    print(f"   late-reply guard (all runs): {rec['failed_transactions']} failed transactions, {rec['settles']} "
          f"settles, {rec['discarded_bytes']} bytes discarded, {rec['second_replies']} second replies")


if __name__ == "__main__":
    sys.exit(main())
