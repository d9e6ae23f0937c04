"""The robot body behind the emulator: equilibrium, springs, contacts, friction, falls, read-back."""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
import pytest

from silvia.kinematics import RobotKinematics
from silvia.sim import RobotFell, Stance, emulated_robot, emulated_robot_for_plan, emulated_robot_for_scenario
from silvia.sim.legs import LegChains

from .conftest import leg_goals, set_goals, torque_on

K_PAIR = 2 * 8.4 * (850 / 128) / 885 * 4096 / (2 * np.pi)     # N·m/rad: both servos of a joint at P = 850


def _moment_about_com(st) -> np.ndarray:
    return sum(np.cross(st.toes[leg] - st.com, st.forces[leg]) for leg in st.forces)


def _with_mu(surfaces, names, mu):
    return [replace(s, mu=mu) if s.name in names else s for s in surfaces]


def test_leg_chains_match_the_planner_kinematics(scenario):
    robot = scenario.robot
    kin, chains = RobotKinematics(robot), LegChains(robot)
    q = np.random.default_rng(3).uniform(-1.0, 1.0, (len(robot.legs), 3))
    toe, jac = chains.fk_jac(q)
    for li, leg in enumerate(robot.leg_names):
        np.testing.assert_allclose(toe[li], kin[leg].fk(q[li]), atol=1e-12)
        np.testing.assert_allclose(jac[li], kin[leg].jacobian(q[li]), atol=1e-12)
    q_ik, _, _, err = chains.ik(toe, q + 0.05)
    assert np.all(err < 1e-9)
    np.testing.assert_allclose(chains.fk_jac(q_ik)[0], toe, atol=1e-9)


def test_held_in_its_stance_until_torque_is_on(scenario):
    er = emulated_robot_for_scenario(scenario, realtime=False)
    er.advance(0.5)                            # servos at factory defaults: torque off
    st = er.body.state()
    assert st.supported and st.fall is None
    np.testing.assert_allclose(st.com, scenario.initial_com, atol=1e-12)
    for leg, fs in scenario.initial_feet.items():
        np.testing.assert_allclose(st.toes[leg], fs.p, atol=1e-9)
        assert st.modes[leg] == "stick" and np.allclose(st.forces[leg], 0.0)


def test_standing_on_the_ground_balances_gravity(scenario):
    er = emulated_robot_for_scenario(scenario, realtime=False)
    torque_on(er.emulator)
    er.advance(0.2)
    st = er.body.state()
    er.body.assert_standing()
    assert not st.supported
    weight = scenario.robot.mass * scenario.robot.gravity
    np.testing.assert_allclose(st.total_force, [0.0, 0.0, weight], atol=1e-3)
    np.testing.assert_allclose(_moment_about_com(st), 0.0, atol=1e-3)
    assert all(m == "stick" for m in st.modes.values())
    assert all(f[2] > 0.1 * weight for f in st.forces.values())     # every toe carries load
    sag = scenario.initial_com[2] - st.com[2]
    assert 0.002 < sag < 0.05                                         # the springs give way
    assert er.body.stability() > 0
    for leg, fs in scenario.initial_feet.items():                      # stuck toes stay put
        np.testing.assert_allclose(st.toes[leg], fs.p, atol=1e-9)


def test_planned_angles_without_offsets_sag_and_each_joint_obeys_its_spring(plan, servo_map):
    r0 = plan.rounds[0]
    er = emulated_robot_for_plan(plan, realtime=False)
    torque_on(er.emulator)
    goals = {}
    for leg, lr in r0.legs.items():
        goals.update(leg_goals(plan.robot, leg, lr.q))
    set_goals(er.emulator, servo_map, goals)
    er.advance(0.2)
    st = er.body.state()
    er.body.assert_standing()
    assert r0.com[2] - st.com[2] > 0.003                               # planned pose not reached
    for name, goal in goals.items():
        j = servo_map.joint(name)
        raw_goal = np.mean([j.raw_to_rad(k, j.rad_to_raw(k, goal)) for k in range(2)])
        assert st.joint_torque[name] == pytest.approx(K_PAIR * (raw_goal - st.q[name]), abs=1e-9)
    deflection = max(abs(goals[n] - st.q[n]) for n in goals)
    assert deflection > 0.02                                           # rad: springs, not rigid joints


