"""The per-plan speed paths of issue 7 (session 3) give the answers of the old paths: a polish
skipped only when it would re-solve the presolve's own NLP, guesses ranked while start 0 runs,
candidates built in the start processes, screen results memoised. Each old path is behind a flag
(planner.homotopy.REUSE_PRESOLVE, planner.homotopy.OVERLAP_GUESSES, run_starts(candidates=False))."""

import numpy as np
import pytest

import planner.homotopy as homotopy
from planner.guess import start_load_pattern, start_move_rounds
from planner.problem import build_problem
from planner.results import to_candidate
from planner.screen import guess_steps, screen_sequence
from planner.solve import plan_transition
from silvia.scenario import load_scenario


@pytest.fixture(scope="module")
def scenario():
    return load_scenario("parallel-wall")


@pytest.fixture(scope="module")
def problem(scenario):
    pr = build_problem(scenario)
    pr.prepare()
    return pr


def _forget_guesses(problem):
    for key in [k for k in problem.memo if k != "screen_constants"]:
        del problem.memo[key]


def test_skipped_polish_gives_the_old_paths_answer_with_fewer_iterations(problem, scenario, monkeypatch):
    s = scenario.planner
    new = homotopy.solve_start(problem, s, 1)
    monkeypatch.setattr(homotopy, "REUSE_PRESOLVE", False)
    old = homotopy.solve_start(problem, s, 1)
    assert new.success and old.success
    assert new.status == "presolved mode confirmed" and old.status == "Solve_Succeeded"
    a, b = to_candidate(problem, s, new), to_candidate(problem, s, old)
    assert a.sequence.lifted == b.sequence.lifted
    assert a.cost == pytest.approx(b.cost, abs=1e-6)
    np.testing.assert_allclose(a.p, b.p, atol=1e-5)
    assert new.iterations < old.iterations  # the polish's iterations are not spent


def test_polish_is_the_presolve_only_in_the_presolved_mode(problem, scenario):
    s = scenario.planner
    x1, _, informed1 = homotopy._sequence_informed_guess(problem, s, 1, frozenset())
    x2, _, informed2 = homotopy._sequence_informed_guess(problem, s, 2, frozenset())
    assert informed1 and informed2
    assert (start_move_rounds(problem, s, 1) != start_move_rounds(problem, s, 2)).any()
    assert homotopy._polish_is_presolve(problem, s, 1, x1, frozenset())
    assert not homotopy._polish_is_presolve(problem, s, 1, x2, frozenset())  # another sequence's point
    assert not homotopy._polish_is_presolve(problem, s, 0, x1, frozenset())  # start 0 has no presolve
    # the stage unloaded a foot the presolve loads: the polish would solve another NLP
    fn = problem.unpack(x1)["F"][..., 2]
    j, i, k = np.argwhere(fn[1:] > scenario.planner.force_threshold)[0]
    unloaded = x1.copy()
    unloaded[problem.var.index["F"][j + 1, i, k]] = 0.0
    assert not homotopy._polish_is_presolve(problem, s, 1, unloaded, frozenset())


def test_overlapped_guesses_and_worker_candidates_change_no_result(problem, scenario, monkeypatch):
    s = scenario.planner
    starts = [0, 1, 2]
    seen = []
    _forget_guesses(problem)
    new = homotopy.run_starts(problem, s, starts, workers=2, on_result=lambda r: seen.append(r.start),
                              candidates=True)
    assert [r.start for r in new] == starts and seen == starts  # in start order, each reported once
    monkeypatch.setattr(homotopy, "OVERLAP_GUESSES", False)
    _forget_guesses(problem)
    old = homotopy.run_starts(problem, s, starts, workers=2)
    serial = homotopy.run_starts(problem, s, starts, workers=1, candidates=True)
    for a, b, c in zip(new, old, serial):
        assert a.success and b.success and c.success
        np.testing.assert_array_equal(a.x, b.x)  # deterministic: the same point, bit for bit
        np.testing.assert_array_equal(a.x, c.x)
        assert a.iterations == b.iterations == c.iterations
        assert b.candidate is None  # candidates=False: the old path builds them in the caller
        ref = to_candidate(problem, s, b)
        assert a.candidate.sequence.lifted == ref.sequence.lifted == c.candidate.sequence.lifted
        assert a.candidate.cost == ref.cost
        np.testing.assert_array_equal(a.candidate.f, ref.f)


def _boom(problem, settings, start, **kw):
    if start == 2:
        raise RuntimeError("start 2 broke")
    return _real_solve_start(problem, settings, start, **kw)


_real_solve_start = homotopy.solve_start


def test_an_error_in_a_start_process_reaches_the_caller(problem, scenario, monkeypatch):
    monkeypatch.setattr(homotopy, "solve_start", _boom)  # the forked workers inherit it
    _forget_guesses(problem)
    with pytest.raises(RuntimeError, match="start 2 broke"):
        homotopy.run_starts(problem, scenario.planner, [0, 1, 2], workers=2, candidates=True)


def test_progress_fires_once_per_start_in_order_with_the_pool(problem, scenario):
    sc = scenario.with_settings(starts=3)
    got = []
    res = plan_transition(sc, problem=problem, workers=2, diagnose=False, progress=got.append)
    assert [p.done for p in got] == [1, 2, 3]
    assert got[-1].converged == sum(r.success for r in res.starts) == 3
    assert got[-1].best_cost == pytest.approx(min(c.cost for c in res.candidates))


def test_screen_results_are_memoised_per_settings(problem, scenario):
    s = scenario.planner
    mr = start_move_rounds(problem, s, 1)
    loaded = start_load_pattern(problem, s, 1)
    a = screen_sequence(problem, s, mr, loaded, steps=guess_steps(problem))
    assert a.ok
    assert screen_sequence(problem, s, mr, loaded, steps=guess_steps(problem)) is a
    # another friction safety factor is another screen: S_mu = 20 leaves no wall able to hold
    strict = scenario.with_settings(s_mu=20.0).planner
    b = screen_sequence(problem, strict, mr, loaded, steps=guess_steps(problem))
    assert b is not a and not b.ok


def test_selection_in_worker_processes_gives_the_same_selection(problem, scenario):
    import copy

    from planner.select import select_candidates

    sc = scenario.with_settings(starts=4)
    res = plan_transition(sc, problem=problem, workers=2, diagnose=False)
    assert len(res.candidates) >= 2  # several candidates to spread over the processes
    a = select_candidates(sc, copy.deepcopy(res), workers=1)
    b = select_candidates(sc, copy.deepcopy(res), workers=2)
    assert a.status == b.status
    assert [(r.candidate.sequence.lifted, r.margins, r.weakest) for r in a.ranked] == \
        [(r.candidate.sequence.lifted, r.margins, r.weakest) for r in b.ranked]
    assert [(r.candidate.sequence.lifted, r.margins) for r in a.below] == \
        [(r.candidate.sequence.lifted, r.margins) for r in b.below]
    assert a.rejected == b.rejected
    assert a.best.plan.rounds[-1].com == pytest.approx(b.best.plan.rounds[-1].com)
