"""Round trajectories: equilibrium and limits at every sample, timing limits, the sampling
contract, retreat, and refusals before motion."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from silvia.execution import PlanRejected, build_round_trajectories, settle_trajectory
from silvia.kinematics import RobotKinematics

DT = 1e-3


def _dense(tr, dt=DT):
    ts = np.arange(0.0, tr.duration_s + dt / 2, dt)
    return ts, [tr.sample(t) for t in ts]


@pytest.fixture(scope="module")
def kin(robot):
    return RobotKinematics(robot)


def test_phases_of_the_tripod_plan(wall_trajectories, wall_plan):
    assert [t.round for t in wall_trajectories] == [1, 2]
    for tr in wall_trajectories:
        names = [p.name for p in tr.phases]
        assert names == ["transfer", "lift", "carry", "place", "press"]
        assert tr.phases[0].t_start == 0.0 and tr.phases[-1].t_end == pytest.approx(tr.duration_s)
        for a, b in zip(tr.phases, tr.phases[1:]):
            assert a.t_end == pytest.approx(b.t_start) and a.t_end > a.t_start
        assert all(len(p.why_safe) > 40 for p in tr.phases)


def test_every_sample_is_in_equilibrium_within_limits_with_toes_in_place(wall_trajectories, wall_plan, robot,
                                                                          stiffness, kin):
    """Independent re-check on a dense resampling with the verifier's kinematics."""
    prm = wall_plan.parameters
    tau_lim = prm.tau_max / prm.s_tau
    lower = np.concatenate([leg.lower for leg in robot.legs])
    upper = np.concatenate([leg.upper for leg in robot.legs])
    mg = robot.weight
    for tr in wall_trajectories:
        prev = wall_plan.rounds[tr.round - 1]
        cur = wall_plan.rounds[tr.round]
        for s in _dense(tr, 0.01)[1]:
            for q in (s.expected_rad, s.goal_rad):
                assert np.all(q >= lower - 1e-6) and np.all(q <= upper + 1e-6)
            ftot = np.array([0.0, 0.0, -mg])
            mom = np.zeros(3)
            for n, leg in enumerate(robot.leg_names):
                sl = slice(3 * n, 3 * n + 3)
                toe = kin.fk_world(leg, s.com, s.rpy, s.expected_rad[sl])
                f = s.expected_forces[leg]
                ftot += f
                mom += np.cross(toe - s.com, f)
                moving = cur.legs[leg].state == "swing" and np.linalg.norm(cur.legs[leg].p - prev.legs[leg].p) > 1e-4
                if s.phase == "transfer" or not moving:
                    assert np.linalg.norm(toe - prev.legs[leg].p) < 1e-5, (tr.round, s.t, leg)
                elif s.phase == "press":        # placed, pressing on its surface: on its planned point
                    assert np.linalg.norm(toe - cur.legs[leg].p) < 1e-5, (tr.round, s.t, leg)
                else:
                    assert np.linalg.norm(f) == 0.0
                    assert all(float(srf.distance(toe)) > -1e-4 for srf in wall_plan.surfaces)
                if np.any(f):
                    srf = next(x for x in wall_plan.surfaces if abs(float(x.distance(toe))) < 1e-4)
                    fc = srf.rotation.T @ f
                    assert fc[2] > 0 and np.hypot(fc[0], fc[1]) <= srf.mu / prm.s_mu * fc[2] + 1e-3
                    jw = kin.jacobian_world(leg, s.rpy, s.expected_rad[sl])
                    tau = jw.T @ f
                    assert np.abs(tau).max() <= tau_lim + 1e-3
                    # the goal is the VJM goal of this very posture and force
                    assert np.allclose(stiffness.k[sl] * (s.goal_rad[sl] - s.expected_rad[sl]), -tau, atol=0.05)
                else:
                    assert np.allclose(s.goal_rad[sl], s.expected_rad[sl])
            assert np.linalg.norm(ftot) < 0.5 and np.linalg.norm(mom) < 0.5, (tr.round, s.t, s.phase)


def test_rounds_start_and_end_at_the_planned_postures(wall_trajectories, wall_plan, kin, robot):
    """A placed toe too (its press is a force: its goal, not its posture, goes into the surface)."""
    for tr in wall_trajectories:
        for s, r, j in ((tr.sample(0.0), wall_plan.rounds[tr.round - 1], tr.round - 1),
                        (tr.sample(tr.duration_s), wall_plan.rounds[tr.round], tr.round)):
            for n, leg in enumerate(robot.leg_names):
                toe = kin.fk_world(leg, r.com, r.rpy, s.expected_rad[3 * n:3 * n + 3])
                assert np.linalg.norm(toe - r.legs[leg].p) < 1e-5, (j, leg)
    a, b = wall_trajectories
    end, start = a.sample(a.duration_s), b.sample(0.0)
    assert np.allclose(end.goal_rad, start.goal_rad, atol=1e-9) and np.allclose(end.expected_rad, start.expected_rad, atol=1e-9)


