#!/usr/bin/env python3
"""How well the calibration routines recover hidden per-servo truths on the emulator.

Runs torque-constant and pairs (legs free), then stiffness (robot on the emulated calibration
stand, using the torque constants just measured), with the hidden values of
tests/calibration/test_routines_emulator.py, without and with measurement noise (2 % on every
current reading, 1 encoder count on every position reading), and prints truth, result and error.

Usage: PYTHONPATH=. python scripts/calibration_accuracy.py [--noise-only | --exact-only]
"""

from __future__ import annotations

import argparse
import sys
import time

from calibration.measure import RAD_PER_COUNT
from calibration.pairs import measure_pairs
from calibration.rig import EmulatorRig
from calibration.settings import load_settings
from calibration.stiffness import measure_stiffness
from calibration.torque_constant import apply_torque_constant_results, measure_torque_constants
from drivers.dynamixel.sdk_bus import DynamixelSdkBus
from drivers.emulator import ServoParams
from drivers.joints import JointBus
from drivers.servo_map import load_servo_map
from silvia.calibration_data import nominal_calibration
from silvia.commands.calibrate_cmd import emulated_free, emulated_stand
from silvia.robot import load_robot

STIFF = {1: 20.0, 2: 62.0, 3: 25.0, 4: 25.0, 5: 61.0, 6: 58.0, 29: 35.0}
KT = {1: 1.20, 2: 1.95, 3: 1.40, 5: 2.10, 6: 1.615, 29: 1.30, 30: 1.75}
ZERO = {1: 0.012, 2: -0.017, 5: 0.030, 6: 0.0, 11: -0.0071, 12: 0.0213, 29: 0.0, 30: -0.041}
NOISE = {"position_noise_counts": 1.0, "current_noise_fraction": 0.02, "noise_seed": 3}
JOINTS = ["LF_hip_yaw", "LF_hip_pitch", "LF_knee", "LM_knee", "RM_knee"]


def hidden() -> dict[int, dict[str, float]]:
    out: dict[int, dict[str, float]] = {}
    for table, key in ((STIFF, "stiffness_nm_per_rad"), (KT, "torque_constant_nm_per_a"), (ZERO, "zero_offset_error_rad")):
        for sid, v in table.items():
            out.setdefault(sid, {})[key] = v
    return out


def bus_for(emu, robot, cal, torque):
    port = emu.start()
    smap = load_servo_map(robot.source, cal)
    bus = DynamixelSdkBus(port, smap.bus.baud_rate, num_retry=1)
    bus.open()
    j = JointBus(bus, smap)
    j.bring_up()
    j.enable_torque(torque)
    return bus, j


def run(noise: dict | None) -> None:
    robot = load_robot("silvia")
    st = load_settings()
    quiet = lambda text: None  # noqa: E731
    defaults = ServoParams(id=1, **noise) if noise else None
    label = "noise: 2 % current, 1 count position" if noise else "no noise"
    print(f"== {label}")
    t0 = time.perf_counter()
    emu = emulated_free(robot, overrides=hidden(), defaults=defaults)
    try:
        bus, j = bus_for(emu, robot, None, None)
        kt = measure_torque_constants(j, EmulatorRig(emu, quiet), JOINTS, st.torque_constant, st.monitor)
        pairs, _ = measure_pairs(j, EmulatorRig(emu, quiet), JOINTS, st.pairs, st.monitor)
        bus.close()
    finally:
        emu.stop()
    base = nominal_calibration(robot)
    cal = base.with_joints(apply_torque_constant_results(base, kt), routine="torque-constant")
    er = emulated_stand(robot, overrides=hidden(), defaults=defaults)
    try:
        legs = {"LF", "LM", "RM"}
        bus, j = bus_for(er.emulator, robot, cal, [x.name for leg in robot.legs if leg.name in legs for x in leg.joints])
        stiff = measure_stiffness(j, EmulatorRig(er.emulator, quiet), robot, JOINTS, st.stiffness, st.monitor)
        true_k = {n: sum(er.emulator.servo(s).stiffness() for s in j.map.joint(n).servo_ids) for n in JOINTS}
        bus.close()
    finally:
        er.stop()
    smap = load_servo_map(robot.source)
    print(f"{'joint':<13} {'K_t true':>13} {'K_t found':>13} {'err %':>11}   {'offset true':>11} {'found':>7} "
          f"{'err':>6} [counts]   {'k true':>7} {'k found':>8} {'err %':>6}")
    worst = {"kt": 0.0, "off": 0.0, "k": 0.0}
    for n, a, p, s in zip(JOINTS, kt, pairs, stiff):
        ids, d = smap.joint(n).servo_ids, smap.joint(n).directions
        ktt = [KT.get(i, 1.615) for i in ids]
        kte = [100 * (f / t - 1) for f, t in zip(a.torque_constants_nm_per_a, ktt)]
        off_t = (d[0] * ZERO.get(ids[0], 0.0) - d[1] * ZERO.get(ids[1], 0.0)) / RAD_PER_COUNT
        off_f = (p.offsets_rad[0] - p.offsets_rad[1]) / RAD_PER_COUNT
        ke = 100 * (s.k_nm_per_rad / true_k[n] - 1)
        worst["kt"] = max(worst["kt"], *map(abs, kte))
        worst["off"] = max(worst["off"], abs(off_f - off_t))
        worst["k"] = max(worst["k"], abs(ke))
        print(f"{n:<13} {ktt[0]:>6.3f}/{ktt[1]:<6.3f} {a.torque_constants_nm_per_a[0]:>6.3f}/"
              f"{a.torque_constants_nm_per_a[1]:<6.3f} {kte[0]:>+5.2f}/{kte[1]:<+5.2f}   {off_t:>+11.2f} {off_f:>+7.2f} "
              f"{off_f - off_t:>+6.2f}            {true_k[n]:>7.2f} {s.k_nm_per_rad:>8.2f} {ke:>+6.2f}"
              + ("" if s.ok and p.ok and a.ok else "  REFUSED"))
    print(f"worst: K_t {worst['kt']:.2f} %, pair offset {worst['off']:.2f} counts, k {worst['k']:.2f} %  "
          f"({time.perf_counter() - t0:.0f} s wall)")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--noise-only", action="store_true")
    g.add_argument("--exact-only", action="store_true")
    args = ap.parse_args(argv)
    if not args.noise_only:
        run(None)
    if not args.exact_only:
        run(NOISE)
    return 0


if __name__ == "__main__":
    sys.exit(main())
