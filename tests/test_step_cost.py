"""The foot step cost gives no reward to a move split over two rounds, plans report exact norms,
and the polish keeps a pinned toe's step within its limit (planner.problem, planner.pin_steps)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import yaml

from planner.problem import build_problem
from silvia.scenario import load_scenario

BUNDLED = Path(__file__).resolve().parents[1] / "silvia" / "scenarios" / "parallel-wall.yaml"
SPLIT_TOLERANCE = 1e-5  # far below the 1e-4 to 1e-2 between the parallel wall's sequences


@pytest.fixture(scope="module")
def nominal():
    pr = build_problem(load_scenario("parallel-wall"))
    st = pr.scenario.planner
    P = pr.parameters(st, 1.0, 0.0)
    smooth = ca.Function("foot", [pr.x, pr.P], [pr.cost_terms["foot_step"]])
    return pr, P, lambda x: float(smooth(x, P)), lambda x: pr.evaluate(x, P)["foot_step"]


def _with_toes(pr, rounds: list[dict[str, np.ndarray]]) -> np.ndarray:
    """A point whose toes are those of ``rounds`` (round 1..M; legs not named stay where they were)."""
    x = np.zeros(pr.var.n)
    p0 = {leg: np.array(pr.scenario.initial_feet[leg].p) for leg in pr.legs}
    pix = pr.var.index["p"]
    now = dict(p0)
    for j, toes in enumerate(rounds):
        now.update(toes)
        for i, leg in enumerate(pr.legs):
            x[pix[j, i]] = now[leg]
    return x


@pytest.mark.parametrize("leg", ["LF", "RR"])
@pytest.mark.parametrize("t", [0.02, 0.1, 0.5, 0.9])
def test_a_split_move_is_not_cheaper_than_the_straight_move(nominal, leg, t):
    """The paper's norm step cost: a leg that moves in two rounds along the same line costs what
    one move costs. The old smoothing sqrt(|dp|^2 + eps^2) - eps paid eps (1e-3) less per split,
    which alone made the parallel wall's 4-4 (LF and RR split) its cheapest sequence."""
    pr, _, smooth, exact = nominal
    a, b = np.array(pr.scenario.initial_feet[leg].p), np.array(pr.scenario.goal_feet[leg].p)
    assert np.linalg.norm(b - a) > 0.1
    straight = _with_toes(pr, [{leg: b}, {}])
    split = _with_toes(pr, [{leg: a + t * (b - a)}, {leg: b}])
    assert smooth(split) >= smooth(straight) - SPLIT_TOLERANCE
    assert exact(split) >= exact(straight) - 1e-12
    bent = _with_toes(pr, [{leg: a + t * (b - a) + np.array([0.0, 0.0, 0.02])}, {leg: b}])
    assert smooth(bent) > smooth(straight) and exact(bent) > exact(straight)


def test_the_reported_cost_uses_the_exact_norms(nominal):
    """What a plan reports (and sequences are ranked by) is the paper's cost, not the smoothing."""
    pr, P, smooth, exact = nominal
    x = _with_toes(pr, [{"LF": np.array(pr.scenario.goal_feet["LF"].p)}, {"RM": np.array([0.0, -0.4, 0.003])}])
    p = np.concatenate([np.array([pr.scenario.initial_feet[leg].p for leg in pr.legs])[None],
                        x[pr.var.index["p"]]])
    assert exact(x) == pytest.approx(np.linalg.norm(np.diff(p, axis=0), axis=2).sum(), abs=1e-12)
    assert abs(smooth(x) - exact(x)) < 1e-6  # and the smoothing is close to it for real moves
    fi = pr.var.index["F"]
    x[fi[0, 0, 0]] = [0.3, 0.4, 1.0]  # a contact force with 0.5 of friction: L1 cost 1.5 exactly
    ev = pr.evaluate(x, P)
    assert ev["force_l1"] == pytest.approx(1.5, abs=1e-12)
    assert ev["objective"] != ev["cost"]


