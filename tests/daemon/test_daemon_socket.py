"""``silvia daemon`` over a real Unix socket on the emulator: protocol errors, permissions, no
network listener, load checks, state refusals, SIGTERM and adoption of a held robot."""

from __future__ import annotations

import json
import os
import signal
import socket
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from silvia.daemon.client import DaemonClient
from silvia.daemon.protocol import MAX_LINE_BYTES

from daemon_helpers import ROOT, daemon_env

# (what is sent, the error code expected): >= 15 kinds of bad request
BAD_REQUESTS = [
    (b"not json\n", "bad_json"),
    (b"{\"v\": 1, \"cmd\": \"status\"\n", "bad_json"),              # truncated object
    (b"[1, 2, 3]\n", "not_an_object"),
    (b"\"status\"\n", "not_an_object"),
    (b"42\n", "not_an_object"),
    (b"\xff\xfe\xfa\n", "bad_encoding"),
    (b"   \n", "empty"),
    (b"{\"cmd\": \"status\"}\n", "no_version"),
    (b"{\"v\": 2, \"cmd\": \"status\"}\n", "bad_version"),
    (b"{\"v\": true, \"cmd\": \"status\"}\n", "bad_version"),
    (b"{\"v\": 1}\n", "no_command"),
    (b"{\"v\": 1, \"cmd\": 7}\n", "bad_command"),
    (b"{\"v\": 1, \"cmd\": \"fly\"}\n", "unknown_command"),
    (b"{\"v\": 1, \"cmd\": \"status\", \"force\": true}\n", "unknown_argument"),
    (b"{\"v\": 1, \"cmd\": \"load\"}\n", "missing_argument"),
    (b"{\"v\": 1, \"cmd\": \"load\", \"plan\": 5}\n", "bad_argument"),
    (b"{\"v\": 1, \"cmd\": \"load\", \"plan\": \"\"}\n", "bad_argument"),
    (b"{\"v\": 1, \"cmd\": \"plan\", \"scenario\": \"parallel-wall\", \"settings\": {\"s_mu\": -1}}\n", "bad_argument"),
    (b"{\"v\": 1, \"cmd\": \"plan\", \"scenario\": \"parallel-wall\", \"settings\": {\"warp\": 9}}\n", "bad_argument"),
    (b"{\"v\": 1, \"cmd\": \"plan\", \"scenario\": \"parallel-wall\", \"settings\": []}\n", "bad_argument"),
    (b"{\"v\": 1, \"cmd\": \"status\", \"id\": {\"a\": 1}}\n", "bad_id"),
    (b"{\"v\": 1, \"cmd\": \"start\", \"v\": NaN}\n", "bad_json"),
    (b"[" * 100000 + b"\n", "too_large"),
    (b"{\"v\": 1, \"cmd\": \"status\", \"pad\": \"" + b"x" * (MAX_LINE_BYTES + 10) + b"\"}\n", "too_large"),
    (b"{\"v\": 1, \"cmd\": \"load\", \"plan\": \"/nonexistent/plan.yaml\"}\n", "rejected"),
    (b"{\"v\": 1, \"cmd\": \"next\"}\n", "no_plan"),
    (b"{\"v\": 1, \"cmd\": \"retry\"}\n", "no_plan"),
]


def _listening_inet_inodes() -> set[str]:
    inodes = set()
    for name in ("tcp", "tcp6", "udp", "udp6", "raw", "raw6"):
        try:
            lines = Path(f"/proc/net/{name}").read_text().splitlines()[1:]
        except FileNotFoundError:
            continue
        for line in lines:
            inodes.add(line.split()[9])
    return inodes


def _socket_inodes(pid: int) -> set[str]:
    out = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            out.add(target[8:-1])
    return out


def test_bad_requests_get_errors_and_change_nothing(start_daemon, plan_file):
    d = start_daemon("--emulate")
    with DaemonClient(d.sock) as c:
        before = c.request("status")["result"]
        for data, code in BAD_REQUESTS:
            c.send_raw(data)
            reply = c.read_message(timeout_s=30)
            assert reply["ok"] is False and reply["error"]["code"] == code, (data[:80], reply)
            assert reply["error"]["message"]
        after = c.request("status")["result"]
        assert after["state"] == before["state"] == "no_plan"
        assert len(BAD_REQUESTS) >= 15
        # the same connection still works, and the daemon is still alive for a new one
        assert c.request("load", plan=str(plan_file))["ok"]
    with DaemonClient(d.sock) as c2:
        assert c2.request("status")["result"]["state"] == "ready"
    assert d.proc.poll() is None


