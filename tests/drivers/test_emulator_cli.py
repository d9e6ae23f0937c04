"""``silvia emulator`` as a process: prints the port first, serves the SDK, stops cleanly on SIGTERM."""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
from pathlib import Path

from dynamixel_sdk import COMM_SUCCESS, PacketHandler, PortHandler

from silvia.commands import emulator_cmd

REPO = Path(__file__).resolve().parents[2]


def test_add_command_registers_the_subcommand():
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="command")
    emulator_cmd.add_command(sub)
    args = parser.parse_args(["emulator", "--baud", "3000000", "--faults", "f.yaml"])
    assert args.func is emulator_cmd.run
    assert (args.robot, args.baud, args.faults) == (None, 3_000_000, "f.yaml")   # None: silvia, or the plan's


def test_emulator_process_serves_the_sdk_and_stops_on_sigterm():
    proc = subprocess.Popen([sys.executable, "-m", "silvia.commands.emulator_cmd", "--robot", "silvia"],
                            cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONPATH": str(REPO)})
    try:
        first = proc.stdout.readline().strip()
        assert first.startswith("port: /dev/pts/"), first
        port = PortHandler(first.split(": ", 1)[1])
        assert port.openPort()
        ph = PacketHandler(2.0)
        assert ph.ping(port, 36) == (321, COMM_SUCCESS, 0)
        port.closePort()
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    assert "stopped: " in out and "1 requests" in out


def test_bad_faults_file_exits_2_naming_the_field(tmp_path, capsys):
    f = tmp_path / "faults.yaml"
    f.write_text("schema: silvia-emulator-faults/1\noverload: [{id: 7, at_s: -1}]\n")
    assert emulator_cmd._main(["--faults", str(f)]) == 2
    assert "overload[0].at_s" in capsys.readouterr().err


def test_bad_robot_exits_2(tmp_path, capsys):
    robot = tmp_path / "robot.yaml"
    text = (REPO / "silvia" / "robots" / "silvia.yaml").read_text()
    robot.write_text(text.replace("RR_knee: {servos: [35, 36], direction: [1, -1]",
                                  "RR_knee: {servos: [35, 36], direction: [1, 2]"))
    assert emulator_cmd._main(["--robot", str(robot)]) == 2
    assert "servos.joints.RR_knee.direction" in capsys.readouterr().err
    assert emulator_cmd._main(["--robot", "no-such-robot"]) == 2
    assert "unknown robot" in capsys.readouterr().err


def test_a_bad_baud_flag_blames_the_flag_not_the_robot_file(capsys) -> None:
    from silvia.cli import main

    assert main(["emulator", "--baud", "12345"]) == 2
    err = capsys.readouterr().err
    assert "--baud" in err and "12345" in err and "silvia.yaml" not in err
