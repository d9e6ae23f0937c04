"""Regenerate the malformed-input corpus from the bundled files (run from the repository root).

    PYTHONPATH=$PWD python tests/corpus/generate.py

Each case is one file ``tests/corpus/<kind>/<name>.yaml`` whose first lines say what is wrong and
which field the error must name::

    # corpus: mass far beyond any robot (1e308 kg)
    # expect-field: mass

``tests/test_corpus.py`` runs every file through the command named in ``<kind>/COMMAND`` and
requires exit 2, the file and the field in the message, and no traceback. A new file kind is a
new folder with a COMMAND file and its cases; nothing else changes.
"""

from __future__ import annotations

import copy
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
ROBOT = yaml.safe_load((ROOT / "silvia" / "robots" / "silvia.yaml").read_text())
SCENARIO = yaml.safe_load((ROOT / "silvia" / "scenarios" / "parallel-wall.yaml").read_text())
PLAN = yaml.safe_load((HERE / "base_plan.yaml").read_text())
EXECUTOR = yaml.safe_load((ROOT / "silvia" / "config" / "executor.yaml").read_text())
FAULTS: dict[str, Any] = {"schema": "silvia-emulator-faults/1", "seed": 1, "drop_replies": {"rate": 0.01},
                          "overheat": [{"id": 3, "at_s": 1.0}]}

COMMANDS = {
    "robot": "emulator --robot {file}",
    "servo_map": "emulator --robot {file}",
    "scenario": "plan {file} --starts 1",
    "plan": "verify {file}",
    "emulator_faults": "emulator --faults {file}",
    "executor_config": "run {corpus}/base_plan.yaml --emulate --yes --config {file}",
}

BOMB = ("\nbomb_a: &a [x, x, x, x, x, x, x, x, x, x]\nbomb_b: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a, *a]\n"
        "bomb_c: &c [*b, *b, *b, *b, *b, *b, *b, *b, *b, *b]\nbomb_d: &d [*c, *c, *c, *c, *c, *c, *c, *c, *c, *c]\n"
        "bomb_e: &e [*d, *d, *d, *d, *d, *d, *d, *d, *d, *d]\nbomb_f: &f [*e, *e, *e, *e, *e, *e, *e, *e, *e, *e]\n"
        "bomb_g: [*f, *f, *f, *f, *f, *f, *f, *f, *f, *f]\n")


def at(d: Any, path: str) -> Any:
    for part in path.split("."):
        d = d[int(part)] if isinstance(d, list) else d[part]
    return d


def setp(path: str, value: Any) -> Callable[[Any], None]:
    def f(d: Any) -> None:
        *head, last = path.split(".")
        parent = at(d, ".".join(head)) if head else d
        if isinstance(parent, list):
            parent[int(last)] = value
        else:
            parent[last] = value
    return f


def delp(path: str) -> Callable[[Any], None]:
    def f(d: Any) -> None:
        *head, last = path.split(".")
        parent = at(d, ".".join(head)) if head else d
        del parent[int(last) if isinstance(parent, list) else last]
    return f


def rename(path: str, new: str) -> Callable[[Any], None]:
    def f(d: Any) -> None:
        *head, last = path.split(".")
        parent = at(d, ".".join(head)) if head else d
        parent[new] = parent.pop(last)
    return f


def both(*fs: Callable[[Any], None]) -> Callable[[Any], None]:
    def f(d: Any) -> None:
        for g in fs:
            g(d)
    return f


