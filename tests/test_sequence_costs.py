"""The parallel wall's cost landscape per imposed sequence (planner.sequence_costs), and the sweep
table's tie column: what docs/planner.md's "Phase structure" explanation rests on."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from planner.problem import ProblemStructure, build_problem
from planner.sequence_costs import multi_move_bounds, sequence_cost
from planner.sweep import SweepRow, read_table, table_csv
from silvia.scenario import load_scenario

SEQUENCES = {
    "3-3": [["LF", "LR", "RM"], ["LM", "RF", "RR"]],
    "4-2": [["LF", "LR", "RF", "RR"], ["LM", "RM"]],
    "2-4": [["LM", "RM"], ["LF", "LR", "RF", "RR"]],
    "4-4": [["LF", "LM", "RM", "RR"], ["LF", "LR", "RF", "RR"]],  # LF and RR step in both rounds
}


@pytest.fixture(scope="module")
def wall():  # type: ignore[no-untyped-def]
    scenario = load_scenario("parallel-wall")
    problem = build_problem(scenario, ProblemStructure.from_settings(scenario.planner))
    problem.solver(kind="smooth")
    return scenario, problem


def _costs(wall, **factors):  # type: ignore[no-untyped-def]
    scenario, problem = wall
    settings = scenario.with_settings(**factors).planner
    return {name: sequence_cost(problem, settings, seq) for name, seq in SEQUENCES.items()}


def test_with_strong_motors_every_sequence_costs_the_same(wall) -> None:  # type: ignore[no-untyped-def]
    """At S_tau 0.85 no torque limit binds: each toe travels its one straight line and the L1 force
    of a support carrying the weight does not depend on how many toes share it, so the cost cannot
    choose between 3-3, 4-2 and 2-4. (The old force smoothing, sqrt(x^2+eps^2) - eps, made 4-2 1e-3
    cheaper than 3-3 and 2e-3 cheaper than 2-4 on its offset alone.)"""
    costs = _costs(wall, s_mu=1.1, s_tau=0.85)
    assert all(c.feasible for c in costs.values()), {k: c.status for k, c in costs.items()}
    values = [costs[k].cost for k in ("3-3", "4-2", "2-4")]
    assert max(values) - min(values) < 1e-4, {k: c.cost for k, c in costs.items()}
    # the 4-4 is the 2-4 with LF's and RR's moves split: a split move costs at least the straight one
    # (the old step smoothing paid 1e-3 per split: the 4-4 was 2e-3 below the tie on that alone)
    assert costs["4-4"].cost > costs["2-4"].cost - 1e-5, {k: c.cost for k, c in costs.items()}
    for c in costs.values():
        assert c.torque_use < 0.9 and c.terms is not None and c.terms["body_step"] < 1e-6  # nothing binds, body still


def test_with_weak_motors_the_middles_first_sequence_is_cheapest(wall) -> None:  # type: ignore[no-untyped-def]
    """At S_tau 3 the wall round's hip-pitch torque is relieved by raising the body; 2-4 splits that
    rise over both rounds (its four ground toes have torque to spare) and needs no ground friction,
    so it is cheapest: the measured reason 2-4 comes in as S_tau goes up, not down."""
    costs = _costs(wall, s_mu=1.1, s_tau=3.0)
    best = min((c.cost, name) for name, c in costs.items() if c.feasible)
    assert best[1] == "2-4"
    for name in ("3-3", "4-2"):
        assert costs[name].cost - costs["2-4"].cost > 5e-3, name
    two_four, four_two = costs["2-4"], costs["4-2"]
    assert two_four.com_last[2] > 0.21 + 0.05  # the body ends well above its 0.21 m start
    assert two_four.torque_rounds[2] == pytest.approx(1.0, abs=1e-3)  # the wall round sits on the limit
    assert four_two.force_rounds[1] > 1.1  # 4-2's two ground toes push sideways: L1 force above the weight


def test_multi_move_bounds_refuse_a_leg_that_never_moves_or_a_wrong_round_count(wall) -> None:  # type: ignore[no-untyped-def]
    scenario, problem = wall
    with pytest.raises(ValueError, match="never move"):
        multi_move_bounds(problem, scenario.planner, [["LF", "LM"], ["LF", "LR", "RF", "RR"]])
    with pytest.raises(ValueError, match="3 rounds given"):
        multi_move_bounds(problem, scenario.planner, [["LF"], ["LM", "LR"], ["RF", "RM", "RR"]])


def test_sweep_table_keeps_the_runner_up_gap_and_reads_older_tables(tmp_path: Path) -> None:
    row = SweepRow(1.1, 1.8, "safe", "3-3", "", 1.851, 0.28, True, "", "4-2", 1.8508, 0.0, "4-2;3-3", 4, 4, 100,
                   1.0, 0.1, 1.1, True, "", 0, "w", runner_up_gap=3e-5)
    text = table_csv([row])
    assert "runner_up_gap" in text.splitlines()[0]
    assert read_table(text)[0].runner_up_gap == pytest.approx(3e-5)
    header, line = text.splitlines()
    cut = header.split(",").index("runner_up_gap")
    old = "\n".join(",".join(x for k, x in enumerate(s.split(",")) if k != cut) for s in (header, line)) + "\n"
    assert math.isnan(read_table(old)[0].runner_up_gap)  # a table written before the column existed

    from matplotlib.image import imread

    from silvia.sweep.picture import render_map
    from silvia.sweep.reference import paper_points

    rows = [row, SweepRow(**{**row.__dict__, "s_mu": 1.5, "runner_up_gap": 0.01})]
    out = render_map(rows, tmp_path / "map.png", title="t", margin_limit=0.1, points=paper_points("parallel-wall"))
    assert imread(out).ndim == 3
