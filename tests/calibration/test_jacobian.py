"""max||J^T||_inf: the grid-then-refine search against brute force and against the closed form."""

from __future__ import annotations

import copy
import math

import pytest

from calibration.jacobian import brute_force_max_jt, explain, leg_max_jt, search_max_jt
from silvia.kinematics import RobotKinematics
from silvia.robot import load_robot, robot_from_dict


@pytest.fixture(scope="module")
def robot():
    return load_robot("silvia")


def _boxed(robot, limits):
    data = copy.deepcopy(robot.data)
    for leg in data["legs"].values():
        for j, lim in zip(leg["joints"], limits):
            j["limits"] = list(lim)
    return robot_from_dict(data, source="boxed")


@pytest.mark.parametrize("limits", [
    [(0.5, 0.9), (-1.2, -0.7), (-0.3, 0.3)],      # contains the interior maximum (45°, -54.7°, 0)
    [(-0.2, 0.3), (0.1, 0.6), (-1.5, -1.0)],      # maximum on the box's boundary
])
def test_search_matches_brute_force_on_a_small_box(robot, limits):
    boxed = _boxed(robot, limits)
    lk = RobotKinematics(boxed)["LF"]
    brute, _ = brute_force_max_jt(lk, 81)          # 531 441 postures
    found = leg_max_jt(lk, grid=7)                  # 343 postures, then local refinement
    assert found.value_m >= brute - 1e-9            # never worse than the fine grid ...
    assert found.value_m <= brute + 2e-3            # ... and not above what the grid can miss between points
    assert all(lo - 1e-12 <= q <= hi + 1e-12 for q, (lo, hi) in zip(found.q_rad, limits))


def test_shipped_robot_reproduces_the_script_and_the_closed_form(robot):
    res = search_max_jt(robot, grid=21)
    # sqrt(3) x (femur + tibia): the hip pitch's column along a (1, 1, 1) diagonal
    assert res.value_m == pytest.approx(math.sqrt(3) * 0.48, abs=1e-4)
    assert res.value_m == pytest.approx(0.831, abs=5e-4)            # scripts/max_jt.py
    assert res.best.joint.endswith("hip_pitch")
    assert {round(leg.value_m, 4) for leg in res.legs} == {round(res.value_m, 4)}
    text = "\n".join(explain(robot, res))
    assert "0.9635" in text and "0.5563 m" in text
