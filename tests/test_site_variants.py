"""Site variants of the parallel wall (scripts/site_variants.py): each still plans, verifies and keeps
the robot's support margin in every round. Few starts on purpose: when the search misses the safe
sequences, the selection's imposed-sequence fallback must still find one."""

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
