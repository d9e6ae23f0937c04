"""``silvia emulator --plan P`` serves the bus with the robot body standing in the plan's stance."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from silvia.commands import emulator_cmd

REPO = Path(__file__).resolve().parents[2]


def test_emulator_with_a_plan_serves_a_loaded_robot(plan, servo_map):
    from drivers.dynamixel.sdk_bus import DynamixelSdkBus
    from drivers.joints import JointBus

    proc = subprocess.Popen([sys.executable, "-m", "silvia.commands.emulator_cmd", "--plan", plan.source],
                            cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONPATH": str(REPO)})
    try:
        first = proc.stdout.readline().strip()
        assert first.startswith("port: /dev/pts/"), first + proc.stderr.read() if proc.poll() else first
        assert proc.stdout.readline().startswith("servos: 36")
        assert "body: com" in proc.stdout.readline()
        with DynamixelSdkBus(first.split(": ", 1)[1], 1_000_000, num_retry=2) as bus:
            joints = JointBus(bus, servo_map)
            report = joints.bring_up()
            r0 = plan.rounds[0]
            for leg, lr in r0.legs.items():             # the shafts start at the plan's angles
                for j, q in zip(plan.robot.leg(leg).joints, lr.q):
                    assert report.positions_rad[j.name] == pytest.approx(q, abs=0.01), j.name
            joints.enable_torque()
            time.sleep(1.0)                              # real time: the body stands on its springs
            frame = joints.read_telemetry()
        hip = [abs(frame[f"{leg}_hip_pitch"].torque_nm) for leg in plan.robot.leg_names]
        assert min(hip) > 1.0                            # N·m: every leg carries the body
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    assert "body: standing" in out and "on its legs" in out


def test_bad_body_flags_exit_2_naming_the_flag(plan, tmp_path, capsys):
    assert emulator_cmd._main(["--plan", plan.source, "--round", "9"]) == 2
    assert "--round" in capsys.readouterr().err
    assert emulator_cmd._main(["--stand"]) == 2
    assert "--stand" in capsys.readouterr().err
    other = tmp_path / "other.yaml"
    text = (REPO / "silvia" / "scenarios" / "parallel-wall.yaml").read_text()
    other.write_text(text.replace("normal: [0.0, 0.0, 1.0],  mu: 1.0", "normal: [0.0, 0.0, 1.0],  mu: 0.8")
                     .replace("robot: silvia", f"robot: {REPO / 'silvia' / 'robots' / 'silvia.yaml'}"))
    assert emulator_cmd._main(["--plan", plan.source, "--scenario", str(other)]) == 2
    assert "--scenario" in capsys.readouterr().err
    assert emulator_cmd._main(["--plan", str(tmp_path / "missing.yaml")]) == 2
    assert "missing.yaml" in capsys.readouterr().err