J0 = "legs.LF.joints.0"
J1 = "legs.LF.joints.1"
SJ = "servos.joints.LF_knee"
ROBOT_CASES: list[tuple[str, str, Any, str]] = [
    # name, what, mutation (callable) or raw text transform (str -> str), expected field
    ("mass_1e308", "mass far beyond any robot", setp("mass", 1.0e308), "mass"),
    ("mass_negative", "negative mass", setp("mass", -1.0), "mass"),
    ("mass_text", "mass as text", setp("mass", "ten"), "mass"),
    ("mass_nan", "mass NaN", setp("mass", float("nan")), "mass"),
    ("mass_huge_int", "integer too large for a float", setp("mass", 10 ** 400), "mass"),
    ("mass_inf", "mass infinite", setp("mass", float("inf")), "mass"),
    ("gravity_zero", "no gravity", setp("gravity", 0.0), "gravity"),
    ("gravity_huge", "gravity in the wrong unit", setp("gravity", 9810.0), "gravity"),
    ("com_short", "com with two entries", setp("com", [0.0, 0.0]), "com"),
    ("com_text", "com entry as text", setp("com", [0.0, "a", 0.0]), "com[1]"),
    ("com_km", "com 5 km away", setp("com", [0.0, 0.0, 5000.0]), "com[2]"),
    ("leg_names_list_entry", "a list where a leg name was expected", setp("leg_names", [["LF"], "LM", "LR", "RF", "RM", "RR"]), "leg_names[0]"),
    ("leg_names_duplicate", "a leg listed twice", setp("leg_names", ["LF", "LF", "LR", "RF", "RM", "RR"]), "leg_names"),
    ("leg_names_missing", "no leg_names", delp("leg_names"), "leg_names"),
    ("leg_names_mapping", "leg_names as a mapping", setp("leg_names", {"LF": 1}), "leg_names"),
    ("mount_rpyy", "misspelt mount key drops a yaw", rename("legs.LF.mount.rpy", "rpyy"), "legs.LF.mount.rpyy"),
    ("top_level_typo", "misspelt top-level key", rename("mass", "mas"), "mas"),
    ("axis_not_unit", "joint axis not a unit vector", setp(f"{J0}.axis", [0, 0, 2]), "legs.LF.joints[0].axis"),
    ("limits_reversed", "joint limits lower > upper", setp(f"{J1}.limits", [1.0, -1.0]), "legs.LF.joints[1].limits"),
    ("limits_huge", "joint limit of 1000 rad", setp(f"{J1}.limits", [-1000.0, 1.0]), "legs.LF.joints[1].limits[0]"),
    ("joint_name_twice", "a joint name used twice", setp(f"{J1}.name", "LF_hip_yaw"), "legs.LF.joints[1].name"),
    ("joint_name_list", "a list where a joint name was expected", setp(f"{J1}.name", ["x"]), "legs.LF.joints[1].name"),
    ("joint_unknown_key", "misspelt joint key", rename(f"{J0}.axis", "axes"), "legs.LF.joints[0].axes"),
    ("joints_mapping", "joints as a mapping", setp("legs.LF.joints", {"a": 1}), "legs.LF.joints"),
    ("leg_missing", "a listed leg without description", delp("legs.LF"), "legs"),
    ("leg_extra", "a described leg not listed", setp("legs.LX", {"mount": {"xyz": [0, 0, 0]}}), "legs"),
    ("leg_unknown_key", "misspelt leg key", rename("legs.RR.toe", "foot"), "legs.RR.foot"),
    ("tau_max_zero", "zero torque limit", setp("limits.tau_max", 0.0), "limits.tau_max"),
    ("toe_contact_model", "a toe contact model that does not exist", setp("toe_contact.model", "flat"), "toe_contact.model"),
    ("toe_contact_margin_negative", "a negative minimum support margin", setp("toe_contact.min_margin", -0.1),
     "toe_contact.min_margin"),
    ("toe_contact_missing", "no toe contact declared", delp("toe_contact"), "toe_contact"),
    ("max_jt_missing", "missing max_jt_inf", delp("limits.max_jt_inf"), "limits.max_jt_inf"),
    ("limits_unknown", "unknown limits key", setp("limits.tau_min", 1.0), "limits.tau_min"),
    ("height_1e12", "nominal height of 1e12 m", setp("nominal_stance.height", 1.0e12), "nominal_stance.height"),
    ("toe_text", "toe as text", setp("legs.LF.toe", "far"), "legs.LF.toe"),
    ("mount_xyz_four", "mount xyz with four entries", setp("legs.LF.mount.xyz", [0, 0, 0, 0]), "legs.LF.mount.xyz"),
    ("schema_v2", "a future schema", setp("schema", "silvia-robot/2"), "schema"),
    ("schema_missing", "no schema", delp("schema"), "schema"),
    ("schema_other_kind", "a scenario's schema", setp("schema", "silvia-scenario/1"), "schema"),
    ("name_number", "robot name as a number", setp("name", 42), "name"),
    ("duplicate_mass", "the mass written twice", lambda t: t.replace("gravity: 9.81", "gravity: 9.81\nmass: 11.0"), "mass"),
    ("alias_bomb", "an alias bomb", lambda t: t + BOMB, "bomb_g"),
    ("deep_nesting", "5000 nested lists", lambda t: t.replace("com: [0.0, 0.0, 0.0]", "com: " + "[" * 5000 + "]" * 5000), "com[0][0]"),
    ("recursive_alias", "a list that contains itself", lambda t: t + "\nloop: &l [1, *l]\n", "loop[1]"),
    ("nested_40", "40 nested lists", lambda t: t.replace("com: [0.0, 0.0, 0.0]", "com: " + "[" * 40 + "]" * 40), "com[0]"),
]