def _wall_stance(plan) -> Stance:
    """The plan's last stance with every toe on its wall."""
    last = plan.rounds[-1]
    feet = {leg: (tuple(lr.p), plan.goal_surfaces[leg]) for leg, lr in last.legs.items()}
    return Stance(tuple(last.com), tuple(last.rpy), feet, {leg: tuple(lr.q) for leg, lr in last.legs.items()})


def test_braced_wall_stance_with_zero_squeeze_slips(plan):
    walls = _with_mu(plan.surfaces, {"left_wall", "right_wall"}, 0.5)
    er = emulated_robot(plan.robot, walls, _wall_stance(plan), realtime=False)
    torque_on(er.emulator)                    # goals = the planned angles: toes touch, no squeeze
    er.advance(0.1)
    fall = er.body.fall
    assert fall is not None and fall.reason == "slip", fall
    assert er.body.state().fall is fall
    with pytest.raises(RobotFell, match="slip"):
        er.body.assert_standing()


def test_goals_pushed_into_the_walls_squeeze_and_hold(plan, servo_map):
    walls = _with_mu(plan.surfaces, {"left_wall", "right_wall"}, 0.5)
    stance = _wall_stance(plan)
    er = emulated_robot(plan.robot, walls, stance, realtime=False)
    kin = RobotKinematics(plan.robot)
    depth = 0.015                              # m into each wall
    goals = {}
    for leg, (p, sname) in stance.feet.items():
        n = np.asarray(next(s for s in walls if s.name == sname).normal)
        q = kin.ik_world(leg, stance.com, stance.rpy, np.asarray(p) - depth * n, seeds=[stance.q[leg]])
        goals.update(leg_goals(plan.robot, leg, q))
    torque_on(er.emulator)
    set_goals(er.emulator, servo_map, goals)
    er.advance(0.2)
    st = er.body.state()
    er.body.assert_standing()
    weight = plan.robot.mass * plan.robot.gravity
    np.testing.assert_allclose(st.total_force, [0.0, 0.0, weight], atol=1e-3)
    np.testing.assert_allclose(_moment_about_com(st), 0.0, atol=1e-3)
    for leg, (p, sname) in stance.feet.items():
        s = next(x for x in walls if x.name == sname)
        f = st.forces[leg]
        fn = f @ np.asarray(s.normal)
        ft = np.linalg.norm(f - fn * np.asarray(s.normal))
        assert fn > 20.0, (leg, f)                                     # N: squeezed
        assert ft <= s.mu * fn * (1 + 1e-6)                            # inside the cone
        assert st.modes[leg] in ("stick", "slip") and st.slip_m[leg] < 0.005


def _lift(er, robot, servo_map, leg, q_seed, p_ground, heights, dt=0.04):
    kin = RobotKinematics(robot)
    for h in heights:
        st = er.body.state()
        q = kin.ik_world(leg, st.com, st.rpy, np.asarray(p_ground) + [0.0, 0.0, h], seeds=[q_seed])
        set_goals(er.emulator, servo_map, leg_goals(robot, leg, q))
        er.advance(dt)
        if er.body.fall is not None:
            return


def test_lifting_legs_until_two_remain_reports_a_tipping_fall(plan, servo_map):
    r0 = plan.rounds[0]
    er = emulated_robot_for_plan(plan, realtime=False)
    torque_on(er.emulator)
    er.advance(0.1)
    lifted = []
    for leg in ("LM", "RM", "LR", "RF"):       # leaves LF and RR: a diagonal, the COM above it
        _lift(er, plan.robot, servo_map, leg, r0.legs[leg].q, r0.legs[leg].p, np.linspace(0.01, 0.08, 8))
        lifted.append(leg)
        if er.body.fall is not None:
            break
        assert er.body.state().modes[leg] == "swing"
    fall = er.body.fall
    assert fall is not None, er.body.state()
    assert fall.reason == "tipping"
    assert len(lifted) >= 3                     # four or five toes held it; three on a line do not
    with pytest.raises(RobotFell):
        er.body.assert_standing()


