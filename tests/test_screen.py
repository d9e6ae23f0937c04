"""The quasi-static screen of guessed sequences (planner.screen) and the guesses it shapes.

The screen must be a necessary condition of the presolve (a rejected guess cannot be feasible
with its contacts imposed), must reject what no legs can hold, and the starts built on it must
still be stratified, distinct sequences. With switchability the guesses load legs in alternate
rounds, so that their presolved points are complementary for M >= 3 too.
"""

import itertools

import numpy as np
import pytest

from planner.fixed import move_rounds, solve_move_rounds
from planner.guess import compositions, start_load_pattern, start_move_rounds
from planner.homotopy import _sequence_informed_guess
from planner.problem import build_problem
from planner.screen import load_pattern, screen_sequence
from silvia.scenario import load_scenario

LEGS = ["LF", "LM", "LR", "RF", "RM", "RR"]


@pytest.fixture(scope="module")
def scenario():
    return load_scenario("parallel-wall")


@pytest.fixture(scope="module")
def problem(scenario):
    return build_problem(scenario)


def _screen(problem, settings, lifted):
    mr = move_rounds(problem, lifted)
    return screen_sequence(problem, settings, mr, load_pattern(mr, problem.M, alternate=True))


def test_one_leg_cannot_hold_the_robot_and_a_tripod_can(problem, scenario):
    s = scenario.planner
    # 1-5: round 2 hangs on LF alone, braced on the left wall: its friction cone cannot hold the weight
    assert not _screen(problem, s, [["LF"], ["LM", "LR", "RF", "RM", "RR"]]).ok
    # 5-1: round 1 stands on RR alone; the body above it is out of reach of the feet on the walls
    assert not _screen(problem, s, [["LF", "LM", "LR", "RF", "RM"], ["RR"]]).ok
    # two legs on the same wall push the body off it: no horizontal balance
    assert not _screen(problem, s, [["LF", "LM"], ["LR", "RF", "RM", "RR"]]).ok
    res = _screen(problem, s, [["LF", "LR", "RM"], ["LM", "RF", "RR"]])
    assert res.ok
    # its forces balance the weight in every round about its COM
    for j in (1, 2):
        f = np.einsum("sab,isb->ia", np.stack([x.rotation for x in problem.surfaces]), res.force[j])
        np.testing.assert_allclose(f.sum(axis=0), [0.0, 0.0, 1.0], atol=1e-7)


def test_friction_decides_the_wall_round(problem, scenario):
    """The same braced tripod fails once the walls are too slippery (S_mu) to hold it."""
    lifted = [["LF", "LR", "RM"], ["LM", "RF", "RR"]]
    assert _screen(problem, scenario.planner, lifted).ok
    assert not _screen(problem, scenario.with_settings(s_mu=50.0).planner, lifted).ok


@pytest.mark.slow
def test_a_rejected_guess_is_infeasible_with_its_contacts_imposed(problem, scenario):
    """The screen only keeps rows the NLP with the same contacts implies: what it rejects the
    presolve cannot solve, what it accepts here the presolve solves."""
    s = scenario.planner
    for lifted in ([["LF"], ["LM", "LR", "RF", "RM", "RR"]], [["LF", "LM"], ["LR", "RF", "RM", "RR"]]):
        assert not _screen(problem, s, lifted).ok
        assert not solve_move_rounds(problem, s, move_rounds(problem, lifted), 1, jitter=False).success
    ok = [["LF", "LR", "RF", "RR"], ["LM", "RM"]]
    assert _screen(problem, s, ok).ok
    assert solve_move_rounds(problem, s, move_rounds(problem, ok), 1, jitter=False).success


def test_alternate_load_pattern_respects_switchability():
    for M in (2, 3, 4, 8):
        for mr in itertools.product(range(1, M + 1), repeat=3):
            mr = np.array(mr)
            loaded = load_pattern(mr, M, alternate=True)
            assert loaded[0].all()
            assert not loaded[mr, np.arange(3)].any()  # never loaded in the round it moves
            assert not (loaded[1:-1] & loaded[2:]).any()  # no leg loaded in rounds j-1 and j, j >= 2
            if M == 2:
                np.testing.assert_array_equal(loaded, load_pattern(mr, M, alternate=False))


def test_nominal_starts_guess_distinct_screened_sequences_of_every_viable_type(problem, scenario):
    s = scenario.planner
    guesses = [tuple(start_move_rounds(problem, s, k)) for k in range(1, s.starts)]
    assert len(set(guesses)) == len(guesses)
    types = [tuple(int(np.sum(np.array(g) == j)) for j in (1, 2)) for g in guesses]
    # 1-5 and 5-1 hold the robot on one leg in some round: no start wastes itself on them
    assert {(1, 5), (5, 1)}.isdisjoint(types)
    # the other types share the 15 starts evenly
    assert sorted(set(types)) == [(2, 4), (3, 3), (4, 2)] and all(types.count(t) == 5 for t in set(types))
    for k, g in enumerate(guesses, start=1):
        mr = np.array(g)
        assert screen_sequence(problem, s, mr, start_load_pattern(problem, s, k)).ok
    # stratification is over every composition that has a screened guess
    assert set(types) <= set(compositions(6, 2))


@pytest.mark.slow
def test_with_switchability_the_presolve_of_an_m4_guess_is_complementary(scenario):
    sc = scenario.with_settings(rounds=4)
    pr = build_problem(sc)
    s = sc.planner
    x, _, informed = _sequence_informed_guess(pr, s, 1, frozenset())
    assert informed
    P = pr.parameters(s, 1.0, 1.0)
    assert pr.max_complementarity(x, P) <= s.complementarity.tolerance
    fn = pr.unpack(x)["F"][..., 2].sum(axis=2)  # (M+1, N)
    loaded = fn > s.force_threshold
    assert not (loaded[1:-1] & loaded[2:]).any()  # switchability holds at the presolved point


def test_bar_toes_only_widen_what_passes(problem, scenario):
    """A bar toe carries a contact torque, so the screen must not reject for moments what a bar
    could hold: every guess that passes with point toes passes with bar toes."""
    bars = load_scenario("parallel-wall-bar-toes")
    assert bars.robot.toe_contact.bar_legs()
    bar_problem = build_problem(bars)
    for counts in compositions(6, 2):
        for mr in set(itertools.permutations(np.repeat([1, 2], counts))):
            mr = np.array(mr)
            loaded = load_pattern(mr, 2, alternate=True)
            if screen_sequence(problem, scenario.planner, mr, loaded).ok:
                assert screen_sequence(bar_problem, bars.planner, mr, loaded).ok, mr