SERVO_CASES: list[tuple[str, str, Any, str]] = [
    ("id_253", "servo id out of range", setp(f"{SJ}.servos", [5, 253]), "servos.joints.LF_knee.servos[1]"),
    ("same_ids", "both servos of a pair the same", setp(f"{SJ}.servos", [5, 5]), "servos.joints.LF_knee.servos"),
    ("id_reused", "a servo id on two joints", setp(f"{SJ}.servos", [1, 6]), "servos.joints"),
    ("direction_zero", "direction 0", setp(f"{SJ}.direction", [1, 0]), "servos.joints.LF_knee.direction[1]"),
    ("servos_text", "servo ids as text", setp(f"{SJ}.servos", "5,6"), "servos.joints.LF_knee.servos"),
    ("servos_list_entry", "a list where a servo id was expected", setp(f"{SJ}.servos", [[5], 6]), "servos.joints.LF_knee.servos[0]"),
    ("kt_1e300", "torque constant of 1e300 N·m/A", setp("servos.torque_constant_nm_per_a", 1.0e300), "servos.torque_constant_nm_per_a"),
    ("joint_unknown_key", "misspelt joint key", rename(f"{SJ}.direction", "directions"), "servos.joints.LF_knee"),
    ("joint_missing", "a robot joint without servos", delp(SJ), "servos.joints"),
    ("joint_extra", "servos for a joint the robot lacks", setp("servos.joints.LF_ankle", {"servos": [40, 41], "direction": [1, -1]}), "servos.joints"),
    ("baud_12345", "a baud rate no servo has", setp("servos.baud_rate", 12345), "servos.baud_rate"),
    ("baud_4500000", "4.5 Mbps, not openable by the SDK", setp("servos.baud_rate", 4_500_000), "servos.baud_rate"),
    ("baud_huge_int", "baud rate beyond any integer", setp("servos.baud_rate", 10 ** 30), "servos.baud_rate"),
    ("operating_mode_1", "velocity mode", setp("servos.operating_mode", 1), "servos.operating_mode"),
    ("drive_mode_reverse", "reverse drive mode", setp("servos.drive_mode", 1), "servos.drive_mode"),
    ("return_delay_odd", "return delay not a multiple of 2 us", setp("servos.return_delay_time_us", 3), "servos.return_delay_time_us"),
    ("kt_zero", "zero torque constant", setp("servos.torque_constant_nm_per_a", 0), "servos.torque_constant_nm_per_a"),
    ("baudrate_typo", "misspelt baud_rate", rename("servos.baud_rate", "baudrate"), "servos.baudrate"),
    ("loss_window_negative", "negative loss window", setp("servos.monitor.loss_window_s", -1), "servos.monitor.loss_window_s"),
    ("num_retry_100", "100 retries", setp("servos.monitor.num_retry", 100), "servos.monitor.num_retry"),
    ("monitor_unknown", "misspelt monitor key", setp("servos.monitor.loss_window", 0.2), "servos.monitor"),
    ("gains_negative", "negative P gain", setp("servos.position_gains.p", -1), "servos.position_gains.p"),
    ("srl_5", "status return level 5", setp("servos.status_return_level", 5), "servos.status_return_level"),
    ("temperature_limit_500", "temperature limit 500 °C", setp("servos.temperature_limit_c", 500), "servos.temperature_limit_c"),
    ("servos_list", "servos section as a list", setp("servos", [1, 2]), "servos"),
    ("joints_list", "servo joints as a list", setp("servos.joints", [1, 2]), "servos.joints"),
]

