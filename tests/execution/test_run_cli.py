"""``silvia run``: bad input sends nothing to the bus (exit 2), an aborted round exits 3, and a
process killed mid-round leaves a log that parses to its last line."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from drivers.bus import ServoBus
from silvia.cli import main
from silvia.execution.eventlog import read_event_log

REPO = Path(__file__).resolve().parents[2]


class RecordingBus(ServoBus):
    """Records every transaction (and would fail it: there is no hardware behind it)."""

    instances: list["RecordingBus"] = []

    def __init__(self, port: str, baud: int = 1_000_000, **kw) -> None:
        super().__init__()
        self.calls: list[tuple] = []
        RecordingBus.instances.append(self)

    def _rec(self, *call):
        self.calls.append(call)
        raise AssertionError(f"something was sent to the bus: {call}")

    def _open(self): self.calls.append(("open",))
    def _close(self): pass
    def _ping(self, sid): return self._rec("ping", sid)
    def _broadcast_ping(self): return self._rec("broadcast_ping")
    def _read(self, sid, a, n): return self._rec("read", sid, a, n)
    def _write(self, sid, a, d, *, ack): return self._rec("write", sid, a, bytes(d))
    def _sync_write(self, a, n, d): return self._rec("sync_write", a, n)
    def _sync_read(self, a, n, ids): return self._rec("sync_read", a, n)
    def _reboot(self, sid): return self._rec("reboot", sid)


@pytest.fixture
def recording(monkeypatch):
    import drivers.dynamixel.sdk_bus as sdk
    import silvia.sim as sim

    RecordingBus.instances = []
    monkeypatch.setattr(sdk, "DynamixelSdkBus", RecordingBus)
    started = []

    def no_emulator(*a, **kw):
        started.append(1)
        raise AssertionError("the emulator was started")

    monkeypatch.setattr(sim, "emulated_robot", no_emulator)
    return RecordingBus.instances, started


def _plan_data(wall_plan_file):
    return yaml.safe_load(Path(wall_plan_file).read_text())


def _write(tmp_path, data, name="plan.yaml"):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


def _nothing_sent(recording):
    buses, started = recording
    assert not started
    assert all(not b.calls for b in buses), [b.calls for b in buses]


@pytest.mark.parametrize("where", [["--port", "/dev/ttyUSB-nothing", "--yes"], ["--emulate", "--lockstep", "--yes"]])
def test_a_foreign_plan_is_refused_before_anything_is_sent(wall_plan_file, tmp_path, recording, capsys, where):
    d = _plan_data(wall_plan_file)
    d["robot"]["description"]["legs"]["LF"]["joints"][0]["limits"] = [-1.0, 1.0]   # another robot
    rc = main(["run", str(_write(tmp_path, d)), *where])
    assert rc == 2
    err = capsys.readouterr().err
    assert "another robot description" in err and "nothing was sent" in err
    _nothing_sent(recording)


def test_a_malformed_plan_is_refused_before_anything_is_sent(wall_plan_file, tmp_path, recording, capsys):
    d = _plan_data(wall_plan_file)
    d["rounds"][1]["legs"]["LF"]["q"][1] = ".nan"
    rc = main(["run", str(_write(tmp_path, d)), "--port", "/dev/ttyUSB-nothing", "--yes"])
    assert rc == 2
    assert "rounds[1].legs.LF.q[1]" in capsys.readouterr().err
    _nothing_sent(recording)


def test_a_plan_that_does_not_verify_is_refused(wall_plan_file, tmp_path, recording, capsys):
    d = _plan_data(wall_plan_file)
    d["rounds"][1]["legs"]["LM"]["f"][2] *= 3.0            # breaks equilibrium
    rc = main(["run", str(_write(tmp_path, d)), "--emulate", "--yes"])
    assert rc == 2
    assert "silvia verify" in capsys.readouterr().err
    _nothing_sent(recording)


def test_a_rate_above_the_wire_limit_is_refused_before_anything_is_sent(wall_plan_file, recording, capsys):
    rc = main(["run", str(wall_plan_file), "--port", "/dev/ttyUSB-nothing", "--yes", "--rate", "900"])
    assert rc == 2
    err = capsys.readouterr().err
    assert "wire limit" in err and "--rate" in err
    _nothing_sent(recording)


@pytest.mark.parametrize("flag", ["--log", "--summary-json", "--record"])
def test_an_output_that_cannot_be_written_is_refused_before_anything_is_sent(wall_plan_file, tmp_path, recording,
                                                                             capsys, flag):
    """/proc exists but takes no new file: refused (exit 2) before the plan is even checked, so a
    run never ends with its log or summary lost. A folder given as the file is refused too."""
    name = "run.rrd" if flag == "--record" else "run.jsonl"
    rc = main(["run", str(wall_plan_file), "--emulate", "--lockstep", "--yes", flag, f"/proc/{name}"])
    assert rc == 2
    err = capsys.readouterr().err
    assert flag in err and "cannot write into folder /proc" in err
    if flag != "--record":
        assert main(["run", str(wall_plan_file), "--emulate", "--lockstep", "--yes", flag, str(tmp_path)]) == 2
        assert "is a folder" in capsys.readouterr().err
    _nothing_sent(recording)
    assert list(tmp_path.iterdir()) == []


def test_flags_that_need_the_emulator_are_refused_on_hardware(wall_plan_file, recording, capsys):
    rc = main(["run", str(wall_plan_file), "--port", "/dev/ttyUSB-nothing", "--lockstep"])
    assert rc == 2 and "--lockstep works only with --emulate" in capsys.readouterr().err
    _nothing_sent(recording)


def test_hardware_needs_a_typed_confirmation(wall_plan_file, recording, monkeypatch, capsys):
    import io

    monkeypatch.setattr(sys, "stdin", io.StringIO("yes\n"))      # not the word asked for
    rc = main(["run", str(wall_plan_file), "--port", "/dev/ttyUSB-nothing"])
    assert rc == 1
    assert "Type 'move'" in capsys.readouterr().out
    _nothing_sent(recording)


def test_an_aborted_round_exits_3_with_the_reason(wall_plan_file, tmp_path, capsys):
    faults = tmp_path / "faults.yaml"
    faults.write_text("schema: silvia-emulator-faults/1\nheat: [{id: 9, at_s: 1.0, watts: 1000.0}]\n")
    log = tmp_path / "run.jsonl"
    summary = tmp_path / "summary.json"
    rc = main(["run", str(wall_plan_file), "--emulate", "--lockstep", "--yes", "--faults", str(faults),
               "--log", str(log), "--summary-json", str(summary)])
    out = capsys.readouterr().out
    assert rc == 3
    assert "ABORTED" in out and "LM_hip_pitch" in out and "°C" in out
    ev = list(read_event_log(log))
    assert ev[0]["event"] == "run_start" and len(ev[0]["plan"]["sha256"]) == 64
    assert ev[0]["robot"]["sha256"] and ev[0]["calibration"]["kind"] == "nominal"
    kinds = [e["event"] for e in ev]
    assert "abort" in kinds and "hold" in kinds and kinds[-1] == "run_end"
    choice = next(e for e in ev if e["event"] == "operator_choice")
    assert choice["choice"] == "stay"
    s = json.loads(summary.read_text())
    assert s["exit_code"] == 3 and s["final_fault"]["kind"] == "temperature"


def test_sigkill_mid_round_leaves_a_log_that_parses_to_its_last_line(wall_plan_file, tmp_path):
    log = tmp_path / "run.jsonl"
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.Popen([sys.executable, "-m", "silvia.cli", "run", str(wall_plan_file), "--emulate", "--yes",
                             "--log", str(log)], cwd=REPO, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120.0
        seen = False
        while time.monotonic() < deadline and proc.poll() is None:
            if log.exists() and b'"label":"round 1"' in log.read_bytes() and b'"event":"telemetry"' in log.read_bytes():
                text = log.read_bytes()
                if text.count(b'"event":"telemetry"') >= 5 and b'"round_start"' in text:
                    seen = True
                    break
            time.sleep(0.02)
        assert seen, "round 1 never started streaming"
        time.sleep(0.3)                                      # mid-round, mid-write as it may be
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == -signal.SIGKILL
    ev = list(read_event_log(log))                           # every line complete and JSON
    assert ev[0]["event"] == "run_start"
    assert [e["seq"] for e in ev] == list(range(len(ev)))
    assert any(e["event"] == "round_start" and e["label"] == "round 1" for e in ev)
    assert not any(e["event"] == "run_end" for e in ev)


def test_rounds_plans_a_scenario_with_that_many_rounds_and_is_refused_with_a_plan_file(
        wall_plan_file, recording, monkeypatch, capsys):
    """``silvia run SCENARIO --rounds 4`` plans with M = 4 (``auto``: the rounds search), as silvia plan;
    with a plan file, whose rounds are fixed, it is bad input (exit 2, nothing sent)."""
    import planner.rounds
    import planner.solve

    seen = []

    def no_solve(scenario, *a, **kw):       # stands in for the solve: records the settings it got
        seen.append((scenario.planner.rounds, scenario.planner.rounds_auto))
        raise _Stop

    class _Stop(Exception):
        pass

    monkeypatch.setattr(planner.solve, "plan_transition", no_solve)
    monkeypatch.setattr(planner.rounds, "search_rounds", no_solve)
    for rounds, want in (("4", (4, False)), ("auto", (6, True)), (None, (3, False))):
        with pytest.raises(_Stop):
            main(["run", "parallel-wall-steps", "--emulate", "--lockstep", "--yes"] + (["--rounds", rounds] if rounds else []))
        assert seen.pop() == want
    assert main(["run", str(wall_plan_file), "--rounds", "4", "--emulate", "--yes"]) == 2
    assert "--rounds 4 applies to a scenario target" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        main(["run", "parallel-wall-steps", "--rounds", "0", "--emulate", "--yes"])
    assert e.value.code == 2 and "--rounds must be between 1 and 20" in capsys.readouterr().err
    bus_instances, started = recording
    assert not started and not any(b.calls[1:] for b in bus_instances)


def test_the_round_description_names_the_surface_a_leg_lands_on_unloaded():
    """The steps 3-1-2-2's RM lands on the right wall in round 1 and stays unloaded in round 2 (its
    plan rounds say surface null there): the operator's round text names the wall, not '-'."""
    from silvia.commands.run_cmd import _describe_round
    from silvia.plan import load_plan

    plan = load_plan(Path(__file__).parent / "data" / "parallel_wall_steps_3122.plan.yaml")
    assert "RM: [0.0, -0.49, 0.0] (ground) -> [0.0, -0.615, 0.18] (right_wall)" in _describe_round(plan, 1)
