"""VJM: nominal stiffness, and goals that make the planned posture an equilibrium of the springs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from silvia.errors import ConfigError
from silvia.execution import joint_stiffness, nominal_servo_stiffness, vjm_goals, vjm_report
from silvia.kinematics import RobotKinematics, rpy_to_matrix


def test_nominal_stiffness_from_p_gain_and_stall_torque(servo_map, stiffness):
    assert servo_map.stall_torque_nm == 8.4 and servo_map.bus.position_gains.p == 850
    per_servo = nominal_servo_stiffness(servo_map)
    assert per_servo == pytest.approx(8.4 * (850 / 128) / 885 * 4096 / (2 * math.pi))
    assert per_servo == pytest.approx(41.1, abs=0.05)
    assert np.allclose(stiffness.k, 2 * per_servo) and stiffness.k.shape == (18,)
    assert "nominal" in stiffness.source
    assert np.allclose(stiffness.saturation_torque_nm, 16.8)


def test_calibrated_stiffness_is_used_and_checked(servo_map):
    cal = {n: 60.0 + i for i, n in enumerate(servo_map.joint_names)}
    st = joint_stiffness(servo_map, cal, source="cal.yaml")
    assert st.of("LF_knee") == 62.0 and st.source == "cal.yaml"
    del cal["RR_knee"]
    with pytest.raises(ConfigError, match=r"missing \['RR_knee'\]"):
        joint_stiffness(servo_map, cal, source="cal.yaml")
    cal["RR_knee"] = -1.0
    with pytest.raises(ConfigError, match="stiffness.RR_knee"):
        joint_stiffness(servo_map, cal, source="cal.yaml")


def _body_pose_energy_gradient(plan, j, goals, k, kin, h=2e-5):
    """d/dx of the spring and gravity energy for a body twist x (6), loaded toes stuck, by central
    differences with exact-to-1e-12 IK: an independent check of the VJM equilibrium."""
    r = plan.rounds[j]
    robot = plan.robot
    loaded = [leg for leg, lr in r.legs.items() if lr.state == "stance"]
    idx, i = {}, 0
    for leg in robot.leg_names:
        idx[leg] = slice(i, i + 3)
        i += 3

    def energy(x):
        com = r.com + x[:3]
        rot = rpy_to_matrix(x[3:]) @ rpy_to_matrix(r.rpy)
        e = robot.mass * robot.gravity * com[2]
        for leg in loaded:
            p_body = rot.T @ (r.legs[leg].p - com) + np.asarray(robot.com)
            q = kin[leg].ik(p_body, seeds=[r.legs[leg].q], tol=1e-13, max_iter=200)
            e += 0.5 * float(np.sum(k[idx[leg]] * (q - goals[idx[leg]]) ** 2))
        return e

    grad = np.zeros(6)
    for a in range(6):
        dx = np.zeros(6)
        dx[a] = h
        grad[a] = (energy(dx) - energy(-dx)) / (2 * h)
    return grad


def test_vjm_goals_make_the_planned_posture_an_equilibrium(wall_plan, stiffness):
    kin = RobotKinematics(wall_plan.robot)
    mg = wall_plan.robot.weight
    for j in range(len(wall_plan.rounds)):
        q = np.concatenate([wall_plan.rounds[j].legs[leg].q for leg in wall_plan.robot.leg_names])
        goals = vjm_goals(wall_plan, j, stiffness, kin)
        g = _body_pose_energy_gradient(wall_plan, j, goals, stiffness.k, kin)
        assert np.abs(g[:3]).max() < 0.1, (j, g)  # N: force balance (gravity is 98 N)
        assert np.abs(g[3:]).max() < 0.05, (j, g)  # N·m: moment balance
        # without the offsets the same springs leave gravity almost unbalanced (the test can fail)
        g0 = _body_pose_energy_gradient(wall_plan, j, q, stiffness.k, kin)
        assert g0[2] > 0.9 * mg


def test_vjm_spring_torques_balance_the_planned_forces_per_leg(wall_plan, stiffness):
    """k (goal - q) + J^T f = 0 with J from finite differences of the verifier's forward kinematics."""
    kin = RobotKinematics(wall_plan.robot)
    for j, r in enumerate(wall_plan.rounds):
        goals = vjm_goals(wall_plan, j, stiffness, kin)
        for n, leg in enumerate(wall_plan.robot.leg_names):
            sl = slice(3 * n, 3 * n + 3)
            lr = r.legs[leg]
            jac = np.zeros((3, 3))
            for a in range(3):
                dq = np.zeros(3)
                dq[a] = 1e-6
                jac[:, a] = (kin.fk_world(leg, r.com, r.rpy, lr.q + dq) - kin.fk_world(leg, r.com, r.rpy, lr.q - dq)) / 2e-6
            f = lr.f if lr.state == "stance" else np.zeros(3)
            assert np.allclose(stiffness.k[sl] * (goals[sl] - lr.q) + jac.T @ f, 0.0, atol=1e-5), (j, leg)


