"""The plan file, the exact-physics verifier and the plan/verify command line."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from silvia.cli import main
from silvia.plan import load_plan, write_plan
from silvia.verify import verify_plan

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def plan_file(tmp_path_factory):
    """One planned nominal transition (the tripod imposed: the file, not the search, is under test)."""
    from tests.shared_solves import plan_file as shared_plan_file

    out = shared_plan_file(tmp_path_factory.mktemp("plan"), "parallel-wall", "--sequence", "LF LR RM / LM RF RR",
                           "--workers", "1")
    return out.rename(out.with_name("pw.yaml"))


def _mutated(tmp_path, plan_file, mutate):
    data = yaml.safe_load(plan_file.read_text())
    mutate(data)
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


def _stance_leg(data, j):
    return next(leg for leg, v in data["rounds"][j]["legs"].items() if v["state"] == "stance")


def test_written_plan_is_self_contained_and_verifies(plan_file):
    data = yaml.safe_load(plan_file.read_text())
    assert data["format"] == "silvia-plan/1"
    assert data["robot"]["description"]["mass"] == 10.0 and len(data["robot"]["sha256"]) == 64
    assert {s["name"] for s in data["scenario"]["surfaces"]} == {"ground", "left_wall", "right_wall"}
    for key in ("s_mu", "s_tau", "tau_max", "switchability", "torque_model"):
        assert key in data["parameters"]
    r0 = data["rounds"][0]
    assert r0["round"] == 0 and set(r0["legs"]) == {"LF", "LM", "LR", "RF", "RM", "RR"}
    assert set(r0["legs"]["LF"]) == {"p", "f", "surface", "state", "q"}
    assert verify_plan(load_plan(plan_file)) == []


def test_plan_round_trips_through_write(plan_file, tmp_path):
    plan = load_plan(plan_file)
    again = write_plan(plan, tmp_path / "copy.yaml")
    b = load_plan(again)
    for ra, rb in zip(plan.rounds, b.rounds):
        np.testing.assert_allclose(ra.com, rb.com)
        for leg in ra.legs:
            np.testing.assert_allclose(ra.legs[leg].f, rb.legs[leg].f, atol=1e-6)


def test_verifier_catches_a_changed_force(plan_file, tmp_path):
    def mutate(d):
        leg = _stance_leg(d, 1)
        d["rounds"][1]["legs"][leg]["f"][2] += 15.0
    v = verify_plan(load_plan(_mutated(tmp_path, plan_file, mutate)))
    assert any(x.check == "equilibrium" and x.round == 1 for x in v), [str(x) for x in v]


def test_verifier_catches_a_moved_stance_foot(plan_file, tmp_path):
    moved = {}

    def mutate(d):
        leg = _stance_leg(d, 2)  # loaded in round 2, so it must stand where it stood in round 1
        moved["leg"] = leg
        d["rounds"][2]["legs"][leg]["p"][0] += 0.03
    v = verify_plan(load_plan(_mutated(tmp_path, plan_file, mutate)))
    checks = {(x.check, x.leg) for x in v}
    assert ("slip", moved["leg"]) in checks and ("kinematics", moved["leg"]) in checks, [str(x) for x in v]


def test_verifier_catches_a_foot_inside_a_wall(plan_file, tmp_path):
    def mutate(d):
        d["rounds"][2]["legs"]["LM"]["p"][1] = 0.70  # 85 mm into the left wall
    v = verify_plan(load_plan(_mutated(tmp_path, plan_file, mutate)))
    assert any(x.check == "penetration" and x.leg == "LM" and x.round == 2 for x in v), [str(x) for x in v]


def test_verifier_catches_a_round_zero_that_is_not_the_initial_stance(plan_file, tmp_path):
    def mutate(d):
        d["rounds"][0]["legs"]["RR"]["p"][0] += 0.02
    v = verify_plan(load_plan(_mutated(tmp_path, plan_file, mutate)))
    assert any(x.check == "initial stance" and x.leg == "RR" for x in v), [str(x) for x in v]


def test_verifier_catches_excess_torque_and_friction(plan_file, tmp_path):
    def mutate(d):
        for v in d["rounds"][2]["legs"].values():
            if v["state"] == "stance":
                v["f"] = [3 * x for x in v["f"]]
    v = verify_plan(load_plan(_mutated(tmp_path, plan_file, mutate)))
    assert any(x.check == "torque" for x in v) and any(x.check == "equilibrium" for x in v)


def test_verify_cli_exit_codes_and_json(plan_file, tmp_path, capsys):
    assert main(["verify", str(plan_file), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["ok"] is True and out["violations"] == []

    bad = _mutated(tmp_path, plan_file, lambda d: d["rounds"][2]["legs"]["RM"]["p"].__setitem__(1, -0.70))
    assert main(["verify", str(bad)]) == 1
    text = capsys.readouterr().out
    assert "round 2 RM: penetration" in text


@pytest.mark.parametrize("mutate, message", [
    (lambda d: d.__setitem__("format", "silvia-plan/9"), "not supported"),
    (lambda d: d["rounds"][1]["legs"]["LF"].__setitem__("f", [0.0, float("nan"), 0.0]), "rounds[1].legs.LF.f[1]"),
    (lambda d: d["rounds"][1]["legs"]["LF"].__setitem__("surface", "ceiling"), "unknown surface 'ceiling'"),
    (lambda d: d["rounds"].pop(), "expected 3 rounds"),
    (lambda d: d["parameters"].__setitem__("s_tau", 0), "parameters.s_tau"),
])
def test_malformed_plan_is_bad_input(plan_file, tmp_path, capsys, mutate, message):
    assert main(["verify", str(_mutated(tmp_path, plan_file, mutate))]) == 2
    assert message in capsys.readouterr().err


def test_plan_json_fields(tmp_path, capsys):
    out = tmp_path / "p.yaml"
    assert main(["plan", "parallel-wall", "--starts", "2", "--json", "-o", str(out)]) == 0
    d = json.loads(capsys.readouterr().out)
    for key in ("status", "sequence", "lifted", "cost", "solve_time_s", "alternatives", "max_friction_use",
                "max_torque_use"):
        assert key in d
    assert d["status"] == "solved" and out.exists()
    assert d["sequence"] == "-".join(str(len(x)) for x in d["lifted"] if x)
    assert 0 < d["max_friction_use"] <= 1 + 1e-6 and 0 < d["max_torque_use"] <= 1 + 1e-6


def test_infeasible_plan_exits_1_names_torque_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "never.yaml"
    code = main(["plan", "parallel-wall", "--torque-model", "bound", "--starts", "2", "--json", "-o", str(out)])
    assert code == 1
    d = json.loads(capsys.readouterr().out)
    assert d["status"] == "infeasible" and d["infeasible_because"] == ["torque"]
    assert not out.exists() and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("argv, message", [
    (["plan", "no-such-scenario"], "unknown scenario"),
    (["plan", "parallel-wall", "--s-mu", "0"], "--s-mu must be a finite number > 0"),
    (["plan", "parallel-wall", "--s-tau", "-1.8"], "--s-tau must be a finite number > 0"),
    (["plan", "parallel-wall", "--s-mu", "nan"], "--s-mu must be a finite number > 0"),
    (["plan", "parallel-wall", "--rounds", "0"], "--rounds must be between 1 and 20"),
    (["plan", "parallel-wall", "-o", "/no/such/folder/p.yaml"], "output folder /no/such/folder does not exist"),
    (["verify", "/no/such/plan.yaml"], "file not found"),
])
def test_bad_input_exits_2_with_a_message(argv, message):
    proc = subprocess.run([sys.executable, "-m", "silvia.cli", *argv], capture_output=True, text=True, cwd=ROOT,
                          timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr


def test_imposed_tripod_sequence_plans_and_verifies(tmp_path, capsys):
    out = tmp_path / "tripod.yaml"
    assert main(["plan", "parallel-wall", "--sequence", "LF LR RM / LM RF RR", "--json", "-o", str(out)]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["sequence"] == "3-3" and [set(x) for x in d["lifted"]] == [{"LF", "LR", "RM"}, {"LM", "RF", "RR"}]
    assert verify_plan(load_plan(out)) == []


def test_imposed_sequence_infeasible_when_too_slippery(capsys):
    assert main(["plan", "parallel-wall", "--sequence", "LF LR RM / LM RF RR", "--s-mu", "6", "--json"]) == 1
    d = json.loads(capsys.readouterr().out)
    assert d["status"] == "infeasible" and "friction" in d["infeasible_because"]


@pytest.mark.parametrize("seq, message", [
    ("LF LR / LM RF RR", "never moves: ['RM']"),
    ("LF LR RM / LM RF RR LF", "moves twice: ['LF']"),
    ("LF LR XX / LM RF RR RM", "unknown leg(s) ['XX']"),
])
def test_bad_sequence_is_bad_input(seq, message, capsys):
    assert main(["plan", "parallel-wall", "--sequence", seq]) == 2
    assert message in capsys.readouterr().err


def test_plans_that_fail_exact_verification_are_never_written(tmp_path, capsys):
    """A --max-jt far below the geometry's max||J^T|| (0.83 m) makes the bound model optimistic. At
    S_tau 10 no plan is feasible with the exact torque model (the initial stance alone needs about
    4.1 N·m at a hip against 2.7 N·m; 4-2, the last sequence to go, gives way near 9.1), so every
    solution the bound model finds exceeds the real joint torque limit and nothing is written."""
    out = tmp_path / "unsafe.yaml"
    code = main(["plan", "parallel-wall", "--torque-model", "bound", "--reach-model", "sphere", "--max-jt", "0.03",
                 "--s-tau", "10", "--starts", "2", "--json", "-o", str(out)])
    d = json.loads(capsys.readouterr().out)
    assert code == 1 and d["status"] == "infeasible" and not out.exists()
    assert d["rejected_by_verify"] and all("torque" in " ".join(r["violations"]) for r in d["rejected_by_verify"])
