"""Site variants of the parallel wall (scripts/site_variants.py): each still plans, verifies and keeps
the robot's support margin in every round. Few starts on purpose: when the search misses the safe
sequences, the selection's imposed-sequence fallback must still find one (in today's runs the 4-start
search finds the 3-3 in every variant; the last test hands the selection only an unsafe plan, so that
the fallback runs)."""

import importlib.util
from pathlib import Path

import pytest

from planner.export import plan_from_candidate
from planner.select import select_candidates
from planner.solve import plan_transition
from silvia.verify import verify_plan

_spec = importlib.util.spec_from_file_location(
    "site_variants", Path(__file__).resolve().parents[1] / "scripts" / "site_variants.py")
site_variants = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(site_variants)


@pytest.mark.slow
@pytest.mark.parametrize("name", [n for n in site_variants.VARIANTS if n != "nominal"])
def test_variant_plans_verifies_and_is_safe(name):
    sc = site_variants.variant(name).with_settings(starts=4)
    res = plan_transition(sc, diagnose=False)
    sel = select_candidates(sc, res)
    assert sel.status == "solved", (name, sel.fallback, [(r.candidate.sequence.name, r.min_margin) for r in sel.below])
    best = sel.best
    assert best.min_margin >= sc.robot.toe_contact.min_margin
    plan = plan_from_candidate(sc, res, best.candidate)
    assert verify_plan(plan) == [], name
    assert all(len(loaded) >= 3 for loaded in best.candidate.sequence.loaded[1:])


def test_variants_change_what_they_say():
    assert site_variants.variant("walls 1.13 m").surface("left_wall").origin[1] == pytest.approx(0.565)
    assert site_variants.variant("wall mu 0.8").surface("right_wall").mu == 0.8
    assert site_variants.variant("wall mu 0.8").surface("ground").mu == 1.0
    assert site_variants.variant("mass 12 kg").robot.mass == 12.0
    assert site_variants.variant("tau_max 22 N·m").robot.tau_max == 22.0
    assert site_variants.variant("S_mu 1.3, S_tau 1.5").planner.s_tau == 1.5


def test_the_fallback_recommends_a_safe_tripod_when_the_search_found_only_unsafe_plans():
    """The selection's imposed-sequence fallback, run for real: at S_mu 1.5 the only plan handed to
    the selection is the 4-2 (corners first, a two-support round, imposed with plan_sequence), and
    the fallback solves the best-supported sequences with their contacts imposed until one keeps
    the margin. The variants above no longer reach it: their 4-start searches find a safe 3-3
    themselves (docs/planner.md, "Site variants")."""
    from planner.fixed import plan_sequence

    sc = site_variants.variant("S_mu 1.5")
    res = plan_sequence(sc, [["LF", "LR", "RF", "RR"], ["LM", "RM"]])
    assert res.status == "solved" and res.best.sequence.tipping_rounds()
    sel = select_candidates(sc, res)
    assert sel.status == "solved" and sel.fallback, (sel.status, sel.fallback)
    best = sel.best
    assert best.candidate.sequence.name == "3-3" and best.min_margin >= sel.limit
    assert all(len(loaded) >= 3 for loaded in best.candidate.sequence.loaded[1:])
    assert verify_plan(plan_from_candidate(sc, res, best.candidate)) == []