IF = "initial.feet"
SCENARIO_CASES: list[tuple[str, str, Any, str]] = [
    ("robot_missing_file", "robot file that does not exist", setp("robot", "no-such-robot.yaml"), "robot"),
    ("robot_unknown_name", "unknown bundled robot", setp("robot", "spider"), "robot"),
    ("robot_list", "robot as a list", setp("robot", ["silvia"]), "robot"),
    ("mu_negative", "negative friction", setp("surfaces.0.mu", -1.0), "surfaces[0].mu"),
    ("normal_not_unit", "surface normal not unit", setp("surfaces.0.normal", [0, 0, 2]), "surfaces[0].normal"),
    ("surfaces_empty", "no surfaces", setp("surfaces", []), "surfaces"),
    ("surface_name_twice", "a surface name used twice", setp("surfaces.1.name", "ground"), "surfaces[1].name"),
    ("surface_unknown_key", "misspelt surface key", rename("surfaces.0.mu", "friction"), "surfaces[0].friction"),
    ("com_short", "initial com with two entries", setp("initial.com", [0.0, 0.21]), "initial.com"),
    ("foot_unknown_surface", "foot on a surface that does not exist", setp(f"{IF}.LF.surface", "ceiling"), "initial.feet.LF.surface"),
    ("foot_surface_list", "a list where a surface name was expected", setp(f"{IF}.LF.surface", ["ground"]), "initial.feet.LF.surface"),
    ("foot_off_surface", "foot 10 cm above its surface", setp(f"{IF}.LF.p", [0.3, 0.46, 0.1]), "initial.feet.LF.p"),
    ("foot_p_nan", "foot position NaN", setp(f"{IF}.LF.p", [float("nan"), 0.46, 0.0]), "initial.feet.LF.p[0]"),
    ("foot_unknown_leg", "a foot of a leg the robot lacks", setp("goal.feet.XX", {"p": [0, 0, 0]}), "goal.feet"),
    ("foot_missing", "a leg without goal", delp("goal.feet.RR"), "goal.feet.RR"),
    ("rounds_zero", "zero rounds", setp("planner.rounds", 0), "planner.rounds"),
    ("rounds_1000", "1000 rounds", setp("planner.rounds", 1000), "planner.rounds"),
    ("rounds_float", "rounds as a float", setp("planner.rounds", 2.5), "planner.rounds"),
    ("reach_radius_1e200", "a reach radius that overflows when squared", setp("planner.reach_radius", 1.0e200), "planner.reach_radius"),
    ("s_mu_text", "s_mu as text", setp("planner.s_mu", "a"), "planner.s_mu"),
    ("planner_unknown", "misspelt planner key", setp("planner.stepsize", 1), "planner.stepsize"),
    ("method_magic", "unknown complementarity method", setp("planner.complementarity.method", "magic"), "planner.complementarity.method"),
    ("starts_huge_int", "10**30 starts", setp("planner.starts", 10 ** 30), "planner.starts"),
    ("seed_negative", "negative seed", setp("planner.seed", -1), "planner.seed"),
    ("description_list", "description as a list", setp("description", ["a", "b"]), "description"),
    ("torque_model_bogus", "unknown torque model", setp("planner.torque_model", "magic"), "planner.torque_model"),
    ("weights_inf", "infinite weight", setp("planner.weights.terminal", float("inf")), "planner.weights.terminal"),
    ("rpy_text", "initial rpy entry as text", setp("initial.rpy", [0, 0, "x"]), "initial.rpy[2]"),
    ("name_missing", "no name", delp("name"), "name"),
    ("min_support_force_2", "support fraction above 1", setp("planner.min_support.force", 2.0), "planner.min_support.force"),
    ("bounds_off_plane", "bounds vertex off its plane", setp("surfaces.0.bounds", [[0, 0, 0], [1, 0, 0], [1, 1, 0.5]]), "surfaces[0].bounds[2]"),
    ("bounds_non_convex", "non-convex bounds", setp("surfaces.0.bounds", [[0, 0, 0], [2, 0, 0], [1, 0.2, 0], [2, 2, 0], [0, 2, 0]]), "surfaces[0].bounds"),
    ("schema_v2", "a future schema", setp("schema", "silvia-scenario/2"), "schema"),
    ("duplicate_rounds", "planner.rounds written twice", lambda t: t.replace("  rounds: 2 ", "  rounds: 2\n  rounds: 3 "), "planner.rounds"),
    ("alias_bomb", "an alias bomb", lambda t: t + BOMB, "bomb_g"),
]

