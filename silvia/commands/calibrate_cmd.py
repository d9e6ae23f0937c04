"""``silvia calibrate``: stiffness, pairs, torque-constant, jacobian, show (docs/calibration.md).

The routines live in ``calibration/`` and are the same code on hardware and on the emulator. This
module is the wiring: it opens the real bus (``--port``) with an :class:`OperatorRig`, or builds
the emulator (``--emulate``, lockstep) with an :class:`EmulatorRig` and, for the stiffness
routine, the robot body on a calibration stand behind it (body clamped, a block under each toe).

Results go into a calibration store (``--store DIR``, default ``calibrations/<robot>/``): a new
timestamped file that becomes the one in use; the previous one stays. ``-o FILE`` writes one new
file instead (never overwriting). Values not measured in this session are carried over from the
calibration in use (or nominal). Exit codes: 0 every joint accepted, 1 a joint refused (the
accepted ones are written), 2 bad input, 3 aborted (the posture is held, torque on).
"""

from __future__ import annotations

import argparse
import logging
import math
from collections.abc import Mapping, Sequence
from contextlib import ExitStack
from pathlib import Path
from typing import Any

import numpy as np

from calibration.errors import CalibrationRefused
from calibration.rig import EmulatorRig, OperatorRig, Rig
from calibration.settings import DEFAULT_SETTINGS_PATH, Settings, load_settings
from silvia.calibration_data import (
    Calibration,
    CalibrationStore,
    JointCalibration,
    load_calibration,
    nominal_calibration,
    write_calibration,
)
from silvia.errors import ConfigError
from silvia.exit_codes import EXIT_NEGATIVE, EXIT_OK
from silvia.robot import Robot, load_robot

__all__ = ["add_command", "emulated_free", "emulated_stand", "run", "stand_stance"]

logger = logging.getLogger(__name__)
ROUTINES = ("stiffness", "pairs", "torque-constant", "jacobian", "show")


# -- the emulated set-ups (top layer: only here are the emulator and the body wired together) ----
def stand_stance(robot: Robot) -> tuple[list[Any], Any]:
    """(one block per leg under its toe, the stance): body level at the nominal height, each toe at
    the nominal stance, on a block of its own (so each leg can get its own friction)."""
    from silvia.kinematics import rpy_to_matrix
    from silvia.scenario import Surface
    from silvia.sim import Stance

    h = robot.nominal_height
    com = np.array([0.0, 0.0, h])
    feet, blocks = {}, []
    for leg in robot.legs:
        p = np.asarray(leg.mount_xyz) + rpy_to_matrix(np.asarray(leg.mount_rpy)) @ np.asarray(robot.nominal_toe_in_mount)
        toe = com + p
        name = f"block_{leg.name}"
        blocks.append(Surface(name, (float(toe[0]), float(toe[1]), float(toe[2])), (0.0, 0.0, 1.0), 1.0))
        feet[leg.name] = ((float(toe[0]), float(toe[1]), float(toe[2])), name)
    return blocks, Stance((0.0, 0.0, h), (0.0, 0.0, 0.0), feet)


def emulated_stand(robot: Robot, *, mu: float | Mapping[str, float] = 1.0,
                   overrides: Mapping[int, Mapping[str, Any]] | None = None, **kw: Any) -> Any:
    """The emulated robot on a calibration stand: body clamped, every toe on its own block
    (friction ``mu``, one value or per leg), lockstep. Not started."""
    from dataclasses import replace

    from silvia.sim import emulated_robot

    blocks, stance = stand_stance(robot)
    mus = {leg: (mu if isinstance(mu, (int, float)) else mu.get(leg, 1.0)) for leg in robot.leg_names}
    blocks = [replace(b, mu=float(mus[b.name.removeprefix("block_")])) for b in blocks]
    kw.setdefault("realtime", False)
    return emulated_robot(robot, blocks, stance, body_fixed=True, overrides=overrides, **kw)


def emulated_free(robot: Robot, *, overrides: Mapping[int, Mapping[str, Any]] | None = None, **kw: Any) -> Any:
    """The emulated bus alone: the robot on its stand with every leg free (pairs, torque constant)."""
    from drivers.emulator import emulator_for_robot

    kw.setdefault("realtime", False)
    return emulator_for_robot(robot.source or robot.name, overrides=overrides, **kw)


