"""The planning worker (silvia.daemon.plan_worker): it solves AND checks, and what it sends back is
the plan the file holds, ready to execute, so the daemon redoes none of it in its own process."""

from __future__ import annotations

import pickle

from silvia.daemon.plan_worker import solve_and_check
from silvia.plan import load_plan


def test_worker_report_and_pickle_are_the_checked_plan_of_the_file(tmp_path):
    out = tmp_path / "pw.plan.yaml"
    report, blob = solve_and_check(["parallel-wall", "--sequence", "LF LR RM / LM RF RR", "--workers", "1"], out)
    assert report["ok"] and report["plan"] == str(out) and report["sequence"] == "3-3", report
    assert report["checks"]["verify"] and report["checks"]["gate"] and report["checks"]["trajectories"]
    plan, prep = pickle.loads(blob)
    again = load_plan(out)
    assert plan.sequence == again.sequence and len(plan.rounds) == len(again.rounds)
    for a, b in zip(plan.rounds, again.rounds):
        assert (a.com == b.com).all() and all((a.legs[k].q == b.legs[k].q).all() for k in a.legs)
    assert prep.plan is plan and len(prep.trajectories) == len(plan.rounds) - 1
    s = prep.trajectories[0].sample(0.5)
    assert s.goal_rad.shape == (18,)


def test_worker_reports_the_planner_reason_and_sends_no_plan(tmp_path):
    report, blob = solve_and_check(["no-such-scenario"], tmp_path / "x.plan.yaml")
    assert not report["ok"] and blob is None and "no-such-scenario" in report["reason"], report
    assert not (tmp_path / "x.plan.yaml").exists()
