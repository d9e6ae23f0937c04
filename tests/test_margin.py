"""The support margin (silvia.margin): hand-computed stances, degenerate supports, and the LP itself."""

import numpy as np
import pytest
import scipy.optimize as so

from silvia.margin import DIRECTION_NAMES, Contact, _contact_blocks, characteristic_length, support_margin
from silvia.robot import load_robot

FLAT = np.eye(3)  # contact frame of flat ground: t1, t2, n = x, y, z
M, G = 10.0, 9.81


def square(a, mu, jac=None, tau=np.inf):
    return [Contact(np.array([x, y, 0.0]), FLAT, mu, jac, tau) for x in (-a, a) for y in (-a, a)]


# -- hand-computed: four feet at (±a, ±a, 0), COM at height h above the centre ---------------------
def test_sliding_limits_a_slippery_square():
    """mu = 0.5, a = h = 0.2, L = 0.1: a sideways push slides the feet at 0.5 m·g (the pyramid is exact
    along the tangent axes); tipping (a/h = 1), lifting (1) and moments (a/L = 2) come later."""
    r = support_margin(square(0.2, 0.5), [0, 0, 0.2], M, G, 0.1)
    assert r.balanced and r.margin == pytest.approx(0.5, abs=1e-6)
    assert r.weakest in {"+Fx", "-Fx", "+Fy", "-Fy"}


def test_tipping_limits_a_tall_square():
    """mu = 2, a = 0.2, h = 0.3: a push t·m·g at the COM tips the body about an edge when
    t·m·g·h = m·g·a, so t = a/h = 2/3."""
    r = support_margin(square(0.2, 2.0), [0, 0, 0.3], M, G, 0.1)
    assert r.margin == pytest.approx(2 / 3, abs=1e-6)


def test_moment_limit_scales_with_the_characteristic_length():
    """A pure moment t·m·g·L about x is held until the feet at y = +a carry all the weight:
    t = a/L = 0.2 for L = 1 m (the push limits, 2/3 and 2, come later)."""
    r = support_margin(square(0.2, 2.0), [0, 0, 0.3], M, G, 1.0)
    assert r.margin == pytest.approx(0.2, abs=1e-6)
    assert r.weakest in {"+Mx", "-Mx", "+My", "-My"}


def test_torque_limit_caps_the_margin():
    """One joint per foot with torque = l·f_z and tau/l = 0.325 m·g: the feet can carry 1.3 m·g in all,
    so a push down is held up to t = 0.3; tipping with each foot capped at 0.325 m·g gives the same
    t = (0.65 - 0.35)·a/h = 0.3 (a = h = 0.2)."""
    lever = 0.1
    jac = np.array([[0.0], [0.0], [lever]])
    tau = 0.325 * M * G * lever
    r = support_margin(square(0.2, 2.0, jac, tau), [0, 0, 0.2], M, G, 0.1)
    assert r.margin == pytest.approx(0.3, abs=1e-6)


# -- degenerate supports ---------------------------------------------------------------------------
def test_two_supports_have_zero_margin_however_well_they_balance():
    feet = [Contact(np.array([0.0, y, 0.0]), FLAT, 1.0) for y in (-0.4, 0.4)]
    r = support_margin(feet, [0, 0, 0.2], M, G, 0.28)
    assert r.balanced and r.margin == 0.0


@pytest.mark.parametrize("direction", [(1.0, 0.0), (1.0, 1.0), (0.3, -1.0)])
def test_three_collinear_supports_have_zero_margin(direction):
    d = np.array([*direction, 0.0]) / np.linalg.norm(direction)
    feet = [Contact(s * d, FLAT, 1.0) for s in (-0.4, 0.1, 0.4)]
    r = support_margin(feet, [0, 0, 0.2], M, G, 0.28)
    assert r.balanced and r.margin == 0.0


def test_three_nearly_collinear_supports_have_a_small_margin():
    feet = [Contact(np.array(p), FLAT, 1.0) for p in ([-0.4, 0.0, 0.0], [0.0, 0.01, 0.0], [0.4, 0.0, 0.0])]
    r = support_margin(feet, [0, 0.005, 0.2], M, G, 0.28)
    assert 0.0 < r.margin < 0.05


def test_com_outside_the_support_is_not_balanced():
    feet = [Contact(np.array(p), FLAT, 1.0) for p in ([0.1, 0.1, 0], [0.1, -0.1, 0], [0.3, 0.0, 0])]
    r = support_margin(feet, [0.0, 0.0, 0.2], M, G, 0.28)
    assert not r.balanced and r.margin == 0.0


