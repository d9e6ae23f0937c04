#!/usr/bin/env python3
"""Regenerate tests/corpus/calibration/: malformed silvia-calibration/1 files, one fault each.

Each starts from a valid calibration of the bundled robot (its sha256 at generation time: the
checks that matter here come before the sha256 comparison, so a later change of the robot file
does not change which field a case names) and breaks one thing.
Usage: PYTHONPATH=. python tests/corpus/generate_calibration.py
"""

from __future__ import annotations

import copy
import datetime as dt
from dataclasses import replace
from pathlib import Path

import yaml

from silvia.calibration_data import StiffnessFit, calibration_to_dict, nominal_calibration
from silvia.robot import load_robot

OUT = Path(__file__).resolve().parent / "calibration"


def _knee(d):
    return d["joints"]["LF_knee"]


CASES = [
    ("other_robot", "a calibration of another robot", "robot.name", lambda d: d["robot"].update(name="silvia-2")),
    ("other_description", "made with another version of the robot description", "robot.sha256",
     lambda d: d["robot"].update(sha256="0" * 64)),
    ("sha_not_hex", "robot sha256 that is not a sha256", "robot.sha256", lambda d: d["robot"].update(sha256="abc")),
    ("nan_stiffness", "k is NaN", "joints.LF_knee.stiffness.k_nm_per_rad",
     lambda d: _knee(d)["stiffness"].update(k_nm_per_rad=float("nan"))),
    ("negative_stiffness", "k is negative", "joints.LF_knee.stiffness.k_nm_per_rad",
     lambda d: _knee(d)["stiffness"].update(k_nm_per_rad=-12.0)),
    ("zero_stiffness", "k is zero", "joints.LF_knee.stiffness.k_nm_per_rad",
     lambda d: _knee(d)["stiffness"].update(k_nm_per_rad=0)),
    ("r2_above_one", "an R² above 1", "joints.LF_knee.stiffness.r2", lambda d: _knee(d)["stiffness"].update(r2=1.2)),
    ("zero_torque_constant", "a torque constant of 0", "joints.RM_knee.torque_constants_nm_per_a[1]",
     lambda d: d["joints"]["RM_knee"].update(torque_constants_nm_per_a=[1.6, 0.0])),
    ("inf_offset", "an infinite zero offset", "joints.LF_hip_yaw.zero_offsets_rad[0]",
     lambda d: d["joints"]["LF_hip_yaw"].update(zero_offsets_rad=[float("inf"), 0.0])),
    ("offset_beyond_pi", "a zero offset beyond pi", "joints.LF_hip_yaw.zero_offsets_rad[1]",
     lambda d: d["joints"]["LF_hip_yaw"].update(zero_offsets_rad=[0.0, 4.0])),
    ("servo_ids_swapped", "servo ids that differ from the servo map", "joints.LF_knee.servos",
     lambda d: _knee(d).update(servos=[6, 5])),
    ("duplicate_servo", "one servo listed for two joints", "joints.LF_knee.servos", lambda d: _knee(d).update(servos=[3, 6])),
    ("unknown_joint_key", "a misspelt field", "joints.LF_knee", lambda d: _knee(d).update(stifness={})),
    ("missing_joint", "a joint of the robot missing", "joints", lambda d: d["joints"].pop("RR_knee")),
    ("schema_version", "a schema version this silvia does not read", "schema",
     lambda d: d.update(schema="silvia-calibration/2")),
    ("date_garbage", "a date that is not a date", "date", lambda d: d.update(date="last tuesday")),
    ("homing_huge", "a Homing Offset beyond the register", "joints.LF_knee.homing_offsets_counts[0]",
     lambda d: _knee(d).update(homing_offsets_counts=[2_000_000, 0])),
    ("routine_unknown", "an unknown routine", "routines[0]", lambda d: d.update(routines=["wiggle"])),
    ("torque_constants_text", "torque constants as text", "joints.LM_knee.torque_constants_nm_per_a[0]",
     lambda d: d["joints"]["LM_knee"].update(torque_constants_nm_per_a=["fast", 1.6])),
]


def main() -> None:
    robot = load_robot("silvia")
    cal = nominal_calibration(robot, note="corpus base")
    j = cal.joint("LF_knee")
    cal = cal.with_joints({"LF_knee": replace(j, stiffness=StiffnessFit(80.0, 0.9995, 0.01, 0.02, 17, 0.03))},
                          routine="stiffness")
    cal = replace(cal, date=dt.datetime(2026, 12, 14, 20, 0, tzinfo=dt.timezone.utc))
    base = calibration_to_dict(cal)
    OUT.mkdir(exist_ok=True)
    (OUT / "COMMAND").write_text("calibrate pairs --emulate --from {file}\n")
    for name, what, field, mutate in CASES:
        d = copy.deepcopy(base)
        mutate(d)
        text = yaml.safe_dump(d, sort_keys=False, default_flow_style=None, width=100)
        (OUT / f"{name}.yaml").write_text(f"# corpus: {what}\n# expect-field: {field}\n{text}")
    text = yaml.safe_dump(base, sort_keys=False, default_flow_style=None, width=100)
    cut = text[: text.index("  LF_knee:") + len("  LF_knee:\n    servos: [5, 6]\n")]
    (OUT / "truncated.yaml").write_text("# corpus: a file cut short in the middle of a joint (a copy or an editor can "
                                        "do that)\n# expect-field: joints.LF_knee.zero_offsets_rad\n" + cut)


if __name__ == "__main__":
    main()
