"""An initial or goal toe given slightly off its surface (a typing slip within the loader's 0.1 mm)
is projected onto it, because the planner needs it there; farther off is refused saying how far
and how to fix it."""

from __future__ import annotations

import dataclasses
import logging
from pathlib import Path

import numpy as np
import pytest
import yaml

from silvia.errors import ConfigError
from silvia.scenario import FootState, load_scenario

PW = Path(__file__).resolve().parents[1] / "silvia" / "scenarios" / "parallel-wall.yaml"
TRIPOD = [["LF", "LR", "RM"], ["LM", "RF", "RR"]]


def _scenario_with_lift(tmp_path, dz: float, legs=("LF", "LM", "LR", "RF", "RR")) -> Path:
    data = yaml.safe_load(PW.read_text())
    for leg in legs:
        data["initial"]["feet"][leg]["p"][2] += dz
    out = tmp_path / "pw.yaml"
    out.write_text(yaml.safe_dump(data, sort_keys=False))
    return out


def test_a_toe_0_02_mm_off_is_projected_with_a_note_and_the_fixed_sequence_solves(tmp_path, caplog):
    """0.02 mm off: without the projection the fixed-sequence tripod solve is infeasible (the
    complementarity F·d = 0 is solved to 1e-6 m); projected, it solves like the nominal file."""
    from planner.fixed import plan_sequence

    with caplog.at_level(logging.WARNING, logger="silvia.scenario"):
        sc = load_scenario(_scenario_with_lift(tmp_path, 2e-5))
    assert "initial.feet.LM.p: toe is 0.020 mm off surface 'ground'; projected onto it" in caplog.text
    for leg, fs in sc.initial_feet.items():
        assert fs.p[2] == 0.0, leg                                   # on the ground exactly
    assert sc.data["initial"]["feet"]["LM"]["p"][2] == pytest.approx(2e-5)   # the file's copy is as written
    res = plan_sequence(sc, TRIPOD)
    assert res.best is not None and res.best.sequence.name == "3-3"
    # the same scenario with the toes left where the file put them: what the planner could not do
    raw = dataclasses.replace(sc, initial_feet={
        leg: FootState((fs.p[0], fs.p[1], 2e-5 if leg != "RM" else 0.0), fs.surface) for leg, fs in sc.initial_feet.items()})
    from planner.fixed import solve_fixed_sequence
    from planner.problem import ProblemStructure, build_problem

    raw = raw.with_settings(rounds=2, starts=1)
    problem = build_problem(raw, ProblemStructure.from_settings(raw.planner))
    assert not solve_fixed_sequence(problem, raw.planner, TRIPOD, retries=0).success


def test_a_toe_farther_off_is_refused_saying_how_far_and_how_to_fix_it(tmp_path):
    with pytest.raises(ConfigError) as e:
        load_scenario(_scenario_with_lift(tmp_path, 5e-4, legs=("LM",)))
    text = str(e.value)
    assert "initial.feet.LM.p" in text and "0.50 mm from surface 'ground'" in text
    assert "within 0.1 mm" in text and "move p by -0.50 mm along the surface's normal [0.0, 0.0, 1.0]" in text


def test_a_toe_on_its_surface_is_left_as_written(caplog):
    with caplog.at_level(logging.WARNING, logger="silvia.scenario"):
        sc = load_scenario("parallel-wall")
    assert "projected" not in caplog.text
    np.testing.assert_array_equal(sc.initial_feet["LM"].p, [0.0, 0.49, 0.0])
