"""`silvia scan` against the emulator (dynamixel-sdk on the pty) and with bad input."""

from __future__ import annotations

import json

import pytest

from drivers.dynamixel.tables import HW_ERR_OVERLOAD
from silvia.cli import main


def test_broadcast_scan_lists_all_36_servos_as_json(emu, capsys: pytest.CaptureFixture[str]) -> None:
    emu.faults.overload(9)
    emu.faults.voltage_sag(11.1)
    emu.advance(0.02)                          # present values are published by a physics step
    assert main(["scan", "--port", emu.port, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["method"] == "broadcast ping"
    servos = {s["id"]: s for s in out["servos"]}
    assert sorted(servos) == list(range(1, 37))
    s1 = servos[1]
    assert (s1["model"], s1["model_name"], s1["firmware"]) == (321, "MX-106(2.0)", 45)
    assert s1["temperature_c"] == 25.0 and s1["voltage_v"] == 11.1 and s1["hardware_error"] == 0
    assert servos[9]["hardware_error"] == HW_ERR_OVERLOAD and servos[9]["hardware_error_names"] == "overload"


def test_scan_of_an_id_range_prints_a_table(emu, capsys: pytest.CaptureFixture[str]) -> None:
    emu.faults.silence(2)
    assert main(["scan", "--port", emu.port, "--ids", "1-3"]) == 0
    out = capsys.readouterr().out
    assert "2 servo(s) on" in out and "ping of 3 id(s)" in out
    lines = [ln.split() for ln in out.splitlines()[2:]]
    assert [ln[0] for ln in lines] == ["1", "3"]
    assert lines[0][1:3] == ["MX-106(2.0)", "45"]


def test_no_servo_found_is_exit_1(emu, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["scan", "--port", emu.port, "--ids", "100"]) == 1
    assert "no servo answered" in capsys.readouterr().err


@pytest.mark.parametrize("argv, message", [
    (["--port", "/dev/no-such-port"], "find the adapter's port with `ls /dev/serial/by-id/`"),
    (["--port", "/dev/no-such-port", "--baud", "4500000"], "cannot be opened by the Python dynamixel-sdk"),
    (["--port", "/dev/no-such-port", "--ids", "1-300"], "--ids: ids must be ranges within 0..252"),
])
def test_bad_input_is_exit_2_with_a_fix(argv: list[str], message: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["scan", *argv]) == 2
    assert message in capsys.readouterr().err