RL = "rounds.1.legs.LF"
PLAN_CASES: list[tuple[str, str, Any, str]] = [
    ("mass_1e308", "a robot of 1e308 kg (used to verify OK: infinite tolerance)",
     both(setp("robot.description.mass", 1.0e308), setp("parameters.mass", 1.0e308)), "robot.description.mass"),
    ("robot_mass_1e308_only", "robot description mass 1e308", setp("robot.description.mass", 1.0e308), "robot.description.mass"),
    ("lifted_nested", "a list inside a lifted entry", setp("lifted", [["LF", ["x"]]]), "lifted[0][1]"),
    ("lifted_text", "lifted as text", setp("lifted", "LF"), "lifted"),
    ("lifted_unknown_leg", "an unknown leg lifted", setp("lifted", [["ZZ"]]), "lifted[0]"),
    ("solver_list", "solver as a list", setp("solver", [1, 2]), "solver"),
    ("scenario_file_text", "scenario.file_as_written as text", setp("scenario.file_as_written", "text"), "scenario.file_as_written"),
    ("force_inf", "infinite contact force", setp(f"{RL}.f", [float("inf"), 0.0, 0.0]), "rounds[1].legs.LF.f[0]"),
    ("force_1e300", "contact force of 1e300 N", setp(f"{RL}.f", [1.0e300, 0.0, 0.0]), "rounds[1].legs.LF.f[0]"),
    ("q_short", "two joint angles for a three-joint leg", setp(f"{RL}.q", [0.0, 0.0]), "rounds[1].legs.LF.q"),
    ("surface_list", "a list where a surface name was expected", setp(f"{RL}.surface", ["left_wall"]), "rounds[1].legs.LF.surface"),
    ("surface_unknown", "a surface not in the plan", setp(f"{RL}.surface", "ceiling"), "rounds[1].legs.LF.surface"),
    ("state_flying", "unknown leg state", setp(f"{RL}.state", "flying"), "rounds[1].legs.LF.state"),
    ("round_number_wrong", "rounds out of order", setp("rounds.1.round", 5), "rounds[1].round"),
    ("rounds_empty", "no rounds", setp("rounds", []), "rounds"),
    ("rounds_one_short", "one round missing", lambda d: d["rounds"].pop(), "rounds"),
    ("s_mu_zero", "zero friction factor", setp("parameters.s_mu", 0.0), "parameters.s_mu"),
    ("mass_disagrees", "parameters.mass not the robot's", setp("parameters.mass", 11.0), "parameters.mass"),
    ("format_v9", "a future plan format", setp("format", "silvia-plan/9"), "format"),
    ("robot_rpyy", "misspelt key in the robot description", rename("robot.description.legs.LF.mount.rpy", "rpyy"), "legs.LF.mount.rpyy"),
    ("goal_surface_unknown", "goal on an unknown surface", setp("scenario.goal.LF.surface", "ceiling"), "scenario.goal.LF.surface"),
    ("goal_surface_list", "goal surface as a list", setp("scenario.goal.LF.surface", [1]), "scenario.goal.LF.surface"),
    ("goal_p_missing", "goal without a position", delp("scenario.goal.LF.p"), "scenario.goal.LF.p"),
    ("normal_not_unit", "surface normal not unit", setp("scenario.surfaces.0.normal", [0, 0, 3]), "scenario.surfaces[0].normal"),
    ("com_nan", "round com NaN", setp("rounds.0.com", [float("nan"), 0.0, 0.2]), "rounds[0].com[0]"),
    ("created_list", "created as a list", setp("created", [1]), "created"),
    ("leg_extra", "a leg the robot lacks", setp("rounds.1.legs.XX", {"p": [0, 0, 0]}), "rounds[1].legs"),
    ("rounds_huge_int", "parameters.rounds 10**40", setp("parameters.rounds", 10 ** 40), "parameters.rounds"),
    ("sequence_number", "sequence as a number", setp("sequence", 5), "sequence"),
    ("robot_description_missing", "no robot description", delp("robot.description"), "robot.description"),
    ("p_scalar", "toe position as a number", setp(f"{RL}.p", 3), "rounds[1].legs.LF.p"),
    ("torque_model_x", "unknown torque model", setp("parameters.torque_model", "x"), "parameters.torque_model"),
    ("duplicate_sequence", "sequence written twice", lambda t: t.replace("\nsequence: ", "\nsequence: 1-1\nsequence: ", 1), "sequence"),
    ("alias_bomb", "an alias bomb", lambda t: t + BOMB, "bomb_g"),
]