def _lm_far(tmp_path: Path):
    """test_rounds_auto's three-round case: LM needs two steps at a 0.22 m foot step limit."""
    d = yaml.safe_load(BUNDLED.read_text())
    feet = d["initial"]["feet"]
    for leg, p in (("LF", [0.25, 0.50, 0.0]), ("LR", [-0.25, 0.50, 0.0]), ("RF", [0.25, -0.50, 0.0]),
                   ("RR", [-0.25, -0.50, 0.0]), ("RM", [0.0, -0.50, 0.0]), ("LM", [0.0, 0.44, 0.0])):
        feet[leg]["p"] = p
    d["planner"].update(rounds=3)
    d["planner"]["step_limits"]["foot"] = 0.22
    path = tmp_path / "lm-far.yaml"
    path.write_text(yaml.safe_dump(d, sort_keys=False))
    return load_scenario(path)


def test_the_polish_keeps_a_pinned_step_within_its_limit(tmp_path):
    """A homotopy point where LM swings to a point 0.03 mm above the ground in round 1 and stands
    in round 2 slid 0.03 mm from it, so that its last step to the goal is exactly on the limit:
    the polish pins rounds 1 and 2 at the round-1 point on the ground, which made that step
    0.02 mm too long with both ends fixed (IPOPT: infeasible; 13 of 16 starts of the three-round
    search were lost so). The pin is moved along the ground just enough."""
    pr = _lm_far(tmp_path)
    pr = build_problem(pr)
    st = pr.scenario.planner
    i, M, lim = pr.legs.index("LM"), pr.M, st.step_limits.foot
    goal = np.array(pr.scenario.goal_feet["LM"].p)
    y = goal[1] - np.sqrt(lim ** 2 - goal[2] ** 2)  # on the ground, exactly lim from the goal
    stand = np.array([0.0, y, 0.0])
    air = stand + np.array([0.0, -2e-5, 3e-5])
    x = _with_toes(pr, [{"LM": air}, {"LM": stand}, {leg: np.array(pr.scenario.goal_feet[leg].p) for leg in pr.legs}])
    loaded = np.zeros(pr.var.index["F"].shape[:3], dtype=bool)
    ground = [s.name for s in pr.surfaces].index("ground")
    loaded[0, :, ground] = True
    loaded[2, i, ground] = True
    lbx, ubx, lbg, ubg = pr.polish_bounds(st, loaded, x)
    pix = pr.var.index["p"]
    p1, p2 = lbx[pix[0, i]], lbx[pix[1, i]]
    assert np.array_equal(p1, ubx[pix[0, i]]) and np.array_equal(p1, p2)  # pinned, rounds 1 and 2
    assert abs(p1[2]) < 1e-12  # on the ground
    assert np.linalg.norm(goal - p2) <= lim  # the last step within its limit
    assert np.linalg.norm(p1 - air) < 1e-4  # moved by what the slip was, not more
    assert np.linalg.norm(p1 - np.array(pr.scenario.initial_feet["LM"].p)) <= lim
    # without the repair that step was too long: projecting the air point onto the ground
    assert np.linalg.norm(goal - np.array([air[0], air[1], 0.0])) > lim


def test_the_step_smoothing_is_coarse_only_in_the_first_penalty_stages():
    """A raw guess's first penalty stages (rho below 1000 x the first penalty) see the 1 mm smoothing,
    every stage a presolved start runs, every smooth solve (rho = 0) and the Scholtes method the
    0.1 mm one (the split reward is then below 1.5e-6 for pieces longer than move_threshold)."""
    from planner.problem import _EPS_STEP_COARSE, _EPS_STEP_COST, step_cost_eps

    st = load_scenario("parallel-wall").planner
    start = st.complementarity.start
    assert step_cost_eps(st, 0.0) == _EPS_STEP_COST
    assert step_cost_eps(st, start) == step_cost_eps(st, 100 * start) == _EPS_STEP_COARSE
    assert step_cost_eps(st, 1000 * start) == step_cost_eps(st, 1e5 * start) == _EPS_STEP_COST
    scholtes = dataclasses.replace(st, complementarity=dataclasses.replace(st.complementarity, method="scholtes"))
    assert step_cost_eps(scholtes, start) == _EPS_STEP_COST
    assert _EPS_STEP_COST < st.move_threshold / 10
