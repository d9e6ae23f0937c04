"""The hardware rig: every set-up step waits for the operator, who can abort; loads are spelled out."""

from __future__ import annotations

import pytest

from calibration.errors import CalibrationAborted
from calibration.rig import OperatorRig


def test_operator_confirms_each_step_and_q_aborts():
    asked: list[str] = []
    answers = iter(["", "q"])
    rig = OperatorRig(9.81, 0.2, out=lambda text: None, ask=lambda prompt: (asked.append(prompt), next(answers))[1],
                      sleep=lambda s: None)
    rig.confirm("put a block under the LF toe")
    assert "put a block under the LF toe" in asked[0] and "Enter" in asked[0]
    with pytest.raises(CalibrationAborted, match="aborted by the operator; the robot holds its posture"):
        rig.confirm("next step")


def test_a_known_load_is_spelled_out_as_a_mass_at_a_lever():
    asked: list[str] = []
    rig = OperatorRig(9.81, 0.25, out=lambda text: None, ask=lambda prompt: (asked.append(prompt), "")[1])
    rig.apply_load("LF_knee", -1.5)
    assert "LF_knee: apply -1.50 N·m" in asked[0]
    assert "hang 0.612 kg at 0.25 m from the joint axis so that it pulls towards -q" in asked[0]
    rig.apply_load("LF_knee", 0.0)
    assert "remove the load" in asked[1]
