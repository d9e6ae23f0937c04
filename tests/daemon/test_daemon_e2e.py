"""End to end over a real Unix socket: the parallel-wall transition on the emulated robot with
its simulated body, run by ``silvia daemon`` and driven by clients (issue 8, "What it must show").

The daemon's own emulated robot runs in lockstep (simulated time: the host's load cannot make the
emulator lag and trip a monitor); the SIGKILL and SIGTERM tests need the robot to outlive the
daemon, so it runs realtime in this process and the daemon drives it through its pty."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from daemon_helpers import ROOT, daemon_env
from silvia.recording import read_recording as read_rrd
from silvia.recording import recording_rows as rows
from silvia.daemon.client import DaemonClient, DaemonUnreachable

TIMEOUT = 120.0  # generous: a loaded 2-core machine


@pytest.fixture(scope="module")
def tripod_plan(tmp_path_factory):
    """The paper's tripod sequence (one smooth solve, ~1 s)."""
    from tests.shared_solves import plan_file

    return plan_file(tmp_path_factory.mktemp("tripod"), "parallel-wall", "--sequence", "LF LR RM / LM RF RR", "--workers", "1")


@pytest.fixture(scope="module")
def exec_config(tmp_path_factory):
    """The bundled executor settings with wider abort limits for torque (1.25 x tau_max/S_tau, still
    below the pair's stall) and tracking (0.3 rad). These tests are about the daemon; the planner
    spends the whole torque budget (max torque use 1.00) and a loaded 2-core host makes the realtime
    emulator lag, so the bundled limits abort rounds here by chance (see the daemon helper's report)."""
    import yaml

    from silvia.execution.config import bundled_executor_config_path

    data = yaml.safe_load(bundled_executor_config_path().read_text())
    data["torque"]["abort_margin"] = 1.25
    data["tracking"]["abort_rad"] = 0.3
    out = tmp_path_factory.mktemp("exec") / "executor.yaml"
    out.write_text(yaml.safe_dump(data, sort_keys=False))
    return out


@pytest.fixture(autouse=True)
def rerun_home(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "cfg"))
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "data"))


class Watcher:
    """A subscribed client collecting events on its own thread."""

    def __init__(self, sock: Path):
        self.client = DaemonClient(sock, timeout_s=TIMEOUT)
        reply = self.client.request("subscribe")
        assert reply["ok"], reply
        self.first_status = reply["result"]["status"]
        self.events: list[dict] = []
        self._cv = threading.Condition()
        self._t = threading.Thread(target=self._run, daemon=True)
        self._t.start()

    def _run(self) -> None:
        try:
            for ev in self.client.events(TIMEOUT):
                with self._cv:
                    self.events.append(ev)
                    self._cv.notify_all()
        except (OSError, DaemonUnreachable, ValueError):
            pass

    def wait_for(self, pred, timeout: float = TIMEOUT) -> dict:
        deadline = time.monotonic() + timeout
        with self._cv:
            while True:
                for ev in self.events:
                    if pred(ev):
                        self.events.remove(ev)
                        return ev
                left = deadline - time.monotonic()
                assert left > 0, f"no matching event; got {[e.get('event') for e in self.events]}"
                self._cv.wait(left)

    def round_end(self, timeout: float = TIMEOUT) -> dict:
        return self.wait_for(lambda e: e.get("event") == "round_end", timeout)

    def close(self) -> None:
        self.client.close()


def _no_fall(c: DaemonClient) -> dict:
    st = c.request("status")["result"]
    assert st["emulated_body"]["fall"] is None, st["emulated_body"]["fall"]
    return st