def test_braced_between_two_walls_is_positive_and_needs_friction():
    """Two toes on each wall, nothing on the ground: squeezing the walls holds the weight by friction."""
    def wall(y, ny):
        n = np.array([0.0, ny, 0.0])
        t1 = np.cross(n, [1.0, 0.0, 0.0])
        return np.column_stack([t1, np.cross(n, t1), n])

    feet = [Contact(np.array([x, s * 0.6, 0.2]), wall(s, -s), 1.0) for x in (-0.2, 0.2) for s in (1, -1)]
    r = support_margin(feet, [0, 0, 0.21], M, G, 0.28)
    assert r.balanced and r.margin > 0.2
    frictionless = [Contact(c.p, c.rotation, 0.0) for c in feet]
    assert not support_margin(frictionless, [0, 0, 0.21], M, G, 0.28).balanced


# -- the one-LP formulation agrees with one LP per direction ------------------------------------------
def _per_direction(contacts, com, length):
    A, Gm, h = _contact_blocks(contacts, np.asarray(com, float), M * G, length)
    nf = A.shape[1]
    c = np.zeros(nf + 1)
    c[-1] = -1.0
    ts = []
    for k in range(len(DIRECTION_NAMES)):
        d = np.zeros(6)
        d[k // 2] = 1.0 if k % 2 == 0 else -1.0
        res = so.linprog(c, A_ub=np.hstack([Gm, np.zeros((Gm.shape[0], 1))]), b_ub=h,
                         A_eq=np.hstack([A, d[:, None]]), b_eq=[0, 0, 1, 0, 0, 0],
                         bounds=[(None, None)] * nf + [(0, 10)], method="highs")
        ts.append(res.x[-1])
    return min(ts), DIRECTION_NAMES[int(np.argmin(ts))]


def test_one_lp_equals_the_worst_of_the_twelve_directions():
    rng = np.random.default_rng(3)
    for _ in range(5):
        pts = rng.uniform([-0.3, -0.3, -0.05], [0.3, 0.3, 0.05], size=(4, 3))
        feet = [Contact(p, FLAT, rng.uniform(0.3, 1.2), rng.normal(size=(3, 3)) * 0.2, 8.0) for p in pts]
        com = [*pts[:, :2].mean(axis=0), 0.2]
        got = support_margin(feet, com, M, G, 0.28)
        want, weakest = _per_direction(feet, com, 0.28)
        assert got.margin == pytest.approx(want, abs=1e-7)
        if want > 1e-6:
            assert got.weakest == weakest


def test_characteristic_length_is_the_farthest_hip_from_the_com():
    robot = load_robot("silvia")
    L = characteristic_length([leg.mount_xyz for leg in robot.legs], robot.com)
    assert L == pytest.approx(np.hypot(0.22, 0.17))
    with pytest.raises(ValueError):
        support_margin(square(0.2, 1.0), [0, 0, 0.2], M, G, 0.0)


def test_a_round_with_non_finite_numbers_gets_no_margin_and_no_crash():
    """The executor's gate verifies in-memory plans that may hold NaN: no margin is granted, nothing raises."""
    import dataclasses

    from planner.fixed import plan_sequence
    from planner.export import plan_from_candidate
    from silvia.margin import round_margin
    from silvia.scenario import load_scenario

    sc = load_scenario("parallel-wall")
    res = plan_sequence(sc, [["LF", "LR", "RM"], ["LM", "RF", "RR"]])
    plan = plan_from_candidate(sc, res, res.best)
    r = plan.rounds[1]
    assert round_margin(plan.robot, plan.surfaces, r, 1.1, 1.8).margin > 0.1
    stance = next(leg for leg, lr in r.legs.items() if lr.state == "stance")
    for bad in (dataclasses.replace(r, com=np.array([0.0, np.nan, 0.2])),
                dataclasses.replace(r, legs={**r.legs, stance: dataclasses.replace(r.legs[stance], p=np.array([0, np.inf, 0]))})):
        m = round_margin(plan.robot, plan.surfaces, bad, 1.1, 1.8)
        assert m.margin == 0.0 and not m.balanced


def test_an_lp_that_does_not_solve_gives_margin_zero_not_a_crash(monkeypatch):
    """A solver failure must make the round fragile (refused by default), never a traceback."""
    import types

    import silvia.margin as margin

    def failing(*args, **kwargs):
        return types.SimpleNamespace(status=4, message="HiGHS Status 15: numerical difficulties", x=None)

    monkeypatch.setattr(margin.so, "linprog", failing)
    rot = np.eye(3)
    contacts = [margin.Contact(np.array(p, dtype=float), rot, 0.9) for p in ([0.3, 0.3, 0], [-0.3, 0.3, 0], [0, -0.3, 0])]
    res = margin.support_margin(contacts, [0.0, 0.0, 0.2], 10.0, 9.81, 0.28)
    assert res.margin == 0.0 and "unknown" in res.weakest