def test_velocity_and_acceleration_limits_on_a_dense_resampling(wall_trajectories, robot):
    vmax, amax = robot.motion.joint_velocity_rad_s, robot.motion.joint_acceleration_rad_s2
    for tr in wall_trajectories + [tr.reverse(tr.duration_s * 0.6) for tr in wall_trajectories]:
        ts, ss = _dense(tr)
        for key in ("goal_rad", "expected_rad"):
            q = np.array([getattr(s, key) for s in ss])
            v = np.diff(q, axis=0) / DT
            a = np.diff(q, 2, axis=0) / DT ** 2
            assert np.abs(v).max() <= vmax * 1.001, (tr, key, np.abs(v).max())
            assert np.abs(a).max() <= amax * 1.01, (tr, key, np.abs(a).max())
            assert np.abs(v).max() > 0.5 * vmax  # time-scaled to the limit, not just slow


def test_zero_velocity_at_phase_ends(wall_trajectories):
    eps = 1e-4
    for tr in wall_trajectories:
        for p in tr.phases:
            for t in (p.t_start, p.t_end):
                for a, b in ((t - eps, t), (t, t + eps)):
                    if a < 0 or b > tr.duration_s:
                        continue
                    v = (tr.sample(b).goal_rad - tr.sample(a).goal_rad) / eps
                    assert np.abs(v).max() < 1e-3, (tr.round, p.name, t)
            mid = 0.5 * (p.t_start + p.t_end)
            v_mid = (tr.sample(mid + eps).goal_rad - tr.sample(mid).goal_rad) / eps
            assert np.abs(v_mid).max() > 0.05  # the test can fail: joints do move mid-phase


# sampling contract ------------------------------------------------------------------------------

def test_sample_before_start_is_the_start_state(wall_trajectories):
    tr = wall_trajectories[0]
    s, s0 = tr.sample(-0.5), tr.sample(0.0)
    assert s.t == -0.5 and s.progress == 0.0 and s.phase_progress == 0.0 and s.phase == "transfer"
    assert np.array_equal(s.goal_rad, s0.goal_rad) and np.array_equal(s.expected_rad, s0.expected_rad)


def test_sample_at_a_phase_boundary_belongs_to_the_later_phase(wall_trajectories):
    tr = wall_trajectories[0]
    b = tr.phases[1].t_start
    s = tr.sample(b)
    assert s.phase == tr.phases[1].name and s.phase_progress == pytest.approx(0.0, abs=1e-12)
    before = tr.sample(np.nextafter(b, 0.0))
    assert before.phase == tr.phases[0].name and before.phase_progress == pytest.approx(1.0)
    assert np.allclose(before.goal_rad, s.goal_rad, atol=1e-9)


def test_sample_between_points_interpolates_smoothly(wall_trajectories):
    tr = wall_trajectories[0]
    p = tr.phases[2]  # carry
    t = p.t_start + 0.37 * (p.t_end - p.t_start)
    s = tr.sample(t)
    assert s.phase == "carry" and s.phase_progress == pytest.approx(0.37)
    assert s.progress == pytest.approx(t / tr.duration_s)
    lo, hi = tr.sample(t - 1e-3), tr.sample(t + 1e-3)
    assert np.abs(s.goal_rad - 0.5 * (lo.goal_rad + hi.goal_rad)).max() < 1e-5
    assert not np.allclose(lo.goal_rad, hi.goal_rad)
    assert s.goal_rad.shape == (18,) and s.expected_rad.shape == (18,) and set(s.expected_forces) == set(tr.leg_names)


def test_sample_after_end_holds_the_end_state(wall_trajectories):
    tr = wall_trajectories[-1]
    s, s1 = tr.sample(tr.duration_s + 3.0), tr.sample(tr.duration_s)
    assert s.progress == 1.0 and s.phase_progress == 1.0 and s.phase == tr.phases[-1].name
    assert np.array_equal(s.goal_rad, s1.goal_rad)
    with pytest.raises(ValueError, match="finite"):
        tr.sample(float("nan"))


