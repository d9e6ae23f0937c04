"""``silvia emulator``: serve an emulated MX-106(2.0) bus on a pseudo-terminal until stopped.

The first line of output is ``port: /dev/pts/N`` (flushed), so a script can read it and open the
port with dynamixel-sdk; the emulator then runs in real time until Ctrl+C or SIGTERM.

With ``--plan P`` (and/or ``--scenario S``) the robot body stands behind the bus (silvia.sim):
the shafts start at the plan's round-0 joint angles (or the scenario's initial stance), the body is
held there until torque is on at every stance joint, then it stands on its springs, so present
position, current and temperature are what the robot would report. Exit 1 if the body fell.
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading
from types import FrameType

from drivers.emulator import BAUD_TO_CODE, emulator_for_robot, load_fault_plan
from silvia.errors import ConfigError
from silvia.exit_codes import EXIT_BAD_INPUT, EXIT_NEGATIVE, EXIT_OK

__all__ = ["add_command", "run"]

logger = logging.getLogger(__name__)


def add_command(sub: "argparse._SubParsersAction[argparse.ArgumentParser]") -> argparse.ArgumentParser:
    p = sub.add_parser(
        "emulator",
        help="serve an emulated MX-106(2.0) servo bus on a pseudo-terminal",
        description="Run the wire-level MX-106(2.0) bus emulator (every servo of the robot's servo "
                    "map) and print the port to connect to. Stops on Ctrl+C or SIGTERM.",
    )
    p.add_argument("--robot", default=None,
                   help="robot name or path to its YAML (default: silvia, or the plan's / scenario's robot)")
    p.add_argument("--baud", type=int, default=None,
                   help="emulate wire timing at this rate in bit/s (default: no wire timing; the "
                        "servos' Baud Rate follows the servo map)")
    p.add_argument("--faults", default=None, help="faults YAML file (schema silvia-emulator-faults/1)")
    p.add_argument("--plan", default=None,
                   help="plan file: serve the robot body too, standing in the plan's initial stance")
    p.add_argument("--scenario", default=None,
                   help="scenario (bundled name or file): serve the robot body on its surfaces, in its "
                        "initial stance (with --plan: must have the plan's surfaces)")
    p.add_argument("--round", type=int, default=0, help="with --plan: start in this round's stance (default 0)")
    p.add_argument("--stand", action="store_true",
                   help="with the body: keep it clamped where it starts (a calibration stand)")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Handler of ``silvia emulator``; returns the exit code (0 after a clean stop)."""
    if args.baud is not None and args.baud not in BAUD_TO_CODE:
        raise ConfigError(f"{args.baud} bit/s is not an MX-106(2.0) baud rate; use one of {sorted(BAUD_TO_CODE)}",
                          field="--baud")
    faults = load_fault_plan(args.faults) if args.faults else None
    body = None
    if args.plan is not None or args.scenario is not None:
        er = _emulated_robot(args, faults)
        emu, body = er.emulator, er.body
    else:
        if args.round or args.stand:
            raise ConfigError("--round and --stand need the robot body: give --plan or --scenario",
                              field="--round" if args.round else "--stand")
        emu = emulator_for_robot(args.robot or "silvia", baud=args.baud, faults=faults)
    stop = threading.Event()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.set()

    old = signal.signal(signal.SIGTERM, on_signal)
    try:
        port = emu.start()
        print(f"port: {port}", flush=True)
        print(f"servos: {len(emu.servo_ids)} (ids {emu.servo_ids[0]}..{emu.servo_ids[-1]}), "
              f"wire timing: {'%d bit/s' % args.baud if args.baud else 'off'}", flush=True)
        if body is not None:
            st = body.state()
            print(f"body: com {[round(float(x), 4) for x in st.com]} m, toes on "
                  f"{', '.join(f'{leg}:{st.surfaces[leg]}' for leg in st.stance_legs)}; held until torque is "
                  f"on at every stance joint{' (clamped: --stand)' if args.stand else ''}", flush=True)
        try:
            while not stop.wait(0.2):
                pass
        except KeyboardInterrupt:
            pass
    finally:
        emu.stop()
        signal.signal(signal.SIGTERM, old)
    s = emu.stats
    print(f"stopped: {s.requests} requests, {s.replies} replies, {s.crc_errors} bad CRC", flush=True)
    if body is not None:
        st = body.state()
        if st.fall is not None:
            print(f"body: FELL: {st.fall}", flush=True)
            return EXIT_NEGATIVE
        print(f"body: standing at t={st.time_s:.2f} s, com {[round(float(x), 4) for x in st.com]} m, "
              f"{'held' if st.supported else 'on its legs'}", flush=True)
    return EXIT_OK


def _emulated_robot(args: argparse.Namespace, faults):
    """Emulator + robot body from --plan / --scenario (bad input: ConfigError naming the flag)."""
    import numpy as np

    from silvia.plan import load_plan
    from silvia.robot import load_robot
    from silvia.scenario import load_scenario
    from silvia.sim import Stance, emulated_robot

    plan = load_plan(args.plan) if args.plan is not None else None
    scenario = load_scenario(args.scenario) if args.scenario is not None else None
    if plan is not None and scenario is not None:
        def key(surfaces):
            return sorted((s.name, tuple(np.round(s.origin, 9)), tuple(np.round(s.normal, 9)), s.mu, s.bounds)
                          for s in surfaces)
        if key(plan.surfaces) != key(scenario.surfaces):
            raise ConfigError(f"the scenario's surfaces differ from those the plan {args.plan} was made for; "
                              "give the plan alone, or the scenario it was planned on", field="--scenario")
    robot = plan.robot if plan is not None else scenario.robot
    if args.robot is not None and load_robot(args.robot).data != robot.data:
        raise ConfigError(f"robot {args.robot!r} is not the robot description of the "
                          f"{'plan' if plan is not None else 'scenario'}; leave --robot out", field="--robot")
    if plan is not None:
        if not 0 <= args.round < len(plan.rounds):
            raise ConfigError(f"the plan has rounds 0..{len(plan.rounds) - 1}, got {args.round}", field="--round")
        surfaces, stance = plan.surfaces, plan.rounds[args.round]
    else:
        if args.round:
            raise ConfigError("--round needs --plan (a scenario has one initial stance)", field="--round")
        surfaces, stance = scenario.surfaces, Stance.from_scenario(scenario)
    try:
        return emulated_robot(robot, surfaces, stance, baud=args.baud, faults=faults, realtime=True,
                              body_fixed=args.stand)
    except ValueError as e:
        if isinstance(e, ConfigError):
            raise
        raise ConfigError(f"cannot stand the robot in that stance: {e}",
                          field="--plan" if plan is not None else "--scenario") from e


def _main(argv: list[str] | None = None) -> int:
    """Run this subcommand alone (``python -m silvia.commands.emulator_cmd``)."""
    from silvia.errors import SilviaError

    parser = argparse.ArgumentParser(prog="silvia")
    sub = parser.add_subparsers(dest="command", required=True)
    add_command(sub)
    args = parser.parse_args(["emulator", *(sys.argv[1:] if argv is None else argv)])
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    try:
        return int(args.func(args))
    except SilviaError as e:
        print(f"silvia emulator: error: {e}", file=sys.stderr)
        return int(EXIT_BAD_INPUT)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(_main())