FAULT_CASES: list[tuple[str, str, Any, str]] = [
    ("overheat_absent_servo", "overheat of a servo not on the bus", setp("overheat", [{"id": 3, "at_s": 1.0}, {"id": 99, "at_s": 1.0}]), "overheat[1].id"),
    ("silence_absent_servo", "silencing a servo not on the bus", setp("silence", [99]), "silence[0]"),
    ("stick_absent_servo", "a stuck sensor on a servo not on the bus", setp("stick_temperature", [{"id": 77, "celsius": 40}]), "stick_temperature[0].id"),
    ("sag_absent_servo", "a voltage sag on a servo not on the bus", setp("voltage_sag", [{"volts": 9.0, "ids": [1, 77]}]), "voltage_sag[0].ids[1]"),
    ("drop_absent_servo", "dropping replies of a servo not on the bus", setp("drop_replies", {"rate": 0.1, "ids": [40]}), "drop_replies.ids[0]"),
    ("drop_rate_2", "a drop rate above 1", setp("drop_replies", {"rate": 2.0}), "drop_replies.rate"),
    ("drop_reply_typo", "misspelt drop_replies", rename("drop_replies", "drop_reply"), "drop_reply"),
    ("silence_300", "servo id 300", setp("silence", [300]), "silence[0]"),
    ("seed_negative", "negative seed", setp("seed", -1), "seed"),
    ("seed_huge_int", "seed of 10**40", setp("seed", 10 ** 40), "seed"),
    ("stick_1e9", "a stuck sensor at 1e9 °C", setp("stick_temperature", [{"id": 3, "celsius": 1.0e9}]), "stick_temperature[0].celsius"),
    ("sag_negative", "negative supply voltage", setp("voltage_sag", [{"volts": -1.0}]), "voltage_sag[0].volts"),
    ("overload_negative_time", "overload before time 0", setp("overload", [{"id": 3, "at_s": -1.0}]), "overload[0].at_s"),
    ("corrupt_rate_text", "corrupt rate as text", setp("corrupt_crc", {"rate": "x"}), "corrupt_crc.rate"),
    ("schema_wrong", "a robot's schema", setp("schema", "silvia-robot/1"), "schema"),
    ("overheat_mapping", "overheat as a mapping", setp("overheat", {"id": 3}), "overheat"),
    ("drop_ids_nested", "a list where a servo id was expected", setp("drop_replies", {"rate": 0.1, "ids": [[1]]}), "drop_replies.ids[0]"),
    ("overheat_unknown_key", "misspelt overheat key", setp("overheat", [{"id": 3, "when": 1.0}]), "overheat[0]"),
    ("sag_zero_duration", "zero-length sag", setp("voltage_sag", [{"volts": 9.0, "duration_s": 0.0}]), "voltage_sag[0].duration_s"),
    ("duplicate_seed", "seed written twice", lambda t: t.replace("seed: 1", "seed: 1\nseed: 2"), "seed"),
    ("alias_bomb", "an alias bomb", lambda t: t + BOMB, "bomb_g"),
    ("at_s_inf", "overheat at infinite time", setp("overheat", [{"id": 3, "at_s": float("inf")}]), "overheat[0].at_s"),
]

