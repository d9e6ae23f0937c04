"""The body's slide model (docs/sim.md, "Friction"): Coulomb's law as one equation per free toe,
solved with the body. At every solved step, every stance toe pressed on by at least
release_force_n obeys: |f_t| <= mu f_n; a toe that moved in the step has |f_t| = mu f_n with f_t
opposite its slip; a toe reported as sticking did not move. Small, deterministic stances."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from silvia.kinematics import RobotKinematics
from silvia.scenario import Surface
from silvia.sim import Stance, emulated_robot, emulated_robot_for_scenario

from .conftest import leg_goals, set_goals, torque_on


def _check_coulomb(before, st, surfaces, release_n: float = 1.0) -> dict[str, float]:
    """Assert Coulomb's law for every stance toe of ``st`` (moved since ``before``); returns each
    loaded toe's slide in the step [m]."""
    slides = {}
    for leg in st.stance_legs:
        s = surfaces[st.surfaces[leg]]
        n = np.asarray(s.normal)
        f = np.asarray(st.forces[leg])
        fn = float(f @ n)
        ft = f - fn * n
        d = np.asarray(st.toes[leg]) - np.asarray(before.toes[leg])
        if before.modes[leg] == "swing" or fn < release_n:
            continue
        assert np.linalg.norm(ft) <= s.mu * fn * (1 + 1e-5), (leg, f)          # inside the cone
        moved = float(np.linalg.norm(d))
        if st.modes[leg] == "stick":
            assert moved < 1e-9, (leg, moved)                                   # sticking: not moved
        elif moved > 1e-6:
            assert np.linalg.norm(ft) >= s.mu * fn * (1 - 1e-3), (leg, f)       # on the cone
            cos = float(ft @ d) / (np.linalg.norm(ft) * moved)
            assert cos < -0.999, (leg, cos)                                     # opposing the slip
        slides[leg] = moved
    return slides


def test_an_unloading_toe_on_an_incline_slides_down_only_as_friction_allows_then_lifts_off(scenario, servo_map):
    """LF on a 15 degree slope (mu 1) whose downhill points under the body, where the leg's force
    sits near the cone; its goal then rises 0.4 mm per step. While loaded it slides only on its
    cone, against its friction, and every millimetre it moves is recorded in slip_m; as its load
    goes it lifts off (swing) with no fall. (The slide model before: LF "stuck" while it moved
    11 mm in one step with its friction along the slip, none of it in slip_m.)"""
    a = math.radians(15.0)
    p = np.asarray(scenario.initial_feet["LF"].p, dtype=float)
    slope = Surface("slope", tuple(p), (0.0, math.sin(a), math.cos(a)), 1.0)
    base = Stance.from_scenario(scenario)
    stance = Stance(base.com, base.rpy, {**base.feet, "LF": (tuple(p), "slope")}, base.q)
    surfaces = {s.name: s for s in (*scenario.surfaces, slope)}
    er = emulated_robot(scenario.robot, list(surfaces.values()), stance, realtime=False)
    torque_on(er.emulator)
    er.advance(0.1)
    kin = RobotKinematics(scenario.robot)
    st = er.body.state()
    t0 = np.asarray(st.toes["LF"])
    q0 = [st.q[j.name] for j in scenario.robot.leg("LF").joints]
    loaded_path = 0.0
    for k in range(1, 30):
        before = st
        q = kin.ik_world("LF", st.com, st.rpy, t0 + [0.0, 0.0, 0.0004 * k], seeds=[q0])
        set_goals(er.emulator, servo_map, leg_goals(scenario.robot, "LF", q))
        er.advance(0.02)
        er.body.assert_standing()
        st = er.body.state()
        loaded_path += _check_coulomb(before, st, surfaces).get("LF", 0.0)
        if st.modes["LF"] == "swing":
            break
    assert st.modes["LF"] == "swing"                       # it lifted off
    assert before.slip_m["LF"] == np.float64(loaded_path) or abs(before.slip_m["LF"] - loaded_path) < 1e-9
    assert 1e-4 < loaded_path < 0.002                      # m: it did slide on its cone, a little


