"""Warm-started starts (``plan_transition(warm_start=...)``, what the daemon does; ``silvia sweep``'s tries of a
neighbour's plan take the same path, ``planner.homotopy.solve_from``):
the default path (IPOPT's default initial point) and the measured alternative from the previous
point itself (``planner.homotopy.WARM_SETTLE`` / ``WARM_POLISH_SETTLED``) both re-plan a
neighbouring S_tau from the nominal result, without falling back to a cold start, to plans that
pass exact verification."""

import dataclasses

import pytest

import planner.homotopy as homotopy
from planner.export import plan_from_candidate
from planner.problem import ProblemStructure, build_problem
from planner.solve import plan_transition
from silvia.scenario import load_scenario
from silvia.verify import verify_plan

STARTS = 3


@pytest.fixture(scope="module")
def scenario():  # type: ignore[no-untyped-def]
    return load_scenario("parallel-wall").with_settings(starts=STARTS)


@pytest.fixture(scope="module")
def problem(scenario):  # type: ignore[no-untyped-def]
    pr = build_problem(scenario, ProblemStructure.from_settings(scenario.planner))
    pr.prepare()
    return pr


@pytest.fixture(scope="module")
def nominal(scenario, problem):  # type: ignore[no-untyped-def]
    res = plan_transition(scenario, workers=1, problem=problem, diagnose=False)
    assert res.status == "solved"
    return res


@pytest.mark.parametrize("settle", [False, True], ids=["default-point", "from-the-point"])
def test_a_warm_started_plan_at_the_next_s_tau_verifies(scenario, problem, nominal, settle,  # type: ignore[no-untyped-def]
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(homotopy, "WARM_SETTLE", settle)
    monkeypatch.setattr(homotopy, "WARM_POLISH_SETTLED", settle)
    kinds: list[str] = []
    solve = problem.solve_nlp

    def spy(*args, kind: str = "homotopy", **kw):  # type: ignore[no-untyped-def]
        kinds.append(kind)
        return solve(*args, kind=kind, **kw)

    monkeypatch.setattr(problem, "solve_nlp", spy)
    s = scenario.with_settings(s_tau=2.0)
    warm = plan_transition(s, workers=1, problem=problem, diagnose=False, warm_start=nominal)
    assert warm.status == "solved"
    had = [r.start for r in nominal.starts if r.success]
    assert had and all(r.success for r in warm.starts if r.start in had)
    assert "quick" not in kinds  # no start fell back to its cold presolve: each converged from its previous point
    assert ("warm_settle" in kinds and "polish_settled" in kinds) == settle
    assert ("warm_settle" not in kinds) == (not settle)
    plan = plan_from_candidate(s, warm, warm.best)
    assert verify_plan(dataclasses.replace(plan, parameters=dataclasses.replace(plan.parameters, min_margin=0.0))) == []