# -- CLI ---------------------------------------------------------------------------------------
def add_command(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser("calibrate", help="calibrate joint stiffness, servo pairs, torque constants; max||J^T||",
                       description=__doc__.split("\n\n")[0] + " Run pairs, then torque-constant, then stiffness.")
    rs = p.add_subparsers(dest="routine", metavar="ROUTINE")
    rs.required = True
    for name, text in (("stiffness", "joint virtual-spring stiffness k (toe blocked against a fixed block)"),
                       ("pairs", "zero offsets of the two servos of each joint (legs free)"),
                       ("torque-constant", "torque constant of each servo from known loads (legs free)")):
        r = rs.add_parser(name, help=text, description=text)
        where = r.add_mutually_exclusive_group(required=True)
        where.add_argument("--port", help="the U2D2's serial port: real servos (the operator confirms each step)")
        where.add_argument("--emulate", action="store_true", help="the emulated bus (and robot body) instead")
        r.add_argument("--joints", help="comma-separated joint names (default: every joint)")
        r.add_argument("--robot", default="silvia", help="robot name or YAML file (default: silvia)")
        r.add_argument("--store", type=Path, help="calibration folder (default: calibrations/<robot>/)")
        r.add_argument("-o", "--output", type=Path, help="write a new calibration file here instead of the store")
        r.add_argument("--from", dest="base", type=Path,
                       help="calibration to start from (default: the one in use in the store, else nominal)")
        r.add_argument("--note", default="", help="operator note stored in the file")
        r.add_argument("--settings", type=Path, default=DEFAULT_SETTINGS_PATH, help="routine settings YAML")
        if name == "pairs":
            r.add_argument("--write", action="store_true",
                           help="also write the offsets into each servo's Homing Offset (EEPROM; torque off on "
                                "that joint only, and only once the routine has checked it carries no load)")
        r.set_defaults(func=run)
    j = rs.add_parser("jacobian", help="max||J^T||_inf over the joint limits, next to the stored constant")
    j.add_argument("--robot", default="silvia", help="robot name or YAML file (default: silvia)")
    j.add_argument("--grid", type=int, help="grid points per joint (default: the settings file)")
    j.add_argument("--settings", type=Path, default=DEFAULT_SETTINGS_PATH)
    j.set_defaults(func=run)
    s = rs.add_parser("show", help="the calibrations of a store and which one is in use")
    s.add_argument("--robot", default="silvia")
    s.add_argument("--store", type=Path)
    s.add_argument("--settings", type=Path, default=DEFAULT_SETTINGS_PATH)
    s.set_defaults(func=run)
    return p


def _joint_list(text: str | None, robot: Robot) -> list[str]:
    names = [j.name for leg in robot.legs for j in leg.joints]
    if not text:
        return names
    out = [x.strip() for x in text.split(",") if x.strip()]
    bad = [x for x in out if x not in names]
    if bad or not out:
        raise ConfigError(f"unknown joint(s) {bad or text!r}; joints are {names}", field="--joints")
    return [n for n in names if n in out]


def _base(args: argparse.Namespace, robot: Robot, settings: Settings, store: CalibrationStore) -> Calibration:
    if args.base is not None:
        return load_calibration(args.base, robot=robot, max_age_days=settings.max_age_days)
    cal = store.load_in_use(robot=robot, max_age_days=settings.max_age_days)
    return cal if cal is not None else nominal_calibration(robot)


def _save(args: argparse.Namespace, base: Calibration, updates: Mapping[str, JointCalibration], routine: str,
          store: CalibrationStore, out: Any) -> Path | None:
    if not updates:
        return None
    cal = base.with_joints(updates, routine=routine, note=args.note)
    if args.output is not None:
        path = write_calibration(cal, args.output)
        out(f"calibration written to {path} (not in a store: pass it with --from or copy it into one)")
    else:
        path = store.add(cal)
        out(f"calibration written to {path}; it is now the one in use ({store.folder / 'in_use.yaml'}); "
            f"the previous one is kept")
    return path


def run(args: argparse.Namespace) -> int:
    """Handler of ``silvia calibrate ROUTINE``."""
    out = print
    settings = load_settings(args.settings)
    robot = load_robot(args.robot)
    if args.routine == "jacobian":
        return _run_jacobian(args, robot, settings, out)
    store = CalibrationStore(args.store if args.store is not None else Path("calibrations") / robot.name)
    if args.routine == "show":
        return _run_show(robot, settings, store, out)
    names = _joint_list(args.joints, robot)
    if args.output is not None and args.output.exists():
        raise ConfigError(f"{args.output} exists; a calibration never overwrites another: choose a new name",
                          field="--output")
    base = _base(args, robot, settings, store)
    for w in base.warnings:
        out(f"warning: {w}")
    with ExitStack() as stack:
        joints, rig, emu = _open(args, robot, base, names, settings, stack, out)
        updates = _measure(args.routine, joints, rig, robot, base, names, settings, args, out)
        if emu is not None:
            _print_truth(args.routine, emu, joints, names, out)
    refused = [n for n in names if n not in updates]
    _save(args, base, updates, args.routine, store, out)
    if refused:
        if not updates:
            raise CalibrationRefused(f"every joint was refused ({', '.join(refused)}); nothing written")
        out(f"refused (previous values kept): {', '.join(refused)}")
        return int(EXIT_NEGATIVE)
    return int(EXIT_OK)


def _open(args: argparse.Namespace, robot: Robot, base: Calibration, names: Sequence[str], settings: Settings,
          stack: ExitStack, out: Any) -> tuple[Any, Rig, Any]:
    from drivers.dynamixel.sdk_bus import DynamixelSdkBus
    from drivers.joints import JointBus
    from drivers.servo_map import load_servo_map

    smap = load_servo_map(robot.source, base)
    emu = None
    if args.emulate:
        if args.routine == "stiffness":
            er = emulated_stand(robot)
            stack.callback(er.stop)
            er.start()
            emu, port = er.emulator, er.port
        else:
            emu = emulated_free(robot)
            stack.callback(emu.stop)
            port = emu.start()
        rig: Rig = EmulatorRig(emu, out)
        out(f"emulated robot on {port} ({'calibration stand, a block under each toe' if args.routine == 'stiffness' else 'legs free'})")
    else:
        port = args.port
        rig = OperatorRig(robot.gravity, settings.torque_constant.lever_m, out)
    bus = DynamixelSdkBus(port, smap.bus.baud_rate, num_retry=smap.monitor.num_retry,   # lockstep emulator: patient
                          latency_ms=emu.reply_latency_ms if emu is not None else None)
    bus.open()
    stack.callback(bus.close)
    joints = JointBus(bus, smap)
    report = joints.bring_up()
    for w in report.warnings:
        out(f"warning: {w}")
    from calibration.pairs import homing_offset_mismatches

    wrong = homing_offset_mismatches(joints, dict(base.joints))
    if wrong:
        raise ConfigError("the servos' Homing Offsets do not match the calibration (its zero offsets are relative "
                          "to them): " + "; ".join(wrong) + "; use the calibration written with them (--from), or "
                          "run `silvia calibrate pairs` from nominal values (--from a fresh file)",
                          source=base.source, field="joints.<joint>.homing_offsets_counts")
    if args.routine == "pairs":
        from calibration.pairs import provisional_offsets

        joints, found = provisional_offsets(joints, names)
        big = {n: d for n, d in found.items() if abs(d) > smap.monitor.pair_disagreement_rad}
        for n, d in big.items():
            out(f"[pairs] {n}: the servos disagree by {d:+.4f} rad with torque off (more than the "
                f"{smap.monitor.pair_disagreement_rad:g} rad the joint layer allows): provisional offsets applied")
    legs = sorted({leg.name for leg in robot.legs for j in leg.joints if j.name in names})
    touched = [j.name for leg in robot.legs if leg.name in legs for j in leg.joints]
    rig.confirm(f"torque goes ON for the joints of leg(s) {', '.join(legs)}: the robot must be on its stand, "
                "clear of people; the leg(s) will move a few degrees")
    joints.enable_torque(touched)
    return joints, rig, emu


def _measure(routine: str, joints: Any, rig: Rig, robot: Robot, base: Calibration, names: Sequence[str],
             settings: Settings, args: argparse.Namespace, out: Any) -> dict[str, JointCalibration]:
    if routine == "stiffness":
        from calibration.stiffness import apply_stiffness_results, measure_stiffness

        res = measure_stiffness(joints, rig, robot, names, settings.stiffness, settings.monitor)
        for r in res:
            if not r.ok:
                out(f"REFUSED {r.joint}: {r.reason}")
        return apply_stiffness_results(base, res)
    if routine == "torque-constant":
        from calibration.torque_constant import apply_torque_constant_results, measure_torque_constants

        res = measure_torque_constants(joints, rig, names, settings.torque_constant, settings.monitor)
        for r in res:
            if not r.ok:
                out(f"REFUSED {r.joint}: {r.reason}")
        return apply_torque_constant_results(base, res)
    from calibration.pairs import apply_pair_results, measure_pairs, write_homing_offsets

    res, joints2 = measure_pairs(joints, rig, names, settings.pairs, settings.monitor)
    for r in res:
        if not r.ok:
            out(f"REFUSED {r.joint}: {r.reason}")
    updates = apply_pair_results(base, res)
    if getattr(args, "write", False) and updates:
        rig.confirm(f"--write: the Homing Offset of {', '.join(updates)} goes into EEPROM; torque goes OFF on one "
                    "joint at a time: support the legs so that no joint carries load")
        updates, _ = write_homing_offsets(joints2, rig, updates, list(updates), settings.pairs)
    return updates


def _print_truth(routine: str, emu: Any, joints: Any, names: Sequence[str], out: Any) -> None:
    """On the emulator: the hidden truth next to what was measured, for the operator to see."""
    from calibration.measure import RAD_PER_COUNT

    for n in names:
        j = joints.map.joint(n)
        ss = [emu.servo(sid) for sid in j.servo_ids]
        if routine == "stiffness":
            k = sum(s.stiffness() for s in ss)
            out(f"  emulator truth {n}: k = {k:.2f} N·m/rad")
        elif routine == "torque-constant":
            out(f"  emulator truth {n}: K_t = {ss[0].params.torque_constant_nm_per_a:.4f} / "
                f"{ss[1].params.torque_constant_nm_per_a:.4f} N·m/A")
        else:
            e = [s.params.direction * s.params.zero_offset_error_rad for s in ss]
            out(f"  emulator truth {n}: offset difference {(e[0] - e[1]) / RAD_PER_COUNT:+.2f} counts")


def _run_jacobian(args: argparse.Namespace, robot: Robot, settings: Settings, out: Any) -> int:
    from calibration.jacobian import explain, search_max_jt

    grid = args.grid if args.grid is not None else settings.jacobian.grid
    if grid < 3 or grid > 401:
        raise ConfigError(f"--grid must be 3..401 points per joint, got {grid}", field="--grid")
    res = search_max_jt(robot, grid, progress=out)
    out(f"{'leg':<5} {'max ||J^T||_inf [m]':>20}   joint        q [deg]")
    for leg in res.legs:
        out(f"{leg.leg:<5} {leg.value_m:>20.4f}   {leg.joint:<12} {[round(math.degrees(x), 1) for x in leg.q_rad]}")
    for line in explain(robot, res):
        out(line)
    return int(EXIT_OK)


def _run_show(robot: Robot, settings: Settings, store: CalibrationStore, out: Any) -> int:
    files = store.files()
    if not files:
        out(f"{store.folder}: no calibration yet (nominal values are used: zero offsets, the description's torque "
            "constant, the executor's nominal stiffness)")
        return int(EXIT_NEGATIVE)
    in_use = store.in_use_path()
    for p in files:
        cal = load_calibration(p, max_age_days=None)
        k = [n for n, j in cal.joints.items() if j.stiffness is not None]
        out(f"{'*' if p == in_use else ' '} {p.name}  {cal.date:%Y-%m-%d %H:%M}Z  {','.join(cal.routines) or '-'}  "
            f"stiffness of {len(k)} joints  {cal.operator_note}")
    if in_use is not None:
        cal = load_calibration(in_use, robot=robot, max_age_days=settings.max_age_days)
        for w in cal.warnings:
            out(f"warning: {w}")
    out(f"* = in use ({store.folder / 'in_use.yaml'})" if in_use else "none in use")
    return int(EXIT_OK)
