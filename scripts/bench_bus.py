#!/usr/bin/env python3
"""Servo-bus throughput: control cycles per second for the 36 servos of SiLVIA, against the emulator.

One cycle = what the executor does every tick: ``JointBus.command`` (ONE sync write of Goal
Position for all 36 servos) + ``JointBus.read_telemetry`` (ONE sync read of the 14-byte indirect
telemetry block of all 36 servos). The emulator runs with wire timing at each baud rate in its own
process (so the SDK's busy-polling client and the emulator do not share one GIL), and
dynamixel-sdk talks to it over a pty exactly as to a U2D2.

The wire limit is computed from the packet sizes (10 bits per byte, Return Delay Time 0):

    sync write   14 + N·(1 + 4)        bytes
    sync read    14 + N                bytes (request)
    replies      N · (11 + 14)         bytes

and checked against the bytes the emulator actually saw. Prints the median over repeated runs.

    PYTHONPATH=$PWD .venv/bin/python scripts/bench_bus.py [--runs 7] [--cycles 300] [--bauds 1000000 3000000 4000000]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import statistics
import sys
import time
from multiprocessing.connection import Connection

from drivers.dynamixel.sdk_bus import DynamixelSdkBus
from drivers.joints import TELEMETRY_LENGTH, JointBus
from drivers.servo_map import load_servo_map

ROBOT = "silvia"          # resolved by silvia.robot.resolve_robot_path (run with PYTHONPATH=$PWD)
TARGETS = {1_000_000: 0.80, 4_000_000: 0.60}


def wire_bytes_per_cycle(n_servos: int, block: int = TELEMETRY_LENGTH) -> int:
    sync_write = 14 + n_servos * (1 + 4)
    sync_read_request = 14 + n_servos
    replies = n_servos * (11 + block)
    return sync_write + sync_read_request + replies


def _serve(baud: int, realtime: bool, conn: Connection) -> None:
    """Child process: the emulator with wire timing; answers 'stats' and 'stop' over the pipe."""
    from drivers.emulator import emulator_for_robot

    emu = emulator_for_robot(ROBOT, baud=baud, realtime=realtime)
    conn.send(emu.start())
    try:
        while True:
            cmd = conn.recv()
            if cmd == "stats":
                conn.send((emu.stats.bytes_in, emu.stats.bytes_out))
            else:
                break
    finally:
        emu.stop()


def bench_one(baud: int, runs: int, cycles: int, realtime: bool = True) -> dict[str, float]:
    ctx = mp.get_context("spawn")
    parent, child = ctx.Pipe()
    proc = ctx.Process(target=_serve, args=(baud, realtime, child), daemon=True)
    proc.start()
    try:
        port = parent.recv()
        servo_map = load_servo_map(ROBOT)
        with DynamixelSdkBus(port, baud) as bus:
            joints = JointBus(bus, servo_map)
            joints.bring_up()
            joints.enable_torque()
            goals = {name: 0.05 for name in servo_map.joint_names}
            for _ in range(50):                                   # warm-up
                joints.command(goals)
                joints.read_telemetry()
            parent.send("stats")
            b_in0, b_out0 = parent.recv()
            rates = []
            failures = 0
            for _ in range(runs):
                t0 = time.perf_counter()
                for _ in range(cycles):
                    joints.command(goals)
                    frame = joints.read_telemetry()
                    failures += len(frame.failed)
                rates.append(cycles / (time.perf_counter() - t0))
            parent.send("stats")
            b_in1, b_out1 = parent.recv()
        measured_bytes = ((b_in1 - b_in0) + (b_out1 - b_out0)) / (runs * cycles)
    finally:
        parent.send("stop")
        proc.join(timeout=5)
    n = len(servo_map.servo_ids)
    wire = wire_bytes_per_cycle(n)
    limit = baud / (10 * wire)
    med = statistics.median(rates)
    return {"baud": baud, "bytes": wire, "measured_bytes": measured_bytes, "limit": limit, "median": med,
            "min": min(rates), "max": max(rates), "ratio": med / limit, "failures": failures}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--cycles", type=int, default=300)
    ap.add_argument("--bauds", type=int, nargs="+", default=[1_000_000, 3_000_000, 4_000_000])
    ap.add_argument("--no-physics", action="store_true",
                    help="emulator without its real-time physics thread (isolates the bus from physics cost)")
    args = ap.parse_args(argv)
    print(f"36 servos, 1 sync write (Goal Position) + 1 sync read ({TELEMETRY_LENGTH}-byte indirect block) "
          f"per cycle; median of {args.runs} runs x {args.cycles} cycles; emulator physics "
          f"{'off' if args.no_physics else 'on (real time)'}")
    print(f"{'baud':>9} {'B/cycle':>8} {'(seen)':>7} {'wire limit':>11} {'achieved':>9} {'(min..max)':>15} "
          f"{'ratio':>6} {'target':>7} {'failed reads':>13}")
    for baud in args.bauds:
        r = bench_one(baud, args.runs, args.cycles, realtime=not args.no_physics)
        target = TARGETS.get(baud)
        tgt = f">={target:.0%}" if target else "-"
        print(f"{baud:>9} {r['bytes']:>8} {r['measured_bytes']:>7.0f} {r['limit']:>8.1f} Hz {r['median']:>6.1f} Hz "
              f"{r['min']:>6.1f}..{r['max']:<6.1f} {r['ratio']:>6.1%} {tgt:>7} {r['failures']:>13}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