def test_friction_slip_is_detected_and_the_toe_ends_on_the_cone(scenario):
    ground = _with_mu(scenario.surfaces, {"ground"}, 0.5)   # standing needs |f_t|/f_n ~ 0.56 at the corners
    er = emulated_robot(scenario.robot, ground, Stance.from_scenario(scenario), realtime=False)
    torque_on(er.emulator)
    er.advance(0.02)
    st = er.body.state()
    er.body.assert_standing()
    slipped = [leg for leg, m in st.modes.items() if m == "slip"]
    assert set(slipped) >= {"LF", "LR", "RF", "RR"}
    for leg in slipped:
        assert 1e-4 < st.slip_m[leg] < 0.02
        moved = np.linalg.norm(st.toes[leg] - np.asarray(scenario.initial_feet[leg].p))
        assert moved == pytest.approx(st.slip_m[leg], rel=1e-6)
        f = st.forces[leg]
        assert np.hypot(f[0], f[1]) == pytest.approx(0.5 * f[2], rel=1e-4)   # on the cone
        moved_t = (st.toes[leg] - np.asarray(scenario.initial_feet[leg].p))[:2]
        cos = float(f[:2] @ moved_t) / (np.linalg.norm(f[:2]) * np.linalg.norm(moved_t))
        assert cos < -0.999, (leg, cos)              # Coulomb: its friction opposes the slip it made
    er.advance(0.2)
    st2 = er.body.state()
    assert all(m == "stick" for m in st2.modes.values())                       # it settled
    assert all(st2.slip_m[leg] - st.slip_m[leg] < 1e-5 for leg in st.slip_m)      # m: at most a refinement


def test_a_dragged_toe_slides_against_its_friction_and_a_long_slip_is_a_fall(scenario, servo_map):
    """LF's goal moves 4.5 mm per step along the ground (x, y and a little down) on ground of
    mu = 0.8: the loaded toe slides after its goal, and in every step its friction opposes the slip
    it made in that step (cos < -0.999: Coulomb is solved with the body, not re-aimed; the old
    re-aimed slide was up to 11 degrees off in the step it began, and with the friction held at the
    direction the slide began with the slip turned 13 degrees away by the fourth step: the leg's
    stiffness is anisotropic). Past the 20 mm slip limit the body reports a slip fall of LF: a
    real slip of a loaded toe is a fall."""
    ground = _with_mu(scenario.surfaces, {"ground"}, 0.8)
    er = emulated_robot(scenario.robot, ground, Stance.from_scenario(scenario), realtime=False)
    torque_on(er.emulator)
    er.advance(0.1)
    kin = RobotKinematics(scenario.robot)
    st = er.body.state()
    p0 = np.asarray(st.toes["LF"])
    q0 = [st.q[j.name] for j in scenario.robot.leg("LF").joints]
    slides = 0
    for k in range(1, 10):
        before = np.asarray(st.toes["LF"])
        q = kin.ik_world("LF", st.com, st.rpy, p0 + k * np.array([0.004, 0.002, -0.0005]), seeds=[q0])
        set_goals(er.emulator, servo_map, leg_goals(scenario.robot, "LF", q))
        er.advance(0.02)
        st = er.body.state()
        if st.fall is not None:
            break
        d, f = (np.asarray(st.toes["LF"]) - before)[:2], st.forces["LF"][:2]
        if np.linalg.norm(d) > 1e-4:
            slides += 1
            assert st.modes["LF"] == "slip"
            assert float(f @ d) / (np.linalg.norm(f) * np.linalg.norm(d)) < -0.999, k
    assert slides >= 2
    assert st.fall is not None and st.fall.reason == "slip" and st.fall.legs == ("LF",), st.fall


