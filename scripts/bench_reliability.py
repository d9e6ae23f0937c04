"""What issue 11 asks the driver layer to show, measured (no timing lives in the unit tests).

1. bring-up under 3 % corrupted + 3 % lost replies, ``--seeds`` seeds (target 20 of 20);
2. a normal ping after each hostile frame written raw on the pty without reading (garbage, a
   stray header claiming 4000 bytes, an amplifying SYNC_READ, oversized BULK_READs, a broadcast
   flood): milliseconds from the frame to the first answered ping (target < 50 ms);
3. the cost of one dropped reply with the SDK's latency (16 ms) and with ``latency_ms=1``;
4. a 100 Hz command + telemetry loop with 5 % dropped replies, per latency: cycle p50/p99/max
   and the cycles that overran 10 ms.

    PYTHONPATH=$PWD python scripts/bench_reliability.py [--seeds 20] [--cycles 500]
"""

from __future__ import annotations

import argparse
import os
import statistics
import struct
import sys
import time

from dynamixel_sdk import COMM_SUCCESS, PacketHandler, PortHandler

from drivers.dynamixel.protocol import BROADCAST_ID, HEADER, Instruction, encode_instruction
from drivers.dynamixel.sdk_bus import DynamixelSdkBus
from drivers.emulator import FaultPlan, emulator_for_robot
from drivers.errors import DriverError
from drivers.joints import JointBus
from drivers.servo_map import load_servo_map


def pct(xs: list[float], q: float) -> float:
    s = sorted(xs)
    return s[min(len(s) - 1, int(round(q * (len(s) - 1))))]


def bring_up_seeds(seeds: int) -> None:
    smap = load_servo_map("silvia")
    ok, times = 0, []
    for seed in range(seeds):
        with emulator_for_robot("silvia", faults=FaultPlan(seed=seed, drop_rate=0.03, corrupt_rate=0.03)) as emu:
            t0 = time.perf_counter()
            try:
                with DynamixelSdkBus(emu.port, 1_000_000, num_retry=smap.monitor.num_retry) as bus:
                    JointBus(bus, smap).bring_up()
                ok += 1
            except DriverError as e:
                print(f"  seed {seed}: {str(e).splitlines()[0]}")
            times.append(time.perf_counter() - t0)
    print(f"1. bring-up at 3 % corrupted + 3 % lost replies: {ok} of {seeds} seeds succeeded "
          f"(median {statistics.median(times):.2f} s, max {max(times):.2f} s)")


def hostile_frames() -> dict[str, bytes]:
    sync_read = encode_instruction(BROADCAST_ID, Instruction.SYNC_READ, struct.pack("<HH", 0, 600) + bytes([BROADCAST_ID] * 4000))
    bulk = b"".join(struct.pack("<BHH", i, 0, 146) for i in range(1, 37)) * 20
    return {
        "4 kB garbage": bytes(range(256)) * 16,
        "stray header (LEN 4000)": HEADER + bytes([1, 0xA0, 0x0F, Instruction.WRITE]),
        "SYNC_READ with 4000 x id 0xFE": sync_read,
        "720 BULK_READ entries of 146 bytes": encode_instruction(BROADCAST_ID, Instruction.BULK_READ, bulk),
        "200 broadcast pings": encode_instruction(BROADCAST_ID, Instruction.PING) * 200,
    }


