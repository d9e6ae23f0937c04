"""``silvia calibrate ...`` end to end on the emulator: exit codes, the store, progress output."""

from __future__ import annotations

import pytest
import yaml

from silvia.cli import main


def test_stiffness_on_the_emulator_writes_a_new_calibration_each_time(tmp_path, capsys):
    store = tmp_path / "cal"
    assert main(["calibrate", "stiffness", "--emulate", "--joints", "LF_knee", "--store", str(store),
                 "--note", "first"]) == 0
    out = capsys.readouterr().out
    assert "[stiffness] LF_knee (joint 1/1): step 17/17" in out
    assert "emulator truth LF_knee: k = 82.18 N·m/rad" in out
    first = sorted(p for p in store.glob("silvia-*.yaml"))
    assert len(first) == 1
    data = yaml.safe_load(first[0].read_text())
    assert data["joints"]["LF_knee"]["stiffness"]["k_nm_per_rad"] == pytest.approx(82.18, rel=0.01)
    assert "stiffness" not in data["joints"]["LF_hip_yaw"] and data["operator_note"] == "first"
    assert main(["calibrate", "pairs", "--emulate", "--joints", "RR_knee", "--store", str(store)]) == 0
    files = sorted(store.glob("silvia-*.yaml"))
    assert len(files) == 2
    pointer = yaml.safe_load((store / "in_use.yaml").read_text())
    newest = yaml.safe_load((store / pointer["in_use"]).read_text())
    assert newest["routines"] == ["pairs"] and newest["based_on"] == first[0].name
    # the stiffness of the first session is carried over into the second
    assert newest["joints"]["LF_knee"]["stiffness"] == data["joints"]["LF_knee"]["stiffness"]
    capsys.readouterr()
    assert main(["calibrate", "show", "--store", str(store)]) == 0
    listing = capsys.readouterr().out
    assert f"* {pointer['in_use']}" in listing and first[0].name in listing


def test_torque_constant_to_a_single_file(tmp_path, capsys):
    out_file = tmp_path / "kt.yaml"
    assert main(["calibrate", "torque-constant", "--emulate", "--joints", "LM_hip_yaw", "-o", str(out_file),
                 "--store", str(tmp_path / "none")]) == 0
    data = yaml.safe_load(out_file.read_text())
    assert data["joints"]["LM_hip_yaw"]["torque_constants_nm_per_a"] == pytest.approx([1.615, 1.615], rel=0.01)
    assert not (tmp_path / "none").exists()
    assert main(["calibrate", "torque-constant", "--emulate", "--joints", "LM_hip_yaw", "-o", str(out_file)]) == 2
    assert "exists; a calibration never overwrites another" in capsys.readouterr().err


def test_bad_input_exits_2_before_anything_moves(tmp_path, capsys):
    assert main(["calibrate", "stiffness", "--emulate", "--joints", "LF_kneee", "--store", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "--joints" in err and "LF_kneee" in err
    bad = tmp_path / "bad.yaml"
    bad.write_text("schema: silvia-calibration/1\nrobot: {name: other}\n")
    assert main(["calibrate", "pairs", "--emulate", "--from", str(bad), "--store", str(tmp_path)]) == 2
    assert "robot.sha256" in capsys.readouterr().err
    assert main(["calibrate", "show", "--store", str(tmp_path / "empty")]) == 1


def test_jacobian_prints_the_search_next_to_the_stored_constant(capsys):
    assert main(["calibrate", "jacobian", "--grid", "15"]) == 0
    out = capsys.readouterr().out
    assert "max ||J^T||_inf = 0.8314 m" in out and "0.9635 m" in out
    assert "[jacobian] leg RR (6/6)" in out
    assert main(["calibrate", "jacobian", "--grid", "1"]) == 2


def test_homing_offsets_that_do_not_match_the_calibration_are_refused(tmp_path, capsys, monkeypatch):
    """A servo whose Homing Offset was changed behind the calibration's back: exit 2 before torque."""
    from drivers.emulator import bus as emu_bus
    from drivers.dynamixel.tables import Reg

    original = emu_bus.BusEmulator.start

    def start_with_a_changed_servo(self):
        port = original(self)
        self.servo(6).poke(Reg.HOMING_OFFSET, 12)
        return port

    monkeypatch.setattr(emu_bus.BusEmulator, "start", start_with_a_changed_servo)
    assert main(["calibrate", "pairs", "--emulate", "--joints", "LF_knee", "--store", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "id 6 (LF_knee, servo 2 of 2): Homing Offset is 12 counts, the calibration recorded 0" in err
    assert not list(tmp_path.glob("*.yaml"))
