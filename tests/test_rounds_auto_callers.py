"""Callers of the planner other than `silvia plan` and a scenario with `rounds: auto`: `silvia run
SCENARIO` resolves it through planner.rounds (the smallest safe M, not a plan at max_rounds), and
`silvia sweep` refuses it without --rounds (a map compares the sequences of one M)."""

from __future__ import annotations

import contextlib
import io
from silvia.cli import main
from tests.test_rounds_auto import _scenario_file


def test_run_plans_an_auto_scenario_at_its_smallest_safe_m_and_a_fixed_one_at_its_recommendation(tmp_path):
    """Before, `silvia run` planned an auto file at max_rounds (here 3) and ran the cheapest
    converged plan, which for the parallel wall is the 4-2 below the margin (the gate then refused
    it): now the plan is the one `silvia plan` would write."""
    from silvia.commands.run_cmd import prepare

    auto = _scenario_file(tmp_path, "auto", rounds="auto", max_rounds=3, starts=4)
    with contextlib.redirect_stdout(io.StringIO()):
        plan = prepare(str(auto)).plan
    assert len(plan.rounds) - 1 == 2 and plan.sequence == "3-3"
    rs = plan.parameters.settings["rounds_search"]
    assert rs["chosen"] == 2 and rs["max_rounds"] == 3
    assert min(r.margin for r in plan.rounds) >= plan.parameters.min_margin

    fixed = _scenario_file(tmp_path, "fixed", starts=4)
    with contextlib.redirect_stdout(io.StringIO()):
        plan = prepare(str(fixed)).plan
    assert plan.sequence == "3-3" and min(r.margin for r in plan.rounds) >= plan.parameters.min_margin


def test_sweep_refuses_an_auto_scenario_without_rounds(tmp_path, monkeypatch):
    import planner.sweep

    def no_solve(*a, **k):
        raise AssertionError("a cell was solved")

    monkeypatch.setattr(planner.sweep, "solve_cell", no_solve)
    auto = _scenario_file(tmp_path, "auto", rounds="auto", max_rounds=3)
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["sweep", str(auto), "--s-mu", "1.1:1.1:1", "--s-tau", "1.8:1.8:1", "-o", str(tmp_path / "map")])
    assert code == 2
    text = err.getvalue()
    assert "planner.rounds" in text and "pass --rounds M" in text and str(auto) in text
    assert not (tmp_path / "map").exists()