def test_socket_is_0600_and_nothing_listens_on_the_network(start_daemon):
    d = start_daemon("--emulate")
    mode = stat.S_IMODE(os.stat(d.sock).st_mode)
    assert stat.S_ISSOCK(os.stat(d.sock).st_mode) and mode == 0o600
    inet = _listening_inet_inodes()
    mine = _socket_inodes(d.proc.pid)
    assert mine, "the daemon should hold at least its Unix socket"
    assert not (mine & inet), "the daemon holds an IP socket"
    unix = {line.split()[6] for line in Path("/proc/net/unix").read_text().splitlines()[1:]}
    assert mine & unix


def test_a_second_daemon_on_the_same_socket_is_refused(start_daemon, short_tmp):
    d = start_daemon("--emulate")
    proc = subprocess.run([sys.executable, "-m", "silvia.cli", "daemon", "--emulate", "--socket", str(d.sock)],
                          capture_output=True, text=True, env=daemon_env(short_tmp), timeout=120)
    assert proc.returncode == 2 and "already listens" in proc.stderr
    with DaemonClient(d.sock) as c:
        assert c.request("status")["ok"]


def test_load_refuses_a_plan_that_does_not_verify_and_keeps_the_old_one(start_daemon, plan_file, short_tmp):
    d = start_daemon("--emulate", "--plans", str(plan_file.parent))
    data = yaml.safe_load(plan_file.read_text())
    data["rounds"][1]["legs"]["LF"]["f"] = [0.0, 0.0, 500.0]  # breaks equilibrium
    bad = short_tmp / "bad.yaml"
    bad.write_text(yaml.safe_dump(data, sort_keys=False))
    foreign = yaml.safe_load(plan_file.read_text())
    foreign["robot"]["sha256"] = "0" * 64
    foreign_p = short_tmp / "foreign.yaml"
    foreign_p.write_text(yaml.safe_dump(foreign, sort_keys=False))
    with DaemonClient(d.sock) as c:
        assert c.request("load", plan=plan_file.name)["ok"]  # a name in --plans
        r = c.request("load", plan=str(bad))
        assert not r["ok"] and r["error"]["code"] == "rejected" and "refused" in r["error"]["message"]
        r = c.request("load", plan=str(foreign_p))
        assert not r["ok"] and "robot description sha256" in r["error"]["message"]
        st = c.request("status")["result"]
        assert st["plan"]["path"] == str(plan_file) and st["state"] == "ready"


def test_ctl_status_json_and_exit_codes(start_daemon, short_tmp):
    d = start_daemon("--emulate")
    env = daemon_env(short_tmp)
    run = lambda *a: subprocess.run([sys.executable, "-m", "silvia.cli", "ctl", *a, "--socket", str(d.sock)],  # noqa: E731
                                    capture_output=True, text=True, env=env, timeout=120)
    p = run("status", "--json")
    assert p.returncode == 0 and json.loads(p.stdout)["result"]["state"] == "no_plan"
    p = run("next")
    assert p.returncode == 1 and "no plan loaded" in p.stderr
    p = run("load", "/nonexistent.yaml")
    assert p.returncode == 2
    p = subprocess.run([sys.executable, "-m", "silvia.cli", "ctl", "status", "--socket", str(short_tmp / "none.sock")],
                       capture_output=True, text=True, env=env, timeout=120)
    assert p.returncode == 2 and "no daemon listens" in p.stderr


def test_shutdown_and_sigterm_leave_torque_on(start_daemon, short_tmp):
    """Against an emulator in this process: after the daemon exits every servo still holds."""
    from drivers.emulator import emulator_for_robot

    emu = emulator_for_robot(ROOT / "silvia" / "robots" / "silvia.yaml")
    port = emu.start()
    try:
        d = start_daemon("--port", port)
        with DaemonClient(d.sock) as c:
            assert c.request("status")["ok"]
        d.proc.send_signal(signal.SIGTERM)
        assert d.proc.wait(60) == 0, d.output()
        assert "torque on" in d.output()
        assert all(emu.servo(i).torque_enabled for i in emu.servo_ids)
        d2 = start_daemon("--port", port)
        with DaemonClient(d2.sock) as c:
            assert c.request("shutdown")["result"]["shutting_down"]
        assert d2.proc.wait(60) == 0
        assert all(emu.servo(i).torque_enabled for i in emu.servo_ids)
    finally:
        emu.stop()