def test_whole_transition_over_the_socket_with_watch_and_recording(start_daemon, tripod_plan, short_tmp, exec_config):
    rec_dir = short_tmp / "rec"
    rec_dir.mkdir()
    d = start_daemon("--emulate", "--lockstep", "--plans", str(tripod_plan.parent), "--record-dir", str(rec_dir),
                     "--executor-config", str(exec_config))
    watch = Watcher(d.sock)
    ctl_watch = subprocess.Popen([sys.executable, "-m", "silvia.cli", "ctl", "watch", "--json", "--socket", str(d.sock)],
                                 stdout=subprocess.PIPE, text=True, env=daemon_env(short_tmp))
    try:
        with DaemonClient(d.sock, timeout_s=TIMEOUT) as c, DaemonClient(d.sock, timeout_s=TIMEOUT) as other:
            assert c.request("load", plan=tripod_plan.name)["ok"]
            assert _no_fall(c)["state"] == "ready"
            r = c.request("start")
            assert r["ok"] and r["result"]["round"] == 1, r
            second = other.request("start")
            assert not second["ok"] and second["error"]["code"] in ("busy", "already_started")
            assert other.request("load", plan=tripod_plan.name)["error"]["code"] == "busy"
            prog = watch.wait_for(lambda e: e.get("event") == "progress" and e.get("label") == "round 1")
            assert 0.0 <= prog["progress"] <= 1.0 and prog["phase"]
            st = other.request("status")["result"]
            assert st["state"] == "running" and st["running"] == "round 1" and "label" in st["progress"]
            end = watch.round_end()
            assert end["round"] == 1 and end["status"] == "completed", end
            assert c.request("start")["error"]["code"] == "already_started"
            assert c.request("next")["ok"]
            end = watch.round_end()
            assert end["round"] == 2 and end["status"] == "completed", end["reason"]
            st = _no_fall(c)
            assert st["state"] == "done" and st["plan"]["last"]["status"] == "completed"
            nxt = c.request("next")
            assert not nxt["ok"] and nxt["error"]["code"] == "done"
            assert c.request("shutdown")["ok"]
        assert d.proc.wait(TIMEOUT) == 0, d.output()
        lines = ctl_watch.communicate(timeout=TIMEOUT)[0].splitlines()
        kinds = [json.loads(x).get("event") for x in lines]
        assert {"progress", "round_end", "stopped"} <= set(kinds), kinds
    finally:
        watch.close()
        if ctl_watch.poll() is None:
            ctl_watch.kill()
    # the JSONL log and the recording of the session, read back
    log = next(rec_dir.glob("*.jsonl"))
    events = [json.loads(x) for x in log.read_text().splitlines()]
    ends = [e for e in events if e["event"] == "round_end"]
    assert [e["label"] for e in ends] == ["settle", "round 1", "round 2"] and all(e["completed"] for e in ends)
    rrd = read_rrd(next(rec_dir.glob("*.rrd")))
    ticks = [t for t, _ in rows(rrd, "run/q_cmd", "tick", "Scalars:scalars")]
    n_ticks = sum(e["stats"]["ticks"] for e in ends)
    assert len(ticks) >= 0.95 * n_ticks and ticks == sorted(ticks)
    for e in ("run/q_meas", "run/torque_Nm", "run/temperature_C", "run/vjm_offset", "run/tick/period_s",
              "run/force_N/LM/planned", "run/force_N/LM/simulated", "world/robot/legs", "world/robot/sim_forces"):
        assert rrd.get(e), e
    texts = [v[0] for _, v in rows(rrd, "run/events", "run_time", "TextLog:text")]
    assert any("round 1 starts" in t for t in texts) and any("round 2 starts" in t for t in texts)


def test_client_killed_mid_round_changes_nothing(start_daemon, tripod_plan, short_tmp, exec_config):
    d = start_daemon("--emulate", "--lockstep", "--executor-config", str(exec_config))
    watch = Watcher(d.sock)
    try:
        with DaemonClient(d.sock, timeout_s=TIMEOUT) as c:
            assert c.request("load", plan=str(tripod_plan))["ok"]
            ctl = subprocess.Popen([sys.executable, "-m", "silvia.cli", "ctl", "start", "--wait", "--socket", str(d.sock)],
                                   stdout=subprocess.PIPE, text=True, env=daemon_env(short_tmp))
            watch.wait_for(lambda e: e.get("event") == "progress" and e.get("label") == "round 1"
                           and e["progress"] > 0.1)
            ctl.send_signal(signal.SIGKILL)
            ctl.wait(TIMEOUT)
            st = c.request("status")["result"]
            assert st["state"] == "running"  # the round goes on
            end = watch.round_end()
            assert end["round"] == 1 and end["status"] == "completed"
            _no_fall(c)
    finally:
        watch.close()


def test_abort_retry_and_retreat_through_the_socket(start_daemon, tripod_plan, exec_config):
    d = start_daemon("--emulate", "--lockstep", "--executor-config", str(exec_config))
    watch = Watcher(d.sock)
    try:
        with DaemonClient(d.sock, timeout_s=TIMEOUT) as c:
            assert c.request("load", plan=str(tripod_plan))["ok"]
            assert c.request("abort")["result"]["aborted"] is False  # nothing moving: nothing changes
            assert c.request("retry")["error"]["code"] == "nothing_to_retry"
            assert c.request("start")["ok"]
            watch.wait_for(lambda e: e.get("event") == "progress" and e.get("label") == "round 1" and e["progress"] > 0.3)
            assert c.request("abort", reason="test abort")["result"]["aborted"]
            end = watch.round_end()
            assert end["status"] == "aborted" and "test abort" in end["reason"], end
            st = _no_fall(c)
            assert st["state"] == "holding_aborted" and st["plan"]["held_round"] == 1
            assert c.request("next")["error"]["code"] == "holding"
            assert c.request("load", plan=str(tripod_plan))["error"]["code"] == "holding"
            assert c.request("retry")["ok"]
            end = watch.round_end()
            assert end["round"] == 1 and end["status"] == "completed", end
            assert c.request("next")["ok"]
            watch.wait_for(lambda e: e.get("event") == "progress" and e.get("label") == "round 2" and e["progress"] > 0.3)
            assert c.request("abort")["ok"]
            assert watch.round_end()["status"] == "aborted"
            _no_fall(c)
            assert c.request("retreat")["ok"]
            end = watch.round_end()
            assert end["status"] == "retreated", end
            st = _no_fall(c)
            assert st["state"] == "ready" and st["plan"]["next_round"] == 2
            # the round again from its start, after the retreat: it completes the transition (the
            # toes the retreat put down again unload and lift as the first time)
            assert c.request("next")["ok"]
            end = watch.round_end()
            assert end["round"] == 2 and end["status"] == "completed", end
            st = _no_fall(c)
            assert st["state"] == "done"
            toes = st["emulated_body"]["toes"]  # braced: every toe on a wall (y = +-0.615 m)
            assert all(abs(abs(p[1]) - 0.615) < 0.005 for p in toes.values()), toes
    finally:
        watch.close()


