"""Does a ``plan`` request disturb the daemon's control loop? Hold-loop tick lateness while a
round is held (aborted), idle versus during a solve in the daemon's worker process.

    PYTHONPATH=. python scripts/bench_daemon.py [--windows 3] [--starts 8] [--robot-process] [--config FILE]

Starts ``silvia daemon --emulate`` (the emulated robot with its body, realtime, in the daemon's
process), or with ``--robot-process`` the emulated robot in its own process (``silvia emulator
--plan``) and the daemon on its port as on the robot. Loads the tripod plan, starts round 1 and
aborts it (the robot holds mid-round). Then, ``--windows`` times: an idle window of 5 s (the
last 250 hold ticks), and one ``plan parallel-wall`` (``--starts`` multistarts) solved and
checked in the niced worker process; its window is every hold tick from the request to the
result (the daemon's ``hold_loop_planning``). Lateness = a hold tick's start against its
absolute deadline. Prints p50 / p99 / max of each window, their medians, the daemon's CPU time
and the load average. The issue's target: p99 during planning within 1 ms of idle.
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


def _cpu_s(pid: int) -> float:
    """User + system CPU time of a process [s] (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def main() -> int:
    from silvia.cli import main as cli
    from silvia.daemon.client import DaemonClient

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--windows", type=int, default=3)
    ap.add_argument("--starts", type=int, default=8)
    ap.add_argument("--robot-process", action="store_true",
                    help="the emulated robot in its own process (as on the robot: the daemon drives a port)")
    ap.add_argument("--config", type=Path, default=None, help="daemon settings file (silvia-daemon/1) to compare")
    a = ap.parse_args()
    load0 = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="svb-", dir="/tmp") as d:
        tmp = Path(d)
        plan = tmp / "tripod.yaml"
        assert cli(["plan", "parallel-wall", "--sequence", "LF LR RM / LM RF RR", "--workers", "1", "-o", str(plan)]) == 0
        sock = tmp / "d.sock"
        env = {**os.environ, "PYTHONPATH": str(ROOT), "XDG_RUNTIME_DIR": str(tmp)}
        robot = None
        if a.robot_process:
            robot = subprocess.Popen([sys.executable, "-m", "silvia.cli", "emulator", "--plan", str(plan)], env=env,
                                     stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
            line = robot.stdout.readline()
            assert line.startswith("port: "), line
            bus_args = ["--port", line.split()[1]]
        else:
            bus_args = ["--emulate"]
        cfg = ["--config", str(a.config.resolve())] if a.config else []
        proc = subprocess.Popen([sys.executable, "-m", "silvia.cli", "daemon", *bus_args, *cfg, "--socket", str(sock),
                                 "--plans", str(tmp)], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        idle: list[dict] = []
        busy: list[dict] = []
        results: list[dict] = []
        cpu_idle = cpu_busy = t_idle = t_busy = 0.0
        try:
            while not sock.exists():
                assert proc.poll() is None, "the daemon did not start"
                time.sleep(0.1)
            with DaemonClient(sock, timeout_s=300) as c:
                assert c.request("load", plan=str(plan))["ok"]
                assert c.request("start")["ok"]
                while (c.request("status")["result"].get("progress") or {}).get("progress", 0) < 0.3:
                    time.sleep(0.05)
                c.request("abort", reason="bench: hold mid-round")
                while c.request("status")["result"]["state"] != "holding_aborted":
                    time.sleep(0.1)
                time.sleep(5.0)  # settle after the abort
                for _ in range(a.windows):
                    c0, w0 = _cpu_s(proc.pid), time.monotonic()
                    time.sleep(5.0)
                    idle.append(c.request("status")["result"]["hold_loop"])
                    c1, w1 = _cpu_s(proc.pid), time.monotonic()
                    cpu_idle, t_idle = cpu_idle + c1 - c0, t_idle + w1 - w0
                    assert c.request("plan", scenario="parallel-wall", settings={"starts": a.starts})["ok"]
                    while c.request("status")["result"]["planning"] is not None:
                        time.sleep(0.2)
                    st = c.request("status")["result"]
                    busy.append(st["hold_loop_planning"])
                    results.append(st["last_plan_result"])
                    cpu_busy, t_busy = cpu_busy + _cpu_s(proc.pid) - c1, t_busy + time.monotonic() - w1
        finally:
            proc.send_signal(signal.SIGTERM)
            proc.wait(60)
            if robot is not None:
                robot.send_signal(signal.SIGTERM)
                robot.wait(60)
    load1 = os.getloadavg()

    def med(ws: list[dict], key: str) -> float:
        return statistics.median(w[key] for w in ws)

    where = "robot in its own process (daemon --port)" if a.robot_process else "robot in the daemon's process (--emulate)"
    print(f"hold loop at 50 Hz, robot holding an aborted round 1, {where}; settings {a.config or 'bundled'}")
    print(f"load average {load0[0]:.2f} before, {load1[0]:.2f} after, on {os.cpu_count()} cores")
    for i, (w, b, r) in enumerate(zip(idle, busy, results)):
        print(f"  pair {i + 1}: idle {w['recent_ticks']} ticks p50/p99/max {w['recent_p50_ms']:.3f} / "
              f"{w['recent_p99_ms']:.2f} / {w['recent_max_ms']:.2f} ms;  planning {b['ticks']} ticks "
              f"{b['late_p50_ms']:.3f} / {b['late_p99_ms']:.2f} / {b['late_max_ms']:.2f} ms  "
              f"(solve {r.get('solve_s', float('nan')):.1f} s, checks in the worker "
              f"{(r.get('checks') or {}).get('check_s', float('nan')):.2f} s, ok {r.get('ok')})")
    if busy:
        p99_i, p99_b = med(idle, "recent_p99_ms"), med(busy, "late_p99_ms")
        print(f"  median idle:     p50 {med(idle, 'recent_p50_ms'):.3f} ms, p99 {p99_i:.2f} ms, "
              f"max {max(w['recent_max_ms'] for w in idle):.2f} ms")
        print(f"  median planning: p50 {med(busy, 'late_p50_ms'):.3f} ms, p99 {p99_b:.2f} ms, "
              f"max {max(w['late_max_ms'] for w in busy):.2f} ms")
        print(f"  p99 difference: {p99_b - p99_i:+.2f} ms (target: within 1 ms)")
        print(f"  daemon CPU: {100 * cpu_idle / t_idle:.0f} % of a core idle, {100 * cpu_busy / t_busy:.0f} % while "
              f"planning (the worker's solve and checks are not in it)")
    print(f"  plan results: {[(r.get('ok'), r.get('sequence'), r.get('loaded')) for r in results]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
