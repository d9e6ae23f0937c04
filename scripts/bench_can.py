"""E-stop latency on the CAN safety channel under a flood of malformed frames.

A flood thread sends malformed frames (wrong-length TOE_FORCE and HEARTBEAT, unknown ids) at
``--flood-hz`` on python-can's virtual bus; the SafetyMonitor's ``on_event`` consumer takes
``--consumer-ms`` per event (as a slow executor callback would). Every ``--period`` s an ESTOP STOP
is sent and the time from ``send`` to the ESTOP callback is recorded; a heartbeat with the flag
clear and an ESTOP RELEASE then re-arm it. Prints median, p99 and max (target p99 <= 20 ms).

    PYTHONPATH=$PWD python scripts/bench_can.py [--n 200] [--flood-hz 10000] [--consumer-ms 1]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import threading
import time
import uuid

import can

from drivers.can_safety import HEARTBEAT_ID, TOE_FORCE_BASE_ID, EventKind, SafetyMonitor, encode_estop, encode_heartbeat


def flood(bus: can.BusABC, hz: float, stop: threading.Event, sent: list[int]) -> None:
    frames = [can.Message(arbitration_id=TOE_FORCE_BASE_ID + 2, is_extended_id=False, data=[1, 2, 3]),
              can.Message(arbitration_id=HEARTBEAT_ID, is_extended_id=False, data=[7]),
              can.Message(arbitration_id=0x7FF, is_extended_id=False, data=[0] * 8)]
    batch = max(1, int(hz / 1000))              # one batch per millisecond
    t_next = time.perf_counter()
    k = 0
    while not stop.is_set():
        for _ in range(batch):
            bus.send(frames[k % 3])
            k += 1
        t_next += batch / hz
        wait = t_next - time.perf_counter()
        if wait > 0:
            time.sleep(wait)
    sent.append(k)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200, help="e-stops to time")
    ap.add_argument("--flood-hz", type=float, default=10_000.0)
    ap.add_argument("--consumer-ms", type=float, default=1.0)
    ap.add_argument("--period", type=float, default=0.02, help="s between e-stops")
    args = ap.parse_args(argv)

    channel = f"bench-can-{uuid.uuid4().hex}"
    robot = can.Bus(interface="virtual", channel=channel)
    operator = can.Bus(interface="virtual", channel=channel)
    flooder = can.Bus(interface="virtual", channel=channel)
    got = threading.Event()
    t_cb: list[float] = []

    def consumer(e) -> None:
        if e.kind is EventKind.ESTOP:
            t_cb.append(time.perf_counter())
            got.set()
        time.sleep(args.consumer_ms / 1000.0)

    latencies: list[float] = []
    stop = threading.Event()
    sent: list[int] = []
    with SafetyMonitor(robot, heartbeat_timeout_s=10.0, on_event=consumer, watchdog=False) as mon:
        th = threading.Thread(target=flood, args=(flooder, args.flood_hz, stop, sent), daemon=True)
        th.start()
        time.sleep(0.5)                          # let the flood fill the queues
        counter = 0
        t_start = time.perf_counter()
        for k in range(args.n):
            time.sleep(args.period)
            got.clear()
            t_cb.clear()
            t0 = time.perf_counter()
            operator.send(encode_estop(True, k))
            if not got.wait(5.0):
                print(f"e-stop {k}: no callback within 5 s", file=sys.stderr)
                latencies.append(5.0)
            else:
                latencies.append(t_cb[0] - t0)
            counter += 1
            operator.send(encode_heartbeat(counter))
            operator.send(encode_estop(False, k))
            deadline = time.monotonic() + 2.0
            while mon.state().estop and time.monotonic() < deadline:
                time.sleep(0.0005)
        elapsed = time.perf_counter() - t_start
        stop.set()
        th.join(2.0)
        st = mon.state()
    for b in (robot, operator, flooder):
        b.shutdown()
    ms = sorted(x * 1000 for x in latencies)
    p99 = ms[min(len(ms) - 1, int(round(0.99 * (len(ms) - 1))))]
    rate = (sent[0] if sent else 0) / (elapsed + 0.5)
    print(f"e-stop latency over {len(ms)} e-stops, flood {rate:,.0f} malformed frames/s achieved "
          f"(asked {args.flood_hz:,.0f}), consumer {args.consumer_ms} ms/event:")
    print(f"  median {statistics.median(ms):.2f} ms, p99 {p99:.2f} ms, max {ms[-1]:.2f} ms "
          f"(target p99 <= 20 ms: {'met' if p99 <= 20 else 'MISSED'})")
    print(f"  malformed frames counted {st.malformed_frames:,}, events dropped by the bounded queues "
          f"{st.dropped_events:,} (never an ESTOP)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
