"""scripts/fatrop_stage.py (the FATROP prototype, docs/planner.md lever table) stays the planner's NLP.

The script rewrites the NLP of planner.problem stage by stage. It once kept its own copies of the
cost's smoothings, which went stale when the planner's changed; now it splits the problem's own
objective. These tests fail when a planner change makes the rewrite another problem, instead of
leaving a measurement of something else in the docs.
"""

import importlib.util
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from planner.guess import initial_guess, start_load_pattern, start_move_rounds
from planner.homotopy import _from_guess
from planner.problem import build_problem
from planner.screen import guess_steps
from silvia.scenario import load_scenario

_spec = importlib.util.spec_from_file_location(
    "fatrop_stage", Path(__file__).resolve().parents[1] / "scripts" / "fatrop_stage.py")
fatrop_stage = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fatrop_stage)


@pytest.fixture(scope="module")
def nominal():
    sc = load_scenario("parallel-wall")
    pr = build_problem(sc)
    pr._row_structure()
    return sc.planner, pr


def test_objective_summands_add_up_to_the_objective(nominal):
    st, pr = nominal
    terms = fatrop_stage.objective_summands(pr.f, pr.x)
    assert len(terms) > 100  # split, not the objective as one term
    rng = np.random.default_rng(3)
    f = ca.Function("f", [pr.x, pr.P], [pr.f, ca.sum1(ca.vertcat(*terms))])
    for rho in (0.0, 10.0):
        P = pr.parameters(st, 1.0, rho)
        a, b = f(rng.normal(scale=0.2, size=pr.var.n), P)
        assert float(b) == pytest.approx(float(a), rel=1e-12)


def test_the_ocp_form_is_the_nlp_and_fatrop_solves_the_presolve_as_ipopt_does(nominal):
    """Start 1's presolve at M = 2 (contacts of its guessed sequence imposed) and the raw stage of
    start 0: rows and cost of the OCP form equal the NLP's at the point and near it; FATROP's
    solution of the presolve satisfies the NLP's rows and reaches IPOPT's cost."""
    st, pr = nominal
    mr = start_move_rounds(pr, st, 1)
    from planner.fixed import move_rounds_start

    x0, bounds = move_rounds_start(pr, st, mr, 1, jitter=False, loaded=start_load_pattern(pr, st, 1),
                                   steps=guess_steps(pr))
    P = pr.parameters(st, 1.0, 0.0)
    ocp = fatrop_stage.OcpForm(pr, bounds, x0, P)
    assert max(ocp.check(x0)) < 1e-12
    raw_bounds = pr.bounds(st)
    x_raw = np.clip(initial_guess(pr, st, 0), raw_bounds[0], raw_bounds[1])
    P_raw = pr.parameters(st, *_from_guess(st, pr.M)[0])
    assert max(fatrop_stage.OcpForm(pr, raw_bounds, x_raw, P_raw).check(x_raw)) < 1e-12

    fat = ca.nlpsol("fat", "fatrop", {"x": ocp.z, "p": pr.P, "f": ocp.f, "g": ocp.g},
                    {"expand": True, "structure_detection": "auto", "equality": ocp.equality, "print_time": False,
                     "fatrop": {"print_level": 0, "mu_init": 0.1, "tol": 1e-8, "max_iter": 500}})
    z0 = np.clip(ocp.to_z(x0), ocp.lbz, ocp.ubz)
    sol = fat(x0=z0, p=P, lbx=ocp.lbz, ubx=ocp.ubz, lbg=ocp.lbg, ubg=ocp.ubg)
    assert fat.stats()["success"]
    xf = ocp.to_x(np.asarray(sol["x"]).ravel())
    assert fatrop_stage._violation(pr, xf, P, bounds) < 1e-8
    ipopt = pr.solve_nlp(x0, P, bounds, kind="smooth")
    assert ipopt.ok
    assert pr.evaluate(xf, P)["cost"] == pytest.approx(pr.evaluate(ipopt.x, P)["cost"], abs=1e-7)