def test_sigkill_mid_round_leaves_the_robot_holding_and_a_restart_adopts_it(start_daemon, tripod_plan, short_tmp,
                                                                            exec_config):
    """The emulated robot (servos + body) lives in this process; the daemon on its port is killed."""
    from drivers.dynamixel.tables import Reg
    from silvia.execution.eventlog import read_event_log
    from silvia.plan import load_plan
    from silvia.sim import emulated_robot_for_plan

    rec_dir = short_tmp / "rec"
    rec_dir.mkdir()
    er = emulated_robot_for_plan(load_plan(tripod_plan), realtime=True)
    port = er.start()
    try:
        d = start_daemon("--port", port, "--record-dir", str(rec_dir), "--executor-config", str(exec_config))
        watch = Watcher(d.sock)
        with DaemonClient(d.sock, timeout_s=TIMEOUT) as c:
            assert c.request("load", plan=str(tripod_plan))["ok"]
            assert c.request("start")["ok"]
            watch.wait_for(lambda e: e.get("event") == "progress" and e.get("label") == "round 1" and e["progress"] > 0.1)
        d.proc.send_signal(signal.SIGKILL)
        d.proc.wait(TIMEOUT)
        watch.close()
        time.sleep(2.0)  # the servos hold their last goals; the body must stand
        assert er.body.fall is None, str(er.body.fall)
        assert all(er.emulator.servo(i).torque_enabled for i in er.emulator.servo_ids)
        goals = {i: er.emulator.servo(i).read(Reg.GOAL_POSITION) for i in er.emulator.servo_ids}
        log = next(rec_dir.glob("*.jsonl"))
        events = list(read_event_log(log))
        assert events[0]["event"] == "run_start" and any(e["event"] == "round_start" for e in events)
        rrd = read_rrd(next(rec_dir.glob("*.rrd")))
        assert len(rows(rrd, "run/q_cmd", "tick", "Scalars:scalars")) > 10
        # a new daemon adopts the held posture: same goals, torque on, nothing jumps
        d2 = start_daemon("--port", port, sock=short_tmp / "d2.sock")
        with DaemonClient(d2.sock, timeout_s=TIMEOUT) as c:
            assert c.request("status")["ok"]
            time.sleep(1.0)
        assert {i: er.emulator.servo(i).read(Reg.GOAL_POSITION) for i in er.emulator.servo_ids} == goals
        assert "36 of 36 servos were already holding" in d2.output()
        assert er.body.fall is None
    finally:
        er.stop()


def test_sigterm_during_a_round_aborts_to_hold_and_exits_with_torque_on(start_daemon, tripod_plan, exec_config):
    from silvia.plan import load_plan
    from silvia.sim import emulated_robot_for_plan

    er = emulated_robot_for_plan(load_plan(tripod_plan), realtime=True)
    port = er.start()
    try:
        d = start_daemon("--port", port, "--executor-config", str(exec_config))
        watch = Watcher(d.sock)
        with DaemonClient(d.sock, timeout_s=TIMEOUT) as c:
            assert c.request("load", plan=str(tripod_plan))["ok"]
            assert c.request("start")["ok"]
            watch.wait_for(lambda e: e.get("event") == "progress" and e.get("label") == "round 1" and e["progress"] > 0.1)
        d.proc.send_signal(signal.SIGTERM)
        end = watch.round_end()
        assert end["status"] == "aborted" and "SIGTERM" in (end["reason"] or ""), end
        assert d.proc.wait(TIMEOUT) == 0, d.output()
        watch.close()
        time.sleep(1.0)
        assert all(er.emulator.servo(i).torque_enabled for i in er.emulator.servo_ids)
        assert er.body.fall is None, str(er.body.fall)
    finally:
        er.stop()
