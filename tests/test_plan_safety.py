"""Safe by default: margins in plan files, what verify checks about them, and the command line a new
user meets (bad input before the solve, -o, --force, --min-margin, progress)."""

import io
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from planner.sequence import ContactSequence
from silvia.cli import main
from silvia.commands.plan_cmd import _ProgressLine
from silvia.plan import load_plan
from planner.solve import Progress
from silvia.verify import verify_plan

ROOT = Path(__file__).resolve().parents[1]
BUNDLED = ROOT / "silvia" / "scenarios" / "parallel-wall.yaml"
TRIPOD = "LF LR RM / LM RF RR"
CORNERS_FIRST = "LF LR RF RR / LM RM"


@pytest.fixture(scope="module")
def tripod_file(tmp_path_factory):
    from tests.shared_solves import plan_file

    out = plan_file(tmp_path_factory.mktemp("safe"), "parallel-wall", "--sequence", TRIPOD, "--workers", "1")
    return out.rename(out.with_name("tripod.yaml"))


def _mutated(tmp_path, src, mutate):
    data = yaml.safe_load(src.read_text())
    mutate(data)
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


def _checks(violations):
    return {v.check for v in violations}


# -- the plan file ---------------------------------------------------------------------------------
def test_plan_records_every_rounds_margin_and_every_setting(tripod_file):
    data = yaml.safe_load(tripod_file.read_text())
    margins = [r["margin"] for r in data["rounds"]]
    assert len(margins) == 3 and min(margins) > data["parameters"]["min_margin"] == 0.1
    prm = data["parameters"]
    for key in ("min_support", "min_margin", "margin_length", "weights", "complementarity", "starts", "seed",
                "goal_constraint", "reach_radius", "foot_step_cost"):
        assert key in prm, key
    assert "file_as_written" in data["scenario"] and "as written" in data["scenario"]["note"]
    assert verify_plan(load_plan(tripod_file)) == []


def test_overrides_are_recorded_not_the_file_values(tmp_path):
    out = tmp_path / "p.yaml"
    assert main(["plan", "parallel-wall", "--sequence", TRIPOD, "--s-tau", "2", "--min-support", "3",
                 "--min-margin", "0.05", "-o", str(out), "--quiet"]) == 0
    data = yaml.safe_load(out.read_text())
    assert data["parameters"]["s_tau"] == 2.0 and data["parameters"]["min_margin"] == 0.05
    assert data["parameters"]["min_support"]["legs"] == 3
    assert data["scenario"]["file_as_written"]["planner"]["s_tau"] == 1.8  # the file as written


# -- verify ----------------------------------------------------------------------------------------
def test_verify_refuses_lifting_a_rounds_only_supports(tripod_file, tmp_path):
    """'lift LM and RM first' while they hold round 1: the executor would schedule exactly that."""
    def mutate(d):
        d["lifted"][0] = [leg for leg, v in d["rounds"][1]["legs"].items() if v["state"] == "stance"]
    v = verify_plan(load_plan(_mutated(tmp_path, tripod_file, mutate)))
    assert any(x.check == "sequence" and x.round == 1 and "stance foot" in x.detail for x in v), [str(x) for x in v]


def test_verify_checks_the_sequence_name(tripod_file, tmp_path):
    v = verify_plan(load_plan(_mutated(tmp_path, tripod_file, lambda d: d.__setitem__("sequence", "4-2"))))
    assert _checks(v) == {"sequence"}


def test_verify_checks_round_zero_body_pose(tripod_file, tmp_path):
    def mutate(d):
        d["scenario"]["file_as_written"]["initial"]["com"][2] = 0.25
    v = verify_plan(load_plan(_mutated(tmp_path, tripod_file, mutate)))
    assert any(x.check == "initial stance" and x.round == 0 and "com" in x.detail for x in v), [str(x) for x in v]


def test_verify_recomputes_the_margin(tripod_file, tmp_path):
    v = verify_plan(load_plan(_mutated(tmp_path, tripod_file, lambda d: d["rounds"][1].__setitem__("margin", 0.9))))
    assert _checks(v) == {"margin"} and v[0].round == 1
    v = verify_plan(load_plan(_mutated(tmp_path, tripod_file, lambda d: d["parameters"].__setitem__("min_margin", 0.5))))
    assert any(x.check == "margin" and "below the plan's limit" in x.detail for x in v)


