"""Starts with more rounds (issue 7, growth in M): what planner.homotopy does after a presolve at
M = 3..4 (a stage from the presolved point itself) and M > 4 (none), and from a raw guess."""

from __future__ import annotations

import numpy as np
import pytest

import planner.homotopy as homotopy
from planner.export import plan_from_candidate
from planner.homotopy import post_presolve_kind, solve_start
from planner.problem import build_problem
from planner.results import PlanResult, StartResult, to_candidate
from silvia.scenario import load_scenario
from silvia.verify import verify_plan


def _problem(rounds: int):
    sc = load_scenario("parallel-wall").with_settings(rounds=rounds)
    return sc, build_problem(sc)  # solvers are built as the starts need them


@pytest.fixture(scope="module")
def m4():
    return _problem(4)


@pytest.fixture(scope="module")
def m8():
    return _problem(8)


def _verified(sc, pr, res, *, fragile_ok: bool = False) -> float:
    """The start's plan verifies (silvia verify; ``fragile_ok``: except for support margins below
    the limit, which the selection then refuses); returns its cost."""
    cand = to_candidate(pr, sc.planner, res)
    result = PlanResult("solved", [cand], [res], sc.planner, pr.structure, 0.0, 0.0)
    bad = verify_plan(plan_from_candidate(sc, result, cand))
    assert [v for v in bad if not (fragile_ok and v.check == "margin")] == []
    return cand.cost


def _switchable(pr, x, threshold: float) -> bool:
    """No leg carries load in two consecutive rounds j-1, j >= 1 (switchability)."""
    loaded = pr.unpack(x)["F"][..., 2].sum(axis=-1) > threshold  # (M+1, N)
    return not bool(np.any(loaded[1:-1] & loaded[2:]))


def test_post_presolve_stage_by_rounds(monkeypatch):
    assert post_presolve_kind(2) == "presolved"  # the nominal plan's path is unchanged
    assert post_presolve_kind(3) == post_presolve_kind(4) == "settle"
    assert post_presolve_kind(5) is None and post_presolve_kind(8) is None
    monkeypatch.setattr(homotopy, "POST_PRESOLVE_BY_ROUNDS", False)  # the old path, for comparison
    assert post_presolve_kind(8) == "presolved"


def test_raw_guess_schedule_keeps_m2_and_skips_the_first_penalty_beyond():
    st = load_scenario("parallel-wall").planner
    full = st.complementarity.stages()
    assert homotopy._from_guess(st, 2) == full
    later = homotopy._from_guess(st, 4)
    assert later == [s for s in full if s[1] >= homotopy.RAW_GUESS_PENALTY * st.complementarity.start]
    assert later and later[-1] == full[-1]


def test_m4_presolved_starts_settle_at_or_below_the_presolved_cost_and_verify(m4, monkeypatch):
    """Starts 1..4: each gives a verified, switchable plan; the settle stage settles in some of them
    (4 of the first 6 since the offset-free force cost, every one before it), and where it does, its
    plan costs no more than the presolved point it started from (its objective; its exact cost to the
    smoothing's error); the old path (the capped
    "presolved" stage) still runs."""
    sc, pr = m4
    new = {k: solve_start(pr, sc.planner, k) for k in range(1, 5)}
    settled = [k for k, res in new.items() if res.status == "Solve_Succeeded"]
    assert settled, {k: r.status for k, r in new.items()}
    for k, res in new.items():
        assert res.success and res.status in ("presolved mode kept", "Solve_Succeeded")
        assert _switchable(pr, res.x, sc.planner.force_threshold)
        cost = _verified(sc, pr, res)
        if k in settled:
            x0, iters, informed = homotopy._sequence_informed_guess(pr, sc.planner, k, frozenset())
            assert informed
            presolved = _verified(sc, pr, StartResult(k, True, "presolved mode kept", iters, 0.0, x0))
            # downhill in what the stage minimises (the smoothed norms); the reported cost uses the
            # exact norms, which the smoothing misses by up to about 1e-5 here
            P = pr.parameters(sc.planner, 1.0, 0.0)
            assert pr.evaluate(res.x, P)["objective"] <= pr.evaluate(x0, P)["objective"] + 1e-9, k
            assert cost <= presolved + 2e-5, k
    monkeypatch.setattr(homotopy, "POST_PRESOLVE_BY_ROUNDS", False)
    old = solve_start(pr, sc.planner, settled[0])
    assert old.success and old.status in ("presolved mode kept", "Solve_Succeeded")
    _verified(sc, pr, old)


def test_m4_start0_from_its_interpolation_converges_to_a_valid_plan(m4):
    sc, pr = m4
    res = solve_start(pr, sc.planner, 0)
    assert res.success
    _verified(sc, pr, res, fragile_ok=True)  # its 2-2-4-2 has two-support rounds (margin 0)
    assert _switchable(pr, res.x, sc.planner.force_threshold)


def test_m8_presolved_start_keeps_its_switchable_mode_without_a_penalty_stage(m8):
    sc, pr = m8
    calls = []
    solve = pr.solve_nlp

    def counted(*a, **k):
        calls.append(k.get("kind"))
        return solve(*a, **k)

    pr.solve_nlp = counted
    try:
        res = solve_start(pr, sc.planner, 1)
    finally:
        del pr.solve_nlp
    assert res.success
    assert "homotopy" not in calls and "presolved" not in calls and "settle" not in calls
    assert calls[0] == "quick"  # its presolve: the guessed sequence with alternating loads
    _verified(sc, pr, res)
    assert _switchable(pr, res.x, sc.planner.force_threshold)