EXECUTOR_CASES: list[tuple[str, str, Any, str]] = [
    ("rate_zero", "a 0 Hz loop", setp("loop.rate_hz", 0), "loop.rate_hz"),
    ("rate_text", "rate as text", setp("loop.rate_hz", "fast"), "loop.rate_hz"),
    ("rate_huge", "a 1e12 Hz loop", setp("loop.rate_hz", 1.0e12), "loop.rate_hz"),
    ("loop_typo", "misspelt loop key", rename("loop.rate_hz", "rate"), "loop.rate"),
    ("abort_above_warn", "torque warn fraction as a list", setp("torque.warn_fraction", [0.9]), "torque.warn_fraction"),
    ("tracking_nan", "tracking abort NaN", setp("tracking.abort_rad", float("nan")), "tracking.abort_rad"),
    ("heartbeat_negative", "negative heartbeat timeout", setp("can.heartbeat_timeout_s", -1.0), "can.heartbeat_timeout_s"),
    ("schema_wrong", "a robot's schema", setp("schema", "silvia-robot/1"), "schema"),
    ("temperature_missing", "no temperature section", delp("temperature"), "temperature"),
    ("duplicate_rate", "rate written twice", lambda t: t.replace("  rate_hz: 100", "  rate_hz: 100\n  rate_hz: 200"), "loop.rate_hz"),
    ("alias_bomb", "an alias bomb", lambda t: t + BOMB, "bomb_g"),
]

KINDS = {
    "robot": (ROBOT, ROBOT_CASES, (ROOT / "silvia" / "robots" / "silvia.yaml").read_text()),
    "servo_map": (ROBOT, SERVO_CASES, None),
    "scenario": (SCENARIO, SCENARIO_CASES, (ROOT / "silvia" / "scenarios" / "parallel-wall.yaml").read_text()),
    "plan": (PLAN, PLAN_CASES, (HERE / "base_plan.yaml").read_text()),
    "emulator_faults": (FAULTS, FAULT_CASES, None),
    "executor_config": (EXECUTOR, EXECUTOR_CASES, (ROOT / "silvia" / "config" / "executor.yaml").read_text()),
}


def main() -> None:
    total = 0
    for kind, (base, cases, text) in KINDS.items():
        folder = HERE / kind
        if folder.exists():
            shutil.rmtree(folder)
        folder.mkdir()
        (folder / "COMMAND").write_text(COMMANDS[kind] + "\n")
        for name, what, change, field in cases:
            raw = text if text is not None else yaml.safe_dump(base, sort_keys=False, default_flow_style=None)
            try:
                out = change(raw)
                assert isinstance(out, str)
            except (TypeError, AttributeError, AssertionError):
                data = copy.deepcopy(base)
                change(data)
                out = yaml.safe_dump(data, sort_keys=False, width=100, default_flow_style=None)
            header = f"# corpus: {what}\n# expect-field: {field}\n"
            (folder / f"{name}.yaml").write_text(header + out)
            total += 1
    print(f"{total} corpus files written under {HERE}")


if __name__ == "__main__":
    main()
