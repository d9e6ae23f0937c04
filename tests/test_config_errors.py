"""Bad robot and scenario files fail with messages that name the field and the fix."""

import re
from pathlib import Path

import pytest
import yaml

from silvia.errors import ConfigError
from silvia.robot import bundled_robot_path, load_robot
from silvia.scenario import load_scenario

SCENARIO = Path(__file__).resolve().parents[1] / "silvia" / "scenarios" / "parallel-wall.yaml"


def _write(tmp_path: Path, data, name="scenario.yaml") -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data, sort_keys=False) if not isinstance(data, str) else data)
    return p


def _scenario_data():
    return yaml.safe_load(SCENARIO.read_text())


def _copy_robot(tmp_path: Path, mutate) -> Path:
    data = yaml.safe_load(bundled_robot_path("silvia").read_text())
    mutate(data)
    return _write(tmp_path, data, "robot.yaml")


def test_unknown_scenario_lists_the_bundled_ones():
    with pytest.raises(ConfigError, match=r"unknown scenario 'parallel-wal'.*bundled scenarios: \[[^]]*'parallel-wall'"):
        load_scenario("parallel-wal")


def test_missing_scenario_file():
    with pytest.raises(ConfigError, match="scenario file not found"):
        load_scenario("no/such/file.yaml")


def test_malformed_yaml_reports_the_line(tmp_path):
    p = _write(tmp_path, "schema: silvia-scenario/1\nsurfaces: [\n  - {name: ground\n")
    with pytest.raises(ConfigError, match=r"malformed YAML at line \d+"):
        load_scenario(p)


def test_wrong_schema_version(tmp_path):
    d = _scenario_data()
    d["schema"] = "silvia-scenario/7"
    with pytest.raises(ConfigError, match=r"schema: schema version 7 is not supported"):
        load_scenario(_write(tmp_path, d))


@pytest.mark.parametrize(
    "mutate, field, message",
    [
        (lambda d: d["planner"].pop("s_mu"), "planner.s_mu", "missing required field"),
        (lambda d: d["planner"].__setitem__("s_tau", -1.0), "planner.s_tau", "must be > 0"),
        (lambda d: d["planner"].__setitem__("s_mu", 0), "planner.s_mu", "must be > 0"),
        (lambda d: d["planner"].__setitem__("s_mu", float("nan")), "planner.s_mu", "finite"),
        (lambda d: d["planner"].__setitem__("rounds", 0), "planner.rounds", "must be >= 1"),
        (lambda d: d["planner"].__setitem__("torque_model", "exact"), "planner.torque_model", "must be one of"),
        (lambda d: d["planner"].__setitem__("stepsize", 1), "planner", "unknown field"),
        (lambda d: d["surfaces"][1].__setitem__("normal", [0, -2, 0]), "surfaces[1].normal", "unit vector"),
        (lambda d: d["surfaces"][2].__setitem__("mu", -0.5), "surfaces[2].mu", "must be > 0"),
        (lambda d: d["initial"]["feet"]["LF"].__setitem__("surface", "ceiling"), "initial.feet.LF.surface", "unknown surface"),
        (lambda d: d["initial"]["feet"]["LM"].__setitem__("p", [0.0, 0.49, 0.05]), "initial.feet.LM.p", "mm from surface"),
        (lambda d: d["goal"]["feet"].pop("RR"), "goal.feet.RR", "missing required field"),
        (lambda d: d["goal"]["feet"]["RF"].__setitem__("p", [0.2, "x", 0.1]), "goal.feet.RF.p[1]", "expected a number"),
    ],
)
def test_scenario_field_errors_name_the_field(tmp_path, mutate, field, message):
    d = _scenario_data()
    d["robot"] = str(bundled_robot_path("silvia"))
    mutate(d)
    with pytest.raises(ConfigError) as e:
        load_scenario(_write(tmp_path, d))
    assert field in str(e.value), str(e.value)
    assert re.search(message, str(e.value)), str(e.value)


@pytest.mark.parametrize(
    "mutate, field, message",
    [
        (lambda d: d.__setitem__("mass", -10.0), "mass", "must be > 0"),
        (lambda d: d["limits"].pop("tau_max"), "limits.tau_max", "missing required field"),
        (lambda d: d["legs"]["LF"]["joints"][1].__setitem__("limits", [1.0, -1.0]), "legs.LF.joints[1].limits", "lower < upper"),
        (lambda d: d["legs"]["RM"]["joints"][0].__setitem__("axis", [0, 0, 0.5]), "legs.RM.joints[0].axis", "unit vector"),
        (lambda d: d["legs"].pop("LR"), "legs", "have no description"),
        (lambda d: d["legs"]["LM"]["joints"][2].__setitem__("name", "LM_hip_yaw"), "legs.LM.joints[2]", "used twice"),
    ],
)
def test_robot_field_errors_name_the_field(tmp_path, mutate, field, message):
    with pytest.raises(ConfigError) as e:
        load_robot(_copy_robot(tmp_path, mutate))
    assert field in str(e.value) and re.search(message, str(e.value)), str(e.value)


def test_unknown_robot_name():
    with pytest.raises(ConfigError, match=r"unknown robot 'silvi'.*bundled robots: \['silvia', 'silvia-bar-toes'\]"):
        load_robot("silvi")


def test_bundled_files_load():
    sc = load_scenario("parallel-wall")
    assert sc.robot.leg_names == ("LF", "LM", "LR", "RF", "RM", "RR")
    assert sc.planner.s_mu == 1.1 and sc.planner.s_tau == 1.8 and sc.planner.rounds == 2
    assert abs(sc.surface("left_wall").origin[1] - sc.surface("right_wall").origin[1]) == pytest.approx(1.23)


def test_atomic_writes_get_the_usual_file_permissions(tmp_path) -> None:
    """A plan written atomically is readable like any other file (mkstemp alone makes it 0600)."""
    import os

    from silvia.yamlio import atomic_write_text

    umask = os.umask(0o022)
    try:
        p = atomic_write_text(tmp_path / "plan.yaml", "a: 1\n")
    finally:
        os.umask(umask)
    assert (p.stat().st_mode & 0o777) == 0o644
