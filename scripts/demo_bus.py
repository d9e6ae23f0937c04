#!/usr/bin/env python3
"""Demo, part 2: bring up the emulated 36-servo bus and hold a plan's initial stance.

Starts the wire-level MX-106 emulator in this process (dynamixel-sdk talks to it over a pty as
to a U2D2), brings up every joint of the servo map, enables torque (goal = present position, so
nothing jumps), moves the joints to the plan's round-0 joint angles with a slow linear ramp, and
prints the joint telemetry in SI units. Torque stays on at the end: the driver never switches it
off by itself. Real hardware is never touched: this script only knows the emulator.

Trajectory execution of whole plans (B-splines, VJM offsets, abort handling) is the executor's
job and not part of this demo.

Usage: python scripts/demo_bus.py PLAN.yaml [--ramp-s 2.0]
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from drivers.bus import open_bus
from drivers.joints import JointBus
from drivers.servo_map import load_servo_map
from silvia.plan import load_plan
from silvia.robot import bundled_robot_path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("plan", help="a plan file written by `silvia plan`")
    ap.add_argument("--ramp-s", type=float, default=2.0, help="duration of the move to the stance [s]")
    args = ap.parse_args(argv)
    plan = load_plan(args.plan)
    robot_yaml = bundled_robot_path("silvia")
    servo_map = load_servo_map(robot_yaml)
    stance = {name: float(q) for leg in plan.robot.legs
              for name, q in zip(leg.joint_names, plan.rounds[0].legs[leg.name].q)}

    with open_bus("emulator", robot=robot_yaml) as bus:
        joints = JointBus(bus, servo_map)
        t0 = time.perf_counter()
        report = joints.bring_up()
        print(f"emulated bus: {len(servo_map.joints)} joints / {2 * len(servo_map.joints)} servos brought up "
              f"in {time.perf_counter() - t0:.2f} s" + (f"; warnings: {list(report.warnings)}" if report.warnings else ""))
        joints.enable_torque()
        start = joints.goals_rad()
        steps = max(int(args.ramp_s * 50), 1)
        t0 = time.perf_counter()
        for k in range(1, steps + 1):
            a = k / steps
            joints.command({j: (1 - a) * start[j] + a * stance[j] for j in stance})
            frame = joints.read_telemetry()
            frame.raise_for_faults()
            time.sleep(max(0.0, t0 + k / 50 - time.perf_counter()))
        time.sleep(0.3)
        frame = joints.read_telemetry()
        print(f"moved to the plan's round-0 stance in {time.perf_counter() - t0:.2f} s at 50 Hz; telemetry:")
        print(f"  {'joint':<14} {'goal deg':>9} {'q deg':>8} {'pair diff deg':>14} {'torque N·m':>11} {'temp °C':>8} {'V':>5}")
        worst = 0.0
        for name, jt in frame.joints.items():
            err = abs(jt.position_rad - stance[name])
            worst = max(worst, err)
            print(f"  {name:<14} {np.degrees(stance[name]):>9.2f} {np.degrees(jt.position_rad):>8.2f} "
                  f"{np.degrees(jt.disagreement_rad):>14.3f} {jt.torque_nm:>11.3f} {jt.temperature_c:>8.1f} "
                  f"{jt.voltage_v:>5.1f}")
        print(f"largest tracking error {np.degrees(worst):.2f} deg; problems: {frame.problems() or 'none'}")
        print("torque stays on (the driver never turns it off by itself); closing the emulated bus")
    return 0


if __name__ == "__main__":
    sys.exit(main())