def test_vjm_report_delta_wall_per_loaded_leg(wall_plan, stiffness):
    rep = vjm_report(wall_plan, stiffness)
    mm = rep.delta_wall_mm()
    assert len(mm) == len(wall_plan.rounds)
    for r, per_leg in zip(wall_plan.rounds, mm):
        assert set(per_leg) == {leg for leg, lr in r.legs.items() if lr.state == "stance"}
        assert all(v > 1.0 for v in per_leg.values())
    for rv in rep.rounds:
        for lv in rv.legs.values():
            # f = -K delta_wall (linear) and delta_wall = FK(goals) - FK(q) agree to first order
            assert np.allclose(-lv.cartesian_stiffness @ lv.delta_wall_linear_m, lv.force_n, atol=1e-6)
            assert np.linalg.norm(lv.delta_wall_m - lv.delta_wall_linear_m) < 0.35 * np.linalg.norm(lv.delta_wall_linear_m)
        # the body sag the offsets compensate points down
        assert rv.sag_without_offsets_m is not None and rv.sag_without_offsets_m[2] < 0
    assert "delta_wall mm" in rep.table()


def test_stiffness_from_a_calibration_falls_back_to_nominal_per_joint(servo_map, robot):
    import dataclasses

    from silvia.calibration_data import StiffnessFit, nominal_calibration
    from silvia.execution import stiffness_from_calibration

    cal = nominal_calibration(robot)
    measured = dataclasses.replace(cal.joints["LF_knee"], stiffness=StiffnessFit(55.0, 0.99, 0.1, 0.05, 20, 0.1))
    cal = dataclasses.replace(cal, joints={**cal.joints, "LF_knee": measured}, source="cal.yaml")
    st = stiffness_from_calibration(servo_map, cal)
    assert st.of("LF_knee") == 55.0
    assert st.of("LF_hip_yaw") == pytest.approx(2 * nominal_servo_stiffness(servo_map))
    assert "cal.yaml" in st.source and "LF_hip_yaw" in st.source and "LF_knee" not in st.source
    assert stiffness_from_calibration(servo_map, None).source.startswith("nominal")


def test_body_stiffness_is_singular_on_two_point_contacts_only():
    from silvia.execution import body_stiffness

    k = np.diag([900.0, 700.0, 1200.0])
    com = np.array([0.0, 0.0, 0.2])
    two = {"LM": np.array([0.0, 0.5, 0.0]), "RM": np.array([0.0, -0.5, 0.0])}
    ev2 = np.linalg.eigvalsh(body_stiffness(two, {leg: k for leg in two}, com))
    assert abs(ev2[0]) < 1e-9 * ev2[-1]  # turning about the LM-RM line deflects no spring
    three = {**two, "LF": np.array([0.3, 0.45, 0.0])}
    ev3 = np.linalg.eigvalsh(body_stiffness(three, {leg: k for leg in three}, com))
    assert ev3[0] > 1e-3 * ev3[-1]
    # a pure body translation d is resisted by the sum of the legs' stiffnesses
    h = body_stiffness(three, {leg: k for leg in three}, com)
    assert np.allclose(h[:3, :3], 3 * k)