def test_a_toe_unloaded_while_pulled_sideways_lets_go_instead_of_being_dragged(plan, servo_map):
    """Unloading LM with its goal rising 0.3 mm and moving 1.5 mm sideways per step: a pressed toe
    may slip a little, but once its leg pulls it off the surface it leaves it; it is not dragged
    along behind the goal (that dragged the wall toes of wall-to-ground past the slip limit).
    Measured: it leaves in the 4th step, having moved 4.9 mm on the ground, all of it at under
    1 N (its tangential spring letting go as the load went), none of it loaded."""
    r0 = plan.rounds[0]
    er = emulated_robot_for_plan(plan, realtime=False)
    torque_on(er.emulator)
    er.advance(0.1)
    kin = RobotKinematics(plan.robot)
    p0 = np.asarray(r0.legs["LM"].p)
    t0 = np.asarray(er.body.state().toes["LM"])
    slid = moved = 0.0
    for k in range(1, 41):
        st = er.body.state()
        q = kin.ik_world("LM", st.com, st.rpy, p0 + [0.0015 * k, 0.0, 0.0003 * k], seeds=[r0.legs["LM"].q])
        set_goals(er.emulator, servo_map, leg_goals(plan.robot, "LM", q))
        er.advance(0.02)
        er.body.assert_standing()
        st = er.body.state()
        if st.modes["LM"] == "swing":
            break
        slid, moved = st.slip_m["LM"], float(np.linalg.norm(np.asarray(st.toes["LM"]) - t0))
    assert st.modes["LM"] == "swing", st
    assert k <= 10 and moved < 0.006            # m: it let go, it was not dragged behind the goal (60 mm)
    assert slid < 0.001                         # m: of which (almost) nothing while it pressed on


def test_swing_toe_reaching_the_ground_becomes_a_contact(scenario, servo_map):
    robot = scenario.robot
    kin = RobotKinematics(robot)
    base = Stance.from_scenario(scenario)
    p_lm = np.asarray(base.feet["LM"][0])
    q_air = kin.ik_world("LM", base.com, base.rpy, p_lm + [0.0, 0.0, 0.03])
    feet = dict(base.feet)
    feet["LM"] = (tuple(p_lm + [0.0, 0.0, 0.03]), None)
    er = emulated_robot(robot, scenario.surfaces, Stance(base.com, base.rpy, feet, {"LM": tuple(q_air)}),
                        realtime=False)
    torque_on(er.emulator)
    er.advance(0.2)
    assert er.body.state().modes["LM"] == "swing"
    st = er.body.state()
    q_down = kin.ik_world("LM", st.com, st.rpy, p_lm - [0.0, 0.0, 0.01], seeds=[q_air])
    set_goals(er.emulator, servo_map, leg_goals(robot, "LM", q_down))
    er.advance(0.5)
    st = er.body.state()
    er.body.assert_standing()
    assert st.modes["LM"] == "stick" and st.surfaces["LM"] == "ground"
    assert st.forces["LM"][2] > 5.0
    assert abs(st.toes["LM"][2]) < 1e-9                                        # on, not in, the ground


