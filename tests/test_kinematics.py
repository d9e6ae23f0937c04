"""Forward/inverse kinematics and Jacobians of the robot description."""

import casadi as ca
import numpy as np
import pytest

from silvia.errors import KinematicsError
from silvia.kinematics import RobotKinematics, rpy_to_matrix
from silvia.robot import load_robot


@pytest.fixture(scope="module")
def kin():
    return RobotKinematics(load_robot("silvia"))


def _random_q(lk, rng, n):
    margin = 0.05 * (lk.upper - lk.lower)
    return rng.uniform(lk.lower + margin, lk.upper - margin, size=(n, lk.n))


@pytest.mark.parametrize("leg", ["LF", "LM", "LR", "RF", "RM", "RR"])
def test_fk_ik_round_trip(kin, leg):
    lk = kin[leg]
    rng = np.random.default_rng(7)
    for q in _random_q(lk, rng, 20):
        toe = lk.fk(q)
        q_ik = lk.ik(toe, seeds=[q + rng.normal(0, 0.3, lk.n)])
        assert lk.within_limits(q_ik)
        np.testing.assert_allclose(lk.fk(q_ik), toe, atol=1e-6)


@pytest.mark.parametrize("leg", ["LF", "RM", "RR"])
def test_jacobian_matches_finite_differences(kin, leg):
    lk = kin[leg]
    rng = np.random.default_rng(3)
    h = 1e-6
    for q in _random_q(lk, rng, 10):
        num = np.column_stack([(lk.fk(q + h * e) - lk.fk(q - h * e)) / (2 * h) for e in np.eye(lk.n)])
        np.testing.assert_allclose(lk.jacobian(q), num, atol=1e-7)


def test_numpy_is_batched_and_agrees_with_casadi(kin):
    lk = kin["LF"]
    qs = _random_q(lk, np.random.default_rng(1), 8)
    batch = lk.fk(qs)
    assert batch.shape == (8, 3) and lk.jacobian(qs).shape == (8, 3, 3)
    qsym = ca.SX.sym("q", 3)
    f = ca.Function("f", [qsym], [lk.fk(qsym), lk.jacobian(qsym)])
    for q, p in zip(qs, batch):
        p_ca, j_ca = f(q)
        np.testing.assert_allclose(np.asarray(p_ca).ravel(), p, atol=1e-12)
        np.testing.assert_allclose(np.asarray(j_ca), lk.jacobian(q), atol=1e-12)


def test_rpy_convention_is_z_y_x():
    r, p, y = 0.3, -0.2, 0.7
    rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
    ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    rz = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
    np.testing.assert_allclose(rpy_to_matrix(np.array([r, p, y])), rz @ ry @ rx, atol=1e-12)


def test_world_fk_and_ik_invert_each_other(kin):
    com, rpy = np.array([0.05, -0.02, 0.22]), np.array([0.05, -0.03, 0.1])
    q = np.array([0.2, 0.3, -1.2])
    p = kin.fk_world("RF", com, rpy, q)
    q2 = kin.ik_world("RF", com, rpy, p, seeds=[q])
    np.testing.assert_allclose(kin.fk_world("RF", com, rpy, q2), p, atol=1e-6)
    # the world Jacobian is the body Jacobian rotated into the world
    h = 1e-6
    num = np.column_stack([(kin.fk_world("RF", com, rpy, q + h * e) - kin.fk_world("RF", com, rpy, q - h * e)) / (2 * h)
                           for e in np.eye(3)])
    np.testing.assert_allclose(kin.jacobian_world("RF", rpy, q), num, atol=1e-7)


def test_out_of_reach_target_raises_with_distance(kin):
    with pytest.raises(KinematicsError, match=r"leg LF: target .* out of reach .* mm away"):
        kin["LF"].ik([2.0, 2.0, 0.0])


def test_closed_form_is_used_for_yaw_pitch_pitch(kin):
    assert all(kin[leg].closed_form for leg in kin.robot.leg_names)


@pytest.mark.parametrize("leg", ["LF", "LM", "LR", "RF", "RM", "RR"])
def test_closed_form_ik_round_trip_and_agrees_with_numeric(kin, leg):
    """Seeded random configurations within the limits: the closed form returns an in-limit posture
    whose FK is the target, the same posture as the numeric fallback seeded nearby, and the branch
    nearest its seed (the configuration itself)."""
    lk = kin[leg]
    rng = np.random.default_rng(11)
    qs = _random_q(lk, rng, 50)
    toes = lk.fk(qs)
    q_cf, ok = lk.ik_batch(toes, seed=qs)
    assert ok.all()
    assert np.all(q_cf >= lk.lower) and np.all(q_cf <= lk.upper)
    np.testing.assert_allclose(lk.fk(q_cf), toes, atol=1e-9)
    np.testing.assert_allclose(q_cf, qs, atol=1e-7)  # the seed's own branch
    for q, toe in zip(qs[:10], toes[:10]):
        q_num, err = lk.ik_numeric(toe, seeds=[q + rng.normal(0, 0.05, lk.n)])
        assert err < 1e-6
        np.testing.assert_allclose(lk.ik(toe, seeds=[q]), q_num, atol=1e-4)


def test_numeric_fallback_matches_closed_form_without_seed(kin):
    lk = kin["RM"]
    rng = np.random.default_rng(5)
    for q in _random_q(lk, rng, 10):
        toe = lk.fk(q)
        q_num, err = lk.ik_numeric(toe)
        assert err < 1e-6 and lk.within_limits(q_num)
        np.testing.assert_allclose(lk.fk(lk.ik(toe, seeds=[q_num])), toe, atol=1e-9)


def test_joint_limits_are_respected_by_ik(kin):
    """A toe reachable only with the knee bent the forbidden way is refused, naming the distance
    left; a toe with one in-limit branch gets exactly that branch."""
    lk = kin["LM"]
    q_bad = np.array([0.0, 0.2, 1.5])  # knee above its +30 deg limit; its mirror branch needs hip pitch > 100 deg
    target = lk.fk(q_bad)
    sols, resid = lk._closed.branches(target[None])
    assert not any(lk.within_limits(s) for s in sols[0][resid[0] == 0])
    with pytest.raises(KinematicsError, match=r"leg LM: target .* out of reach within the joint limits.* mm away"):
        lk.ik(target)
    q_ok = np.array([0.3, 0.2, -1.0])
    np.testing.assert_allclose(lk.ik(lk.fk(q_ok)), q_ok, atol=1e-9)
    q_batch, ok = lk.ik_batch(np.stack([target, lk.fk(q_ok)]))
    assert ok.tolist() == [False, True] and lk.within_limits(q_batch[0])


def test_importing_kinematics_does_not_import_casadi():
    import subprocess
    import sys

    code = ("import sys, numpy as np; from silvia.robot import load_robot; from silvia.kinematics import RobotKinematics; "
            "k = RobotKinematics(load_robot('silvia')); k['LF'].ik(k['LF'].fk(np.array([0.1, 0.2, -1.0]))); "
            "print('casadi' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"
