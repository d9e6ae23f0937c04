#!/usr/bin/env python3
"""Per-step cost of the robot body behind the emulator (lockstep, 20 ms physics steps).

Three cases, each timed step by step (host wall time of ``emulator.advance(0.02)``: the 36
servos' physics AND the body's equilibrium), with the body's share measured separately:

* ``hold``    standing on the ground, goals constant (the warm start converges at once);
* ``sway``    standing, the goals those of a body swaying ±20 mm forward and ±10 mm up at 1 Hz over
              fixed toes (what an executor's body phase commands: the body moves every step);
* ``squeeze`` braced between the walls with the goals 15 mm into them (statically indeterminate).

Prints median, p99 and max per step and the rate it allows (the body must keep up with 50 Hz).

    PYTHONPATH=. .venv/bin/python scripts/bench_sim.py [--steps 500]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from drivers.dynamixel.tables import Reg  # noqa: E402
from drivers.servo_map import parse_servo_map  # noqa: E402
from silvia.kinematics import RobotKinematics  # noqa: E402
from silvia.scenario import load_scenario  # noqa: E402
from silvia.sim import Stance, emulated_robot  # noqa: E402


def torque_on(emu) -> None:
    with emu.lock:
        for sid in emu.servo_ids:
            s = emu.servo(sid)
            s.poke(Reg.GOAL_POSITION, s.read(Reg.PRESENT_POSITION))
            s.poke(Reg.TORQUE_ENABLE, 1)


def set_goals(emu, smap, goals) -> None:
    with emu.lock:
        for name, q in goals.items():
            j = smap.joint(name)
            for k, sid in enumerate(j.servo_ids):
                emu.servo(sid).poke(Reg.GOAL_POSITION, j.rad_to_raw(k, float(q)))


def wall_stance(scenario) -> tuple[Stance, dict[str, float]]:
    """Every toe at its goal on the walls, body midway and at the goal height; goals 15 mm in."""
    robot = scenario.robot
    kin = RobotKinematics(robot)
    com, rpy = (0.0, 0.0, 0.22), (0.0, 0.0, 0.0)
    feet, q, goals = {}, {}, {}
    for leg, fs in scenario.goal_feet.items():
        s = scenario.surface(fs.surface)
        qq = kin.ik_world(leg, com, rpy, fs.p)
        feet[leg], q[leg] = (fs.p, fs.surface), tuple(qq)
        qin = kin.ik_world(leg, com, rpy, np.asarray(fs.p) - 0.015 * np.asarray(s.normal), seeds=[qq])
        goals.update({j.name: v for j, v in zip(robot.leg(leg).joints, qin)})
    return Stance(com, rpy, feet, q), goals


def run(case: str, steps: int, scenario, smap) -> dict[str, float]:
    robot = scenario.robot
    if case == "squeeze":
        stance, goals = wall_stance(scenario)
    else:
        stance, goals = Stance.from_scenario(scenario), {}
    er = emulated_robot(robot, scenario.surfaces, stance, realtime=False)
    body = er.body
    hook_times: list[float] = []
    inner = body._on_step

    def timed(dt: float) -> None:
        t0 = time.perf_counter()
        inner(dt)
        hook_times.append(time.perf_counter() - t0)

    er.emulator.remove_step_hook(inner)
    er.emulator.add_step_hook(timed)
    torque_on(er.emulator)
    set_goals(er.emulator, smap, goals)
    er.advance(0.2)
    kin = RobotKinematics(robot)
    sway = []
    if case == "sway":
        for k in range(steps):
            ph = 2 * np.pi * 1.0 * 0.02 * k
            com = np.asarray(stance.com) + [0.02 * np.sin(ph), 0.0, 0.01 * np.sin(2 * ph)]
            g = {}
            for leg in robot.leg_names:
                q = kin.ik_world(leg, com, stance.rpy, stance.feet[leg][0], seeds=[body.state().q_array(
                    [j.name for j in robot.leg(leg).joints])])
                g.update({j.name: v for j, v in zip(robot.leg(leg).joints, q)})
            sway.append(g)
    hook_times.clear()
    step_times, iters = [], []
    for k in range(steps):
        if sway:
            set_goals(er.emulator, smap, sway[k])
        t0 = time.perf_counter()
        er.advance(0.02)
        step_times.append(time.perf_counter() - t0)
        iters.append(body.state().iterations)
    body.assert_standing()
    st, ht = sorted(step_times), sorted(hook_times)
    return {"median_ms": 1e3 * statistics.median(st), "p99_ms": 1e3 * st[int(0.99 * (len(st) - 1))],
            "max_ms": 1e3 * st[-1], "body_median_ms": 1e3 * statistics.median(ht),
            "body_p99_ms": 1e3 * ht[int(0.99 * (len(ht) - 1))], "iterations_median": statistics.median(iters),
            "iterations_max": max(iters)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=500)
    args = ap.parse_args()
    scenario = load_scenario("parallel-wall")
    smap = parse_servo_map(scenario.robot.data["servos"])
    print(f"{'case':8s} {'step median':>12s} {'p99':>8s} {'max':>8s} {'body median':>12s} {'body p99':>9s} "
          f"{'Newton it. med/max':>19s} {'rate (median)':>14s}")
    for case in ("hold", "sway", "squeeze"):
        r = run(case, args.steps, scenario, smap)
        print(f"{case:8s} {r['median_ms']:9.2f} ms {r['p99_ms']:5.2f} ms {r['max_ms']:5.2f} ms "
              f"{r['body_median_ms']:9.2f} ms {r['body_p99_ms']:6.2f} ms {r['iterations_median']:>12.0f} / "
              f"{r['iterations_max']:<5d} {1e3 / r['median_ms']:10.0f} Hz")
    return 0


if __name__ == "__main__":
    sys.exit(main())