def test_sdk_reads_the_body_through_the_pty(scenario, servo_map):
    from drivers.dynamixel.sdk_bus import DynamixelSdkBus
    from drivers.joints import JointBus

    with emulated_robot_for_scenario(scenario, realtime=False) as er:
        with DynamixelSdkBus(er.port, 1_000_000, num_retry=1) as bus:
            joints = JointBus(bus, servo_map)
            joints.bring_up()
            joints.enable_torque()
            er.advance(0.3)
            frame = joints.read_telemetry()
        st = er.body.state()
        er.body.assert_standing()
        assert not st.supported
        for name in servo_map.joint_names:
            t = frame[name]
            assert t.position_rad == pytest.approx(st.q[name], abs=1.5 * 2 * np.pi / 4096), name
            # current is reported in 3.36 mA steps per servo: 2 × 0.5 × 3.36 mA × 1.615 N·m/A
            assert t.torque_nm == pytest.approx(st.joint_torque[name], abs=0.006), name
            assert t.healthy and not t.fighting
        assert max(abs(frame[n].torque_nm) for n in servo_map.joint_names) > 2.0    # N·m: loaded
        # the load heats the servos: the hottest one carries the largest current
        er.advance(120.0)
        temps = {sid: er.emulator.servo(sid).temperature_c for sid in er.emulator.servo_ids}
        currents = {sid: abs(er.emulator.servo(sid).current_a) for sid in er.emulator.servo_ids}
        assert max(temps, key=temps.get) == max(currents, key=currents.get)
        assert max(temps.values()) > min(temps.values()) + 1.0


def test_calibration_stand_blocks_the_leg_so_a_goal_step_loads_the_spring(scenario, servo_map):
    soft = 0.8 * K_PAIR / 2                   # hidden truth 20 % below nominal on LF_hip_pitch's servos
    er = emulated_robot_for_scenario(scenario, realtime=False, body_fixed=True,
                                     overrides={3: {"stiffness_nm_per_rad": soft}, 4: {"stiffness_nm_per_rad": soft}})
    torque_on(er.emulator)
    er.advance(0.1)
    before = er.body.state()
    step = -0.05                               # rad: the hip pushes the toe down into the ground
    set_goals(er.emulator, servo_map, {"LF_hip_pitch": before.q["LF_hip_pitch"] + step})
    er.advance(0.2)
    st = er.body.state()
    assert st.supported and st.fall is None
    np.testing.assert_allclose(st.com, before.com, atol=1e-12)
    assert st.slip_m["LF"] == before.slip_m["LF"]               # pressed down, it does not slide
    for name in ("LF_hip_yaw", "LF_hip_pitch", "LF_knee"):                   # the leg is blocked
        assert st.q[name] == pytest.approx(before.q[name], abs=1e-9)
    assert st.joint_torque["LF_hip_pitch"] == pytest.approx(2 * soft * step, rel=0.03)
    assert st.modes["LF"] == "stick" and st.forces["LF"][2] > 5.0
    shaft = er.emulator.shaft("LF_hip_pitch")
    assert shaft.external_torque_nm == pytest.approx(-st.joint_torque["LF_hip_pitch"])
    measured = sum(s.params.direction * s.current_a for s in shaft.servos) * 1.615
    assert measured == pytest.approx(st.joint_torque["LF_hip_pitch"], rel=1e-9)   # what calibration reads


def test_realtime_clock_moves_servos_and_body(scenario, servo_map):
    from drivers.dynamixel.sdk_bus import DynamixelSdkBus
    from drivers.joints import JointBus

    with emulated_robot_for_scenario(scenario, realtime=True) as er:
        with DynamixelSdkBus(er.port, 1_000_000, num_retry=1) as bus:
            joints = JointBus(bus, servo_map)
            joints.bring_up()
            joints.enable_torque()
            t0 = er.body.state().time_s
            deadline = time.monotonic() + 20.0
            while er.body.state().time_s < t0 + 0.5 and time.monotonic() < deadline:
                time.sleep(0.05)
            st = er.body.state()
            frame = joints.read_telemetry()
    assert st.time_s >= t0 + 0.5
    assert st.fall is None and not st.supported
    weight = scenario.robot.mass * scenario.robot.gravity
    np.testing.assert_allclose(st.total_force, [0.0, 0.0, weight], atol=1e-3)
    assert frame["LF_hip_pitch"].position_rad == pytest.approx(st.q["LF_hip_pitch"], abs=0.01)


