"""Does a ``plan`` request disturb the daemon's control loop? Hold-loop tick lateness while a
round is held (aborted), idle versus during a solve in the daemon's worker process.

    PYTHONPATH=. python scripts/bench_daemon.py [--windows 4] [--starts 16]

Starts ``silvia daemon --emulate`` (the emulated robot with its body, realtime), loads the tripod
plan, starts round 1 and aborts it (the robot holds mid-round), then samples ``status`` every 5 s:
``--windows`` idle windows, then windows while ``plan parallel-wall`` (``--starts`` multistarts)
solves in the niced worker process. Prints the medians of the windows' p50 and p99 lateness of
the hold ticks (their start against the absolute deadline) for both. The issue's target: p99
during planning within 1 ms of idle.
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main() -> int:
    from silvia.cli import main as cli
    from silvia.daemon.client import DaemonClient

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--windows", type=int, default=4)
    ap.add_argument("--starts", type=int, default=16)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="svb-", dir="/tmp") as d:
        tmp = Path(d)
        plan = tmp / "tripod.yaml"
        assert cli(["plan", "parallel-wall", "--sequence", "LF LR RM / LM RF RR", "--workers", "1", "-o", str(plan)]) == 0
        sock = tmp / "d.sock"
        env = {**os.environ, "PYTHONPATH": str(ROOT), "XDG_RUNTIME_DIR": str(tmp)}
        proc = subprocess.Popen([sys.executable, "-m", "silvia.cli", "daemon", "--emulate", "--socket", str(sock),
                                 "--plans", str(tmp)], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            while not sock.exists():
                time.sleep(0.1)
            with DaemonClient(sock, timeout_s=300) as c:
                assert c.request("load", plan=str(plan))["ok"]
                assert c.request("start")["ok"]
                while (c.request("status")["result"].get("progress") or {}).get("progress", 0) < 0.3:
                    time.sleep(0.05)
                c.request("abort", reason="bench: hold mid-round")
                while c.request("status")["result"]["state"] != "holding_aborted":
                    time.sleep(0.1)

                def window() -> dict:
                    time.sleep(5.0)
                    return c.request("status")["result"]["hold_loop"]

                window()  # settle after the abort
                idle = [window() for _ in range(a.windows)]
                assert c.request("plan", scenario="parallel-wall", settings={"starts": a.starts})["ok"]
                busy = []
                t0 = time.monotonic()
                while c.request("status")["result"]["planning"] is not None:
                    busy.append(window())
                solve_s = time.monotonic() - t0
                result = c.request("status")["result"]["last_plan_result"]
        finally:
            proc.send_signal(signal.SIGTERM)
            proc.wait(60)
    load = os.getloadavg()[0]

    def med(ws: list[dict], key: str) -> float:
        return statistics.median(w[key] for w in ws)

    print(f"hold loop at 50 Hz, robot holding an aborted round 1; load average {load:.1f} on {os.cpu_count()} cores")
    print(f"  idle:     {len(idle)} windows of 5 s: late p50 {med(idle, 'recent_p50_ms'):.3f} ms, "
          f"p99 {med(idle, 'recent_p99_ms'):.2f} ms")
    if busy:
        print(f"  planning: {len(busy)} windows of 5 s ({solve_s:.0f} s solve, {a.starts} starts): late p50 "
              f"{med(busy, 'recent_p50_ms'):.3f} ms, p99 {med(busy, 'recent_p99_ms'):.2f} ms")
        print(f"  p99 difference: {med(busy, 'recent_p99_ms') - med(idle, 'recent_p99_ms'):+.2f} ms (target: within 1 ms)")
    print(f"  plan result: {result}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