def test_a_wall_toe_pulled_off_the_wall_lets_go_without_being_dragged(plan, servo_map):
    """Braced between the walls (goals 15 mm in), LM's goal then moves 1 mm per step off its wall
    and 0.5 mm down: while pressed it obeys Coulomb, then it leaves the wall (swing); the body stands
    on the other five and LM's recorded slide stays under a millimetre."""
    r0 = plan.rounds[0]
    surfaces = {s.name: s for s in plan.surfaces}
    feet = {leg: (lr.p, lr.surface) for leg, lr in r0.legs.items()}
    stance = Stance(r0.com, r0.rpy, feet, {leg: lr.q for leg, lr in r0.legs.items()})
    er = emulated_robot(plan.robot, plan.surfaces, stance, realtime=False)
    kin = RobotKinematics(plan.robot)
    goals = {}
    for leg, (p, sname) in feet.items():
        n = np.asarray(surfaces[sname].normal)
        goals.update(leg_goals(plan.robot, leg, kin.ik_world(leg, r0.com, r0.rpy, np.asarray(p) - 0.015 * n,
                                                             seeds=[stance.q[leg]])))
    torque_on(er.emulator)
    set_goals(er.emulator, servo_map, goals)
    er.advance(0.2)
    er.body.assert_standing()
    st = er.body.state()
    n = np.asarray(surfaces[feet["LM"][1]].normal)
    p = np.asarray(feet["LM"][0])
    for k in range(1, 41):
        before = st
        target = p + (-0.015 + 0.001 * k) * n + [0.0, 0.0, -0.0005 * k]
        q = kin.ik_world("LM", st.com, st.rpy, target, seeds=[stance.q["LM"]])
        set_goals(er.emulator, servo_map, leg_goals(plan.robot, "LM", q))
        er.advance(0.02)
        er.body.assert_standing()
        st = er.body.state()
        _check_coulomb(before, st, surfaces)
        if st.modes["LM"] == "swing":
            break
    assert st.modes["LM"] == "swing"
    assert before.slip_m["LM"] < 0.001


def test_a_loaded_toe_at_the_friction_limit_slides_on_its_cone_and_stops(scenario):
    """On ground of mu 0.5 the standing robot needs ~0.56 at its corner toes: they slide (loaded,
    ~16 N each) exactly on their cones against the slip (the load they shed may push a middle toe
    to its cone too), then every toe sticks where friction suffices."""
    surfaces = [replace(s, mu=0.5) if s.name == "ground" else s for s in scenario.surfaces]
    er = emulated_robot(scenario.robot, surfaces, Stance.from_scenario(scenario), realtime=False)
    by_name = {s.name: s for s in surfaces}
    st = er.body.state()
    torque_on(er.emulator)
    slid = dict.fromkeys(scenario.robot.leg_names, 0.0)
    for _ in range(10):
        before = st
        er.advance(0.02)
        er.body.assert_standing()
        st = er.body.state()
        for leg, d in _check_coulomb(before, st, by_name).items():
            slid[leg] += d
    assert all(slid[leg] > 1e-4 for leg in ("LF", "LR", "RF", "RR")), slid
    assert all(m == "stick" for m in st.modes.values())                  # it settled
    for leg in scenario.robot.leg_names:
        assert abs(st.slip_m[leg] - slid[leg]) < 1e-9                   # every loaded slide recorded


def test_a_slide_counts_towards_a_slip_fall_only_while_the_toe_presses_on(scenario):
    """The fall criterion: a toe that slid past the limit is a slip fall while pressed on by at
    least release_force_n (it carries the robot); lighter, it moves with its leg as a lifted toe."""
    from dataclasses import replace as dc_replace

    er = emulated_robot_for_scenario(scenario, realtime=False)
    torque_on(er.emulator)
    er.advance(0.1)
    body = er.body
    names = body._stance_names()
    ev = body._evaluate(body.com, body.rot, body._stance_idx())
    i = names.index("LF")
    assert ev.f[i][2] > 5.0 and body._counts_as_a_fall("LF", ev, names)
    f = ev.f.copy()
    f[i] = [0.4, 0.0, 0.5]                                  # N: pressed on by 0.5 N
    assert not body._counts_as_a_fall("LF", dc_replace(ev, f=f), names)