def test_a_stance_out_of_reach_or_on_an_unknown_surface_is_refused(scenario):
    base = Stance.from_scenario(scenario)
    feet = dict(base.feet)
    feet["LF"] = ((1.5, 1.5, 0.0), "ground")
    with pytest.raises(ValueError, match="LF.*out of reach"):
        emulated_robot(scenario.robot, scenario.surfaces, Stance(base.com, base.rpy, feet), realtime=False)
    feet = dict(base.feet)
    feet["LF"] = (base.feet["LF"][0], "ceiling")
    with pytest.raises(ValueError, match="unknown surface 'ceiling'"):
        emulated_robot(scenario.robot, scenario.surfaces, Stance(base.com, base.rpy, feet), realtime=False)


def test_joint_offsets_for_the_planned_forces_reproduce_every_planned_round(plan, servo_map):
    """With each joint's goal offset by its planned torque over its true stiffness,
    q_goal = q - (J_wᵀ f)/k, the planned pose and forces are an equilibrium of the body: it must
    settle there, stable, in every round (the simulation and the planner agree on the physics)."""
    kin = RobotKinematics(plan.robot)
    for rnd in plan.rounds:
        er = emulated_robot_for_plan(plan, rnd.index, realtime=False)
        torque_on(er.emulator)
        goals = {}
        for leg, lr in rnd.legs.items():
            tau = -kin.jacobian_world(leg, rnd.rpy, lr.q).T @ lr.f
            goals.update(leg_goals(plan.robot, leg, lr.q + tau / K_PAIR))
        set_goals(er.emulator, servo_map, goals)
        er.advance(0.2)
        st = er.body.state()
        er.body.assert_standing()
        np.testing.assert_allclose(st.com, rnd.com, atol=5e-4)                  # m
        np.testing.assert_allclose(st.rpy, rnd.rpy, atol=5e-3)                  # rad
        for leg, lr in rnd.legs.items():
            np.testing.assert_allclose(st.forces[leg], lr.f, atol=1.0, err_msg=f"round {rnd.index} {leg}")  # N
        assert er.body.stability() > 0


def test_a_nearly_stretched_stance_leg_still_finds_its_equilibrium():
    """LR's toe 0.6 m behind the body (knee at -14 deg, sigma_min(J) 25 mm, what ground-walk-tripod
    1-1-2-2's round-4 transfer does to it): the leg is stiff along its axis (k/sigma^2 ~ 1e5 N/m),
    so the IK tolerance times that stiffness bounds how close Newton gets to equilibrium. With the
    old 1e-9 m tolerance that floor sat at the force tolerance and a small goal step was reported as
    a "no equilibrium" fall; the body must simply stand on its springs."""
    from drivers.servo_map import parse_servo_map
    from silvia.scenario import load_scenario

    sc = load_scenario("ground-walk-tripod")
    sm = parse_servo_map(sc.robot.data["servos"])
    feet = {"LF": ((0.3, 0.46, 0.0), "ground"), "LM": ((0.3, 0.49, 0.0), "ground"), "LR": ((-0.3, 0.46, 0.0), "ground"),
            "RF": ((0.6, -0.46, 0.0), "ground"), "RM": ((0.3, -0.49, 0.0), "ground"), "RR": ((0.0, -0.46, 0.0), "ground")}
    for amp in (0.01, 0.02):   # rad: a goal step on every joint (both fell at 1e-9 m)
        er = emulated_robot(sc.robot, sc.surfaces, Stance((0.3, 0.0, 0.21), (0.0, 0.0, 0.0), feet), realtime=False)
        q_lr = np.array([er.emulator.shaft(j.name).angle_rad for j in sc.robot.leg("LR").joints])
        assert np.degrees(q_lr[2]) > -20.0                                  # nearly stretched
        torque_on(er.emulator)
        q0 = {n: er.emulator.shaft(n).angle_rad for n in sm.joint_names}
        set_goals(er.emulator, sm, {n: q + amp * np.sin(i) for i, (n, q) in enumerate(q0.items())})
        er.advance(0.3)
        er.body.assert_standing()
        st = er.body.state()
        np.testing.assert_allclose(st.total_force, [0.0, 0.0, sc.robot.mass * sc.robot.gravity], atol=1e-3)
