"""`silvia plan --rounds auto` (planner.rounds): the smallest M with a safe, verified plan."""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from planner.rounds import inserted_points, rounds_lower_bound, search_rounds
from silvia.cli import main
from silvia.errors import ConfigError
from silvia.plan import load_plan
from silvia.scenario import DEFAULT_MAX_ROUNDS, load_scenario
from silvia.verify import verify_plan

BUNDLED = Path(__file__).resolve().parents[1] / "silvia" / "scenarios" / "parallel-wall.yaml"


def _scenario_file(tmp_path: Path, name: str, **planner: object) -> Path:
    d = yaml.safe_load(BUNDLED.read_text())
    d["name"] = name
    d["planner"].update(planner)
    p = tmp_path / f"{name}.yaml"
    p.write_text(yaml.safe_dump(d, sort_keys=False))
    return p


def _run(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


# -- no solve -------------------------------------------------------------------------------------
def test_lower_bound_counts_moves_and_supports():
    sc = load_scenario("parallel-wall")
    bound, why = rounds_lower_bound(sc)
    assert bound == 2  # six legs move once, three must stay loaded: three move per round at most
    assert "3 loaded legs" in why and "6 in all" in why
    step = sc.planner.step_limits
    tight = sc.with_settings(step_limits=type(step)(step.body, step.rotation, 0.2))
    assert rounds_lower_bound(tight)[0] == 4  # every toe is 0.22 to 0.25 m from its goal: two moves each
    # no margin limit: one support is enough, five may move per round
    assert rounds_lower_bound(tight.with_settings(min_margin=0.0))[0] == 3


def test_lower_bound_with_switchability_alternates_two_sets_of_three(tmp_path):
    """One leg needs three moves, the others none. Without switchability three rounds could do;
    with it the loaded legs alternate between two sets of three, and the set that stands in round 1
    moves only in rounds 2, 4, ...: LM's three moves need rounds 1, 3 and 5."""
    d = yaml.safe_load(BUNDLED.read_text())
    d["name"] = "one-leg-walks"
    for leg, fs in d["initial"]["feet"].items():
        d["goal"]["feet"][leg] = dict(fs)
    d["goal"]["feet"]["LM"] = {"p": [0.0, 0.24, 0.0], "surface": "ground"}  # 0.25 m inwards
    d["planner"]["step_limits"]["foot"] = 0.1
    path = tmp_path / "one-leg.yaml"
    path.write_text(yaml.safe_dump(d, sort_keys=False))
    sc = load_scenario(path)
    assert rounds_lower_bound(sc.with_settings(switchability=False))[0] == 3
    bound, why = rounds_lower_bound(sc)
    assert bound == 5 and "alternate between two sets of 3" in why


def test_scenario_file_rounds_auto_and_its_limit(tmp_path):
    sc = load_scenario(_scenario_file(tmp_path, "auto", rounds="auto", max_rounds=3))
    assert sc.planner.rounds_auto and sc.planner.max_rounds == 3
    assert not load_scenario("parallel-wall").planner.rounds_auto
    assert load_scenario("parallel-wall").planner.max_rounds == DEFAULT_MAX_ROUNDS
    with pytest.raises(ConfigError, match="max_rounds"):
        load_scenario(_scenario_file(tmp_path, "bad-limit", rounds="auto", max_rounds=0))
    with pytest.raises(ConfigError, match=r"rounds.*'auto'"):
        load_scenario(_scenario_file(tmp_path, "bad-rounds", rounds="three"))


@pytest.mark.parametrize("argv, needle", [
    (["--max-rounds", "3"], "--max-rounds is the limit of --rounds auto"),
    (["--rounds", "2", "--max-rounds", "3"], "--max-rounds is the limit of --rounds auto"),
    (["--rounds", "auto", "--sequence", "LF LR RM / LM RF RR"], "--sequence fixes the number of rounds"),
    (["--rounds", "auto", "--max-rounds", "0"], "--max-rounds must be between 1 and 20"),
    (["--rounds", "some"], "--rounds must be a whole number"),
])
def test_bad_rounds_flags_are_exit_2(argv, needle, capsys):
    try:
        code = main(["plan", "parallel-wall", *argv])
    except SystemExit as e:  # argparse's own errors
        code = e.code
    assert code == 2
    assert needle in capsys.readouterr().err


def test_limit_below_the_bound_is_a_negative_answer_without_a_solve(tmp_path):
    out = tmp_path / "plan.yaml"
    code, stdout, err = _run(["plan", "parallel-wall", "--rounds", "auto", "--max-rounds", "1", "-o", str(out)])
    assert code == 1
    assert "M = 1: impossible: by construction" in stdout and "no M up to 1" in stdout
    assert "rounds auto: M = 1: impossible" in err  # progress per M on stderr
    assert not out.exists()
    code, stdout, err = _run(["plan", "parallel-wall", "--rounds", "auto", "--max-rounds", "1", "--json"])
    d = json.loads(stdout)
    assert code == 1 and err == "" and d["status"] == "infeasible"
    assert [t["outcome"] for t in d["rounds_search"]["tried"]] == ["impossible"]


def test_scenario_file_auto_drives_the_command(tmp_path):
    path = _scenario_file(tmp_path, "auto1", rounds="auto", max_rounds=1)
    code, stdout, _ = _run(["plan", str(path), "-q"])
    assert code == 1 and "M from 1 to 1" in stdout
    code, stdout, _ = _run(["plan", str(path), "-q", "--max-rounds", "2", "--rounds", "1"])
    assert code == 2  # --max-rounds with a fixed --rounds, even when the file says auto


def test_sequence_on_an_auto_scenario_fixes_the_rounds(tmp_path):
    path = _scenario_file(tmp_path, "auto-seq", rounds="auto")
    out = tmp_path / "plan.yaml"
    code, _, _ = _run(["plan", str(path), "-q", "--sequence", "LF LR RM / LM RF RR", "-o", str(out)])
    assert code == 0
    plan = load_plan(out)
    assert plan.parameters.rounds == 2 and plan.parameters.settings["rounds_auto"] is False
    assert "rounds_search" not in plan.parameters.settings


# -- solves ----------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def nominal_auto(tmp_path_factory):
    """`silvia plan parallel-wall --rounds auto --starts 4 --json -o ...`, run once."""
    out = tmp_path_factory.mktemp("auto") / "plan.yaml"
    code, stdout, err = _run(["plan", "parallel-wall", "--rounds", "auto", "--starts", "4", "--workers", "1",
                              "--json", "-o", str(out)])
    return code, json.loads(stdout), err, out


def test_nominal_auto_is_two_rounds_with_one_rejected(nominal_auto):
    code, d, err, out = nominal_auto
    assert code == 0 and err == ""  # --json: no progress on stderr
    rs = d["rounds_search"]
    assert rs["chosen"] == 2 and rs["first"] == 1 and rs["max_rounds"] == DEFAULT_MAX_ROUNDS
    tried = rs["tried"]
    assert [(t["rounds"], t["outcome"]) for t in tried] == [(1, "impossible"), (2, "safe")]
    assert "3 loaded legs" in tried[0]["reason"] and tried[0]["starts"] == 0  # no solve was spent on it
    assert tried[1]["starts"] == 4 and tried[1]["time_s"] > 0 and tried[1]["iterations"] > 0
    assert d["sequence"] == tried[1]["sequence"] == "3-3" and min(d["margins"]) >= d["margin_limit"]


def test_nominal_auto_plan_file_records_the_search_and_verifies(nominal_auto):
    _, d, _, out = nominal_auto
    plan = load_plan(out)
    assert plan.parameters.rounds == 2 == len(plan.rounds) - 1
    s = plan.parameters.settings
    assert s["rounds_auto"] is True and s["max_rounds"] == DEFAULT_MAX_ROUNDS
    assert s["rounds_search"]["chosen"] == 2
    assert [t["outcome"] for t in s["rounds_search"]["tried"]] == ["impossible", "safe"]
    assert verify_plan(plan) == []


def test_rounds_below_margin_up_to_the_limit_is_exit_1(tmp_path):
    """A margin limit no two-round plan keeps (the tripod's weakest round is about 0.28)."""
    out = tmp_path / "plan.yaml"
    code, stdout, _ = _run(["plan", "parallel-wall", "--rounds", "auto", "--max-rounds", "2", "--starts", "2",
                            "--workers", "1", "--min-margin", "0.6", "--json", "-o", str(out)])
    d = json.loads(stdout)
    assert code == 1 and not out.exists()
    tried = d["rounds_search"]["tried"]
    assert [(t["rounds"], t["outcome"]) for t in tried] == [(1, "impossible"), (2, "unsafe")]
    assert "below margin 0.6" in tried[1]["reason"]
    assert d["rounds_search"]["chosen"] is None and d["sequence"] is None


def test_inserted_rounds_keep_switchability_and_the_toes():
    """Each point of M = 3 made from the M = 2 tripod keeps the old rounds and adds a round whose
    loaded legs are disjoint from its neighbours' (switchability), at the toes of a real round."""
    from planner.fixed import solve_fixed_sequence
    from planner.problem import build_problem

    sc2 = load_scenario("parallel-wall").with_settings(rounds=2)
    small = build_problem(sc2)
    res = solve_fixed_sequence(small, sc2.planner, [["LF", "LR", "RM"], ["LM", "RF", "RR"]])
    assert res.success
    sc3 = sc2.with_settings(rounds=3)
    big = build_problem(sc3)
    pts = inserted_points(small, res.x, big, switchability=True, force_threshold=1e-3, min_loaded=3)
    labels = [label for label, _ in pts]
    assert labels == ["rest after round 0", "rest after round 2"]  # splits would leave < 3 supports
    vs = small.unpack(res.x)
    for (label, x), k in zip(pts, (1, 3)):
        v = big.unpack(x)
        loaded = v["F"][..., 2].max(axis=-1) > 1e-3  # (4, 6)
        for j in range(2, 4):
            assert not np.any(loaded[j] & loaded[j - 1]), (label, j)
        assert loaded[k].sum() == 3
        old = [j for j in range(4) if j != k]
        np.testing.assert_allclose(v["F"][old], vs["F"])  # the solved rounds are kept as they were
    # without switchability a rest round may keep every standing leg loaded (a duplicated round)
    free = inserted_points(small, res.x, big, switchability=False, force_threshold=1e-3, min_loaded=3)
    assert len(free) > len(pts)


@pytest.mark.slow
def test_m1_is_rejected_by_the_solver_too_when_not_pruned():
    """The counting bound is only a shortcut: solving M = 1 finds no plan either."""
    sc = load_scenario("parallel-wall").with_settings(starts=2)
    s = search_rounds(sc, max_rounds=1, prune=False, workers=1, fallback_tries=0)
    assert s.chosen is None
    assert [(t.rounds, t.outcome) for t in s.tried] == [(1, "infeasible")]
    assert s.tried[0].starts == 2 and "no start of 2 converged" in s.tried[0].reason


def _lm_far(tmp_path: Path) -> Path:
    """LM starts 0.25 m from its goal, the others 0.21 to 0.22 m, with a 0.22 m foot step."""
    d = yaml.safe_load(BUNDLED.read_text())
    feet = d["initial"]["feet"]
    for leg, p in (("LF", [0.25, 0.50, 0.0]), ("LR", [-0.25, 0.50, 0.0]), ("RF", [0.25, -0.50, 0.0]),
                   ("RR", [-0.25, -0.50, 0.0]), ("RM", [0.0, -0.50, 0.0]), ("LM", [0.0, 0.44, 0.0])):
        feet[leg]["p"] = p
    d["name"] = "lm-far"
    d["planner"].update(rounds="auto", max_rounds=3)
    d["planner"]["step_limits"]["foot"] = 0.22
    path = tmp_path / "lm-far.yaml"
    path.write_text(yaml.safe_dump(d, sort_keys=False))
    return path


def test_stepping_starts_keep_switchability_when_a_leg_must_land_on_the_way(tmp_path):
    """With switchability the three-round starts of "LM far" used to guess sequences that move each
    leg once: LM's 0.25 m move breaks its 0.22 m step, so every presolve was infeasible by
    construction and 15 of 16 starts fell to a 1-4-2 standing on two legs. The stepping-stone starts
    now apply there: LM moves twice, and each leg is loaded in alternate rounds, so every guessed
    sequence keeps switchability, three supports per round, and LM standing between its moves."""
    from planner.problem import build_problem
    from planner.stepping_starts import stone_loads, stone_moves

    sc = load_scenario(_lm_far(tmp_path)).with_settings(rounds=3)
    pr = build_problem(sc)
    lm = pr.legs.index("LM")
    for start in range(sc.planner.starts):
        moves = stone_moves(pr, sc.planner, start)
        assert moves is not None and moves["LM"] == (1, 3), start
        loaded = stone_loads(pr, moves, alternate=True)
        assert not (loaded[1:-1] & loaded[2:]).any()  # no leg loaded in rounds j-1 and j (j >= 2)
        assert (loaded[1:].sum(axis=1) >= 3).all() and loaded[2, lm]
        for i, leg in enumerate(pr.legs):
            assert not any(loaded[j, i] for j in moves[leg])  # never loaded in its move round


@pytest.mark.slow
def test_a_leg_that_needs_two_steps_takes_three_rounds(tmp_path):
    """"LM far" (above): seven moves, three per round at most, so M <= 2 is impossible by counting;
    M = 3 gives a safe plan in which LM moves twice (it stops halfway), and several safe
    alternatives: the safe plans no longer hang on one start."""
    s = search_rounds(load_scenario(_lm_far(tmp_path)), workers=2)
    assert [(t.rounds, t.outcome) for t in s.tried] == [(1, "impossible"), (2, "impossible"), (3, "safe")]
    assert "LM 2" in s.tried[0].reason and "7 in all" in s.tried[0].reason
    assert s.chosen == 3
    plan = s.plan()
    assert len(plan.rounds) == 4 and verify_plan(plan) == []
    assert min(r.margin for r in plan.rounds) >= 0.1
    assert sum(leg == "LM" for legs in plan.lifted for leg in legs) == 2  # LM stops halfway
    assert len(s.selection.ranked) >= 2  # before session 5: one safe plan, from one start of 16
    assert plan.parameters.settings["rounds_search"]["chosen"] == 3


def test_the_steps_scenario_needs_three_rounds_by_its_foot_step_limit_not_by_its_reach_radii():
    """parallel-wall-steps: M = 1 and 2 are impossible by counting because LF and LR step at most
    0.2 m towards goals 0.25 m away (move, stand, move). Its left legs' reach radii (the paper's
    lowered Delta_FK) add no such count, and without the foot step limit they do not stop a
    one-step move either: the 3-3 tripod at M = 2 solves with the radii, verifies and keeps the
    margin (docs/planner.md, "The left legs' reach sphere")."""
    import dataclasses

    from planner.export import plan_from_candidate
    from planner.fixed import plan_sequence

    sc = load_scenario("parallel-wall-steps")
    bound, why = rounds_lower_bound(sc)
    assert bound == 3 and "LF 2" in why and "LR 2" in why and "a leg lands between two moves" in why
    free = sc.with_settings(step_limits=dataclasses.replace(sc.planner.step_limits, foot_per_leg=()))
    assert dict(free.planner.reach_radius_per_leg) == {"LF": 0.445, "LM": 0.415, "LR": 0.445}
    assert rounds_lower_bound(free)[0] == 2
    res = plan_sequence(free, [["LF", "LR", "RM"], ["LM", "RF", "RR"]])
    assert res.candidates, res.diagnosis
    plan = plan_from_candidate(free, res, res.candidates[0])
    assert plan.parameters.settings["reach_radius_per_leg"] == {"LF": 0.445, "LM": 0.415, "LR": 0.445}
    assert verify_plan(plan) == [] and min(r.margin for r in plan.rounds) >= 0.1
    for leg in ("LF", "LR"):  # from the ground to the wall goal in one step (round 1)
        assert np.linalg.norm(plan.rounds[1].legs[leg].p - plan.goal[leg]) < 1e-6