def test_verify_cli_prints_margins(tripod_file, capsys):
    assert main(["verify", str(tripod_file), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert len(d["margins"]) == 3 and min(d["margins"]) > 0.1


# -- fragile plans ---------------------------------------------------------------------------------
def test_a_two_support_sequence_is_refused_by_default(tmp_path, capsys):
    out = tmp_path / "corners.yaml"
    assert main(["plan", "parallel-wall", "--sequence", CORNERS_FIRST, "--json", "-o", str(out)]) == 1
    d = json.loads(capsys.readouterr().out)
    assert d["status"] == "unsafe" and not out.exists()
    assert d["below_margin"][0]["margins"][1] == 0.0 and d["below_margin"][0]["sequence"] == "4-2"


def test_min_margin_zero_writes_it_flagged(tmp_path, capsys):
    out = tmp_path / "corners.yaml"
    assert main(["plan", "parallel-wall", "--sequence", CORNERS_FIRST, "--min-margin", "0", "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "WARNING: round 1 has margin 0.000, below the robot's 0.1" in text
    plan = load_plan(out)
    assert plan.rounds[1].margin == 0.0 and plan.parameters.min_margin == 0.0
    assert verify_plan(plan) == []
    assert main(["verify", str(out)]) == 0
    assert "WARNING: below the robot's toe_contact.min_margin" in capsys.readouterr().out


def test_tipping_rounds_are_the_rounds_with_two_supports_or_fewer():
    legs = ("LF", "LM", "LR", "RF", "RM", "RR")
    seq = ContactSequence("4-3", (("a",), ("b",), ("c",)), (legs, ("LM", "RM"), ("LF", "LR", "RM"), ("LF",)), ())
    assert seq.tipping_rounds() == [1, 3]
    assert ContactSequence("3-3", ((), ()), (legs, legs[:3], legs[3:]), ()).tipping_rounds() == []


# -- bad input, before the solve --------------------------------------------------------------------
def _scenario_copy(tmp_path, mutate=None):
    data = yaml.safe_load(BUNDLED.read_text())
    if mutate:
        mutate(data)
    p = tmp_path / "site.yaml"
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


def _cli(*argv):
    return subprocess.run([sys.executable, "-m", "silvia.cli", *argv], capture_output=True, text=True, cwd=ROOT,
                          timeout=300)


def test_initial_toe_inside_a_wall_is_bad_input(tmp_path):
    def narrow(d):
        d["surfaces"][1]["origin"][1] = 0.47
        for leg in ("LF", "LM", "LR"):
            d["goal"]["feet"][leg]["p"][1] = 0.47
    site = _scenario_copy(tmp_path, narrow)
    proc = _cli("plan", str(site))
    assert proc.returncode == 2
    assert "initial.feet.LM.p: toe is 20.0 mm inside surface 'left_wall'" in proc.stderr


def test_goal_out_of_reach_is_bad_input(tmp_path):
    def far(d):
        d["surfaces"][1]["origin"][1] = 1.0
        for leg in ("LF", "LM", "LR"):
            d["goal"]["feet"][leg]["p"][1] = 1.0
    proc = _cli("plan", str(_scenario_copy(tmp_path, far)))
    assert proc.returncode == 2
    assert "LM and RM goal toes are 1.615 m apart" in proc.stderr and "at most 1.460 m" in proc.stderr


def test_scenario_path_that_is_a_folder(tmp_path):
    proc = _cli("plan", str(tmp_path))
    assert proc.returncode == 2 and "is a folder" in proc.stderr


@pytest.mark.parametrize("case", ["unwritable", "input", "exists"])
def test_output_problems_are_found_before_the_solve(tmp_path, case):
    site = _scenario_copy(tmp_path)
    if case == "unwritable":
        out, msg, extra = Path("/proc/plan.yaml"), "cannot write into output folder /proc", []
    elif case == "input":
        out, msg, extra = site, "is the input scenario", ["--force"]
    else:
        out = tmp_path / "old.yaml"
        out.write_text("keep me")
        msg, extra = "exists; add --force", []
    proc = _cli("plan", str(site), "-o", str(out), *extra)
    assert proc.returncode == 2 and msg in proc.stderr, proc.stderr
    assert "solving" not in proc.stderr
    if case == "exists":
        assert out.read_text() == "keep me"
    if case == "input":
        assert yaml.safe_load(site.read_text())["schema"] == "silvia-scenario/1"


def test_force_overwrites(tmp_path):
    out = tmp_path / "old.yaml"
    out.write_text("old")
    assert main(["plan", "parallel-wall", "--sequence", TRIPOD, "-o", str(out), "--force", "--quiet"]) == 0
    assert load_plan(out).sequence == "3-3"


def test_min_margin_must_be_a_nonnegative_number():
    proc = _cli("plan", "parallel-wall", "--min-margin", "-0.1")
    assert proc.returncode == 2 and "--min-margin must be a finite number >= 0" in proc.stderr


# -- progress --------------------------------------------------------------------------------------
def test_progress_waits_a_second_then_reports_starts_converged_and_best():
    buf = io.StringIO()
    bar = _ProgressLine(buf, delay_s=3600.0)
    bar(Progress(1, 4, 1, 1.8))
    assert buf.getvalue() == ""  # a quick solve prints nothing
    bar = _ProgressLine(buf, delay_s=0.0)
    bar(Progress(2, 4, 1, 1.84098))
    bar(Progress(4, 4, 3, 1.84098))
    text = buf.getvalue()
    assert "2/4 starts done, 1 converged, best cost so far 1.84098" in text and "4/4 starts done, 3 converged" in text


def test_json_and_quiet_print_no_progress(tmp_path):
    proc = _cli("plan", "parallel-wall", "--starts", "2", "--json")
    assert proc.returncode in (0, 1) and proc.stderr == ""
    json.loads(proc.stdout)


def test_version_and_verbose_after_the_subcommand():
    proc = _cli("--version")
    assert proc.returncode == 0 and proc.stdout.startswith("silvia ")
    proc = _cli("verify", "-v", "/no/such/plan.yaml")
    assert proc.returncode == 2 and "file not found" in proc.stderr


def test_output_never_overwrites_the_bundled_scenario_given_by_name(tmp_path, monkeypatch):
    """`silvia plan parallel-wall -o <the bundled file> --force` must not replace the bundled scenario."""
    before = BUNDLED.read_text()
    assert main(["plan", "parallel-wall", "-o", str(BUNDLED), "--force", "--sequence", TRIPOD]) == 2
    assert BUNDLED.read_text() == before