def test_start_up_adopts_a_robot_already_holding(start_daemon):
    """A robot left holding (torque on, goals set) keeps its goals; nothing jumps."""
    from drivers.dynamixel.sdk_bus import DynamixelSdkBus
    from drivers.dynamixel.tables import Reg
    from drivers.emulator import emulator_for_robot
    from drivers.joints import JointBus
    from drivers.servo_map import load_servo_map

    robot_yaml = ROOT / "silvia" / "robots" / "silvia.yaml"
    emu = emulator_for_robot(robot_yaml)
    port = emu.start()
    try:
        smap = load_servo_map(robot_yaml)
        held = {j: 0.1 * (k % 3) - 0.1 for k, j in enumerate(smap.joint_names)}
        with DynamixelSdkBus(port, smap.bus.baud_rate) as bus:  # a previous owner: hold a posture, then vanish
            jb = JointBus(bus, smap)
            jb.bring_up()
            jb.enable_torque()
            jb.command(held)
        time.sleep(1.0)
        goals_before = {i: emu.servo(i).read(Reg.GOAL_POSITION) for i in emu.servo_ids}
        d = start_daemon("--port", port)
        with DaemonClient(d.sock) as c:
            deadline = time.monotonic() + 30
            while not (tel := c.request("status")["result"]["telemetry"]).get("positions_rad"):
                assert time.monotonic() < deadline
                time.sleep(0.1)
        assert {i: emu.servo(i).read(Reg.GOAL_POSITION) for i in emu.servo_ids} == goals_before
        assert all(emu.servo(i).torque_enabled for i in emu.servo_ids)
        for j, q in held.items():
            assert tel["positions_rad"][j] == pytest.approx(q, abs=0.02)
        assert "already holding" in d.output()
    finally:
        emu.stop()


def _wait_event(c: DaemonClient, kind: str, timeout: float = 300.0) -> dict:
    for ev in c.events(timeout):
        if ev.get("event") == kind:
            return ev
    raise AssertionError(f"no {kind} event")


def test_plan_request_solves_in_a_worker_process_and_goes_through_the_checks(start_daemon, short_tmp):
    plans = short_tmp / "plans"
    plans.mkdir()
    d = start_daemon("--emulate", "--plans", str(plans))
    with DaemonClient(d.sock, timeout_s=300) as c:
        assert c.request("subscribe")["ok"]
        r = c.request("plan", scenario="parallel-wall", settings={"sequence": "LF LR RM / LM RF RR", "starts": 1})
        assert r["ok"], r
        again = c.request("plan", scenario="parallel-wall")
        assert not again["ok"] and again["error"]["code"] == "busy"
        ev = _wait_event(c, "planned")
        assert ev["ok"] and ev["loaded"], ev
        # every check ran in the worker process (the daemon only adopted its checked plan)
        assert ev["checks"]["verify"] and ev["checks"]["gate"] and ev["checks"]["trajectories"], ev
        path = Path(ev["plan"])
        assert path.parent == plans and path.is_file()
        st = c.request("status")["result"]
        assert st["state"] == "ready" and st["plan"]["path"] == str(path) and st["plan"]["sequence"] == "3-3"
        # an infeasible request: the worker's reason comes back, the loaded plan stays (2 starts: with the
        # bound model no start converges, test_planner.py::test_bound_model_with_the_papers_constant...)
        assert c.request("plan", scenario="parallel-wall", settings={"torque_model": "bound", "starts": 2})["ok"]
        ev = _wait_event(c, "planned")
        assert not ev["ok"] and "bound" in ev["reason"], ev
        assert c.request("status")["result"]["plan"]["path"] == str(path)
        bad = c.request("plan", scenario="no-such-scenario")
        assert bad["ok"]  # accepted; the worker reports the bad name
        ev = _wait_event(c, "planned")
        assert not ev["ok"] and "no-such-scenario" in ev["reason"]