# retreat ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("fraction", [0.1, 0.55, 1.0])
def test_reverse_retraces_to_the_start_posture(wall_trajectories, fraction):
    tr = wall_trajectories[1]
    until = fraction * tr.duration_s
    back = tr.reverse(until)
    start, here = back.sample(0.0), tr.sample(until)
    assert np.allclose(start.goal_rad, here.goal_rad, atol=1e-9)
    end, origin = back.sample(back.duration_s), tr.sample(0.0)
    assert np.allclose(end.goal_rad, origin.goal_rad, atol=1e-9)
    assert np.allclose(end.expected_rad, origin.expected_rad, atol=1e-9)
    for leg in tr.leg_names:
        assert np.allclose(end.expected_forces[leg], origin.expected_forces[leg])
    eps = 1e-4  # starts at rest even when interrupted mid-phase
    assert np.abs(back.sample(eps).goal_rad - start.goal_rad).max() / eps < 1e-3
    assert all(p.name.startswith("retreat ") for p in back.phases)
    assert back.duration_s <= until * 1.6 + 0.2


def test_reverse_at_zero_holds(wall_trajectories):
    tr = wall_trajectories[0]
    back = tr.reverse(0.0)
    assert np.allclose(back.sample(back.duration_s).goal_rad, tr.sample(0.0).goal_rad)


# settle and refusals ------------------------------------------------------------------------------

def test_settle_from_the_adopted_posture_to_the_round0_goals(wall_plan, stiffness, robot, servo_map, wall_trajectories):
    q0 = np.concatenate([wall_plan.rounds[0].legs[leg].q for leg in robot.leg_names])
    present = q0 + 0.03
    st = settle_trajectory(present, wall_plan, stiffness, robot, servo_map)
    assert st.round == 0 and [p.name for p in st.phases] == ["settle"]
    assert np.allclose(st.sample(0.0).goal_rad, present)
    assert np.allclose(st.sample(st.duration_s).goal_rad, wall_trajectories[0].sample(0.0).goal_rad, atol=1e-9)
    with pytest.raises(PlanRejected, match="LF_knee is 28.6 deg"):
        far = q0.copy()
        far[2] += 0.5
        settle_trajectory(far, wall_plan, stiffness, robot, servo_map)


def test_unreachable_swing_clearance_is_refused_naming_the_phase(wall_plan, stiffness, robot, servo_map):
    high = dataclasses.replace(robot, motion=dataclasses.replace(robot.motion, swing_clearance_m=0.45))
    with pytest.raises(PlanRejected) as ei:
        build_round_trajectories(wall_plan, stiffness, high, servo_map)
    assert any(r.startswith("round 1 phase '") and "out of reach" in r for r in ei.value.reasons)


def test_a_saturating_servo_is_refused_with_phase_and_time(wall_plan, stiffness, robot, servo_map):
    weak = dataclasses.replace(stiffness, saturation_torque_nm=stiffness.saturation_torque_nm * 0.5)
    with pytest.raises(PlanRejected) as ei:
        build_round_trajectories(wall_plan, weak, robot, servo_map)
    assert any("phase 'transfer', t = " in r and "saturates" in r for r in ei.value.reasons)


@pytest.mark.parametrize("fraction", [0.0, 0.3, 0.8])
def test_resume_continues_from_rest_to_the_end(wall_trajectories, fraction, robot):
    tr = wall_trajectories[0]
    t = fraction * tr.duration_s
    rest = tr.resume(t)
    assert np.allclose(rest.sample(0.0).goal_rad, tr.sample(t).goal_rad, atol=1e-9)
    assert np.allclose(rest.sample(rest.duration_s).goal_rad, tr.sample(tr.duration_s).goal_rad, atol=1e-9)
    eps = 1e-4
    assert np.abs(rest.sample(eps).goal_rad - rest.sample(0.0).goal_rad).max() / eps < 1e-3
    ts, ss = _dense(rest)
    v = np.diff(np.array([s.goal_rad for s in ss]), axis=0) / DT
    assert np.abs(v).max() <= robot.motion.joint_velocity_rad_s * 1.001
    if fraction == 0.0:
        assert [p.name for p in rest.phases] == [p.name for p in tr.phases]


def test_spread_after_the_last_round_loads_every_contacting_leg(wall_plan, stiffness, robot, servo_map,
                                                                wall_trajectories, kin, run_options):
    from silvia.execution import spread_trajectory

    sp = spread_trajectory(wall_plan, stiffness, robot, servo_map, run_options)
    last = wall_plan.rounds[-1]
    start, end = sp.sample(0.0), sp.sample(sp.duration_s)
    assert np.allclose(start.goal_rad, wall_trajectories[-1].sample(1e9).goal_rad, atol=1e-9)
    assert all(np.linalg.norm(end.expected_forces[leg]) > 5.0 for leg in robot.leg_names)
    total = sum(end.expected_forces.values())
    assert np.allclose(total, [0.0, 0.0, robot.weight], atol=1e-6)
    moment = sum(np.cross(last.legs[leg].p - last.com, end.expected_forces[leg]) for leg in robot.leg_names)
    assert np.allclose(moment, 0.0, atol=1e-6)

    def peak(s):
        return max(np.abs(kin.jacobian_world(leg, s.rpy, s.expected_rad[3 * n:3 * n + 3]).T @ s.expected_forces[leg]).max()
                   for n, leg in enumerate(robot.leg_names))

    assert peak(end) < 0.6 * peak(start)  # the braced robot is far from its torque limits afterwards
    prm = wall_plan.parameters
    for s in _dense(sp, 0.01)[1]:
        assert peak(s) <= prm.tau_max / prm.s_tau + 1e-3
        assert np.allclose(s.expected_rad, start.expected_rad, atol=1e-9)   # the posture holds, only the goals move