def ping_after_garbage(latency_ms: float) -> None:
    print(f"2. first answered ping after a hostile frame (pty, nothing read back; SDK reply latency {latency_ms:g} ms):")
    for name, payload in hostile_frames().items():
        with emulator_for_robot("silvia", realtime=False) as emu:
            fd = os.open(emu.port, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
            port = PortHandler(emu.port)
            port.openPort()
            port.setBaudRate(1_000_000)
            import drivers.dynamixel.sdk_bus as sdk
            port.__class__ = sdk._PortHandler
            port.latency_ms = latency_ms
            ph = PacketHandler(2.0)
            time.sleep(0.05)
            t0 = time.perf_counter()
            view = memoryview(payload)
            while view:
                try:
                    view = view[os.write(fd, view):]
                except BlockingIOError:
                    time.sleep(0.0005)
            tries = 0
            while True:
                tries += 1
                if ph.ping(port, 1)[1] == COMM_SUCCESS:
                    break
            dt = time.perf_counter() - t0
            port.closePort()
            os.close(fd)
            print(f"   {name:<36} {dt * 1000:7.1f} ms ({tries} ping(s)); emulator sent {emu.stats.bytes_out:,} bytes, "
                  f"dropped {emu.stats.dropped_reply_bytes:,} unread, {emu.stats.stale_frames} stale frame(s)")


def dropped_reply_cost(latency_ms: float | None, n: int = 40) -> float:
    with emulator_for_robot("silvia", realtime=False) as emu, \
            DynamixelSdkBus(emu.port, 1_000_000, num_retry=0, latency_ms=latency_ms) as bus:
        emu.faults.silence(5)
        costs = []
        for _ in range(n):
            t0 = time.perf_counter()
            try:
                bus.ping(5)
            except DriverError:
                pass
            costs.append(time.perf_counter() - t0)
    return statistics.median(costs) * 1000


def loop_with_drops(latency_ms: float | None, cycles: int, drop: float = 0.05) -> str:
    smap = load_servo_map("silvia")
    with emulator_for_robot("silvia", baud=3_000_000) as emu, \
            DynamixelSdkBus(emu.port, 3_000_000, num_retry=smap.monitor.num_retry, latency_ms=latency_ms) as bus:
        joints = JointBus(bus, smap)
        joints.bring_up()
        joints.enable_torque()
        goals = joints.goals_rad()
        emu.faults.drop_replies(drop)
        dts, over, stale = [], 0, 0
        t_next = time.perf_counter()
        for _ in range(cycles):
            t0 = time.perf_counter()
            joints.command(goals)
            frame = joints.read_telemetry()
            stale += bool(frame.failed)
            dt = time.perf_counter() - t0
            dts.append(dt * 1000)
            over += dt > 0.010
            t_next += 0.010
            wait = t_next - time.perf_counter()
            if wait > 0:
                time.sleep(wait)
            else:
                t_next = time.perf_counter()
        lost = sum(s.timeouts for s in bus.comm_stats().values())
    return (f"cycle p50 {pct(dts, 0.5):.2f} ms, p99 {pct(dts, 0.99):.2f} ms, max {max(dts):.2f} ms; "
            f"{over} of {cycles} cycles over 10 ms; {lost} replies lost, {stale} frames with a servo failed")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--cycles", type=int, default=500)
    ap.add_argument("--only-loop", action="store_true", help="run part 4 only")
    args = ap.parse_args(argv)
    if args.only_loop:
        for lat, drop in ((None, 0.0), (None, 0.05), (1.0, 0.0), (1.0, 0.05)):
            print(f"4. 100 Hz loop, {drop:.0%} dropped, latency {'16 (SDK)' if lat is None else lat:} ms: "
                  f"{loop_with_drops(lat, args.cycles, drop)}")
        return 0
    bring_up_seeds(args.seeds)
    ping_after_garbage(16.0)
    ping_after_garbage(1.0)
    print(f"3. one dropped reply costs {dropped_reply_cost(None):.1f} ms with the SDK's 16 ms latency, "
          f"{dropped_reply_cost(1.0):.1f} ms with latency_ms=1 (median of 40)")
    for lat, drop in ((None, 0.0), (None, 0.05), (1.0, 0.0), (1.0, 0.05)):
        print(f"4. 100 Hz loop, 36 servos at 3 Mbps wire timing, {drop:.0%} dropped replies, latency "
              f"{'16 (SDK)' if lat is None else lat:} ms: {loop_with_drops(lat, args.cycles, drop)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