def test_a_robot_without_motion_limits_is_told_what_to_add(wall_plan, stiffness, robot, servo_map):
    from silvia.errors import ConfigError

    bare = dataclasses.replace(robot, motion=None)
    with pytest.raises(ConfigError, match="no 'motion:' section.*joint_velocity_rad_s"):
        build_round_trajectories(wall_plan, stiffness, bare, servo_map)


def test_any_abort_time_gives_continuous_bounded_retreat_and_resume(wall_trajectories, robot):
    """Property: for any abort time, retreat and resume start where the robot holds, end where
    they must, and never move a goal faster than the velocity limit (hypothesis picks the times)."""
    from hypothesis import given, settings
    from hypothesis import strategies as st

    vmax = robot.motion.joint_velocity_rad_s

    @settings(max_examples=25, deadline=None)
    @given(k=st.integers(0, len(wall_trajectories) - 1), frac=st.floats(0.0, 1.0), probe=st.floats(-0.1, 1.1))
    def check(k, frac, probe):
        tr = wall_trajectories[k]
        t = frac * tr.duration_s
        held = tr.sample(t).goal_rad
        for other, end in ((tr.reverse(t), tr.sample(0.0).goal_rad), (tr.resume(t), tr.sample(tr.duration_s).goal_rad)):
            assert np.allclose(other.sample(0.0).goal_rad, held, atol=1e-9)
            assert np.allclose(other.sample(other.duration_s).goal_rad, end, atol=1e-9)
            tp = probe * other.duration_s
            dq = np.abs(other.sample(tp + 1e-3).goal_rad - other.sample(tp).goal_rad)
            assert dq.max() <= vmax * 1e-3 * 1.001
            s = other.sample(tp)
            assert 0.0 <= s.progress <= 1.0 and 0.0 <= s.phase_progress <= 1.0

    check()


def test_the_spread_starts_where_the_last_round_ends_when_the_plan_flips_a_knee(wall_plan, stiffness, robot,
                                                                                 servo_map):
    """The round trajectories keep each leg on its IK branch from round 0; a plan whose last round has a
    leg's knee on the other branch (the planner may flip one: the incline plan's LR did) must not make
    the spread start with a jump of the whole knee (it tipped the emulated robot)."""
    from silvia.execution import spread_trajectory

    leg = "LM"    # its braced knee (-1.40 rad) gets a mirror branch once the knee may bend both ways
    robot = dataclasses.replace(robot, legs=tuple(
        dataclasses.replace(lg, joints=(*lg.joints[:2], dataclasses.replace(lg.joints[2], limits=(-2.6, 2.6))))
        if lg.name == leg else lg for lg in robot.legs))
    last = wall_plan.rounds[-1]
    lr = last.legs[leg]
    flipped = RobotKinematics(robot).ik_world(leg, last.com, last.rpy, lr.p, seeds=[np.asarray(lr.q) * [1.0, 1.0, -1.0]])
    assert abs(flipped[2] - lr.q[2]) > 0.3                        # really the other branch, same toe
    legs = {**last.legs, leg: dataclasses.replace(lr, q=flipped)}
    rounds = [*wall_plan.rounds[:-1], dataclasses.replace(last, legs=legs)]
    plan = dataclasses.replace(wall_plan, rounds=rounds)
    trajectories = build_round_trajectories(plan, stiffness, robot, servo_map)
    end = trajectories[-1].sample(trajectories[-1].duration_s).expected_rad
    sp = spread_trajectory(plan, stiffness, robot, servo_map, start_rad=end)
    assert np.abs(sp.sample(0.0).expected_rad - end).max() < 1e-6
    try:                                                          # seeded from the plan's angles: the jump
        seeded_from_plan = spread_trajectory(plan, stiffness, robot, servo_map).sample(0.0).expected_rad
    except PlanRejected:
        return
    assert np.abs(seeded_from_plan - end).max() > 0.3
