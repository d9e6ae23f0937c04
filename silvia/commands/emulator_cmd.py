"""``silvia emulator``: serve an emulated MX-106(2.0) bus on a pseudo-terminal until stopped.

The first line of output is ``port: /dev/pts/N`` (flushed), so a script can read it and open the
port with dynamixel-sdk; the emulator then runs in real time until Ctrl+C or SIGTERM.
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
from silvia.exit_codes import EXIT_BAD_INPUT, EXIT_OK

__all__ = ["add_command", "run"]

logger = logging.getLogger(__name__)


def add_command(sub: "argparse._SubParsersAction[argparse.ArgumentParser]") -> argparse.ArgumentParser:
    p = sub.add_parser(
        "emulator",
        help="serve an emulated MX-106(2.0) servo bus on a pseudo-terminal",
        description="Run the wire-level MX-106(2.0) bus emulator (every servo of the robot's servo "
                    "map) and print the port to connect to. Stops on Ctrl+C or SIGTERM.",
    )
    p.add_argument("--robot", default="silvia", help="robot name or path to its YAML (default: silvia)")
    p.add_argument("--baud", type=int, default=None,
                   help="emulate wire timing at this rate in bit/s (default: no wire timing; the "
                        "servos' Baud Rate follows the servo map)")
    p.add_argument("--faults", default=None, help="faults YAML file (schema silvia-emulator-faults/1)")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Handler of ``silvia emulator``; returns the exit code (0 after a clean stop)."""
    if args.baud is not None and args.baud not in BAUD_TO_CODE:
        raise ConfigError(f"{args.baud} bit/s is not an MX-106(2.0) baud rate; use one of {sorted(BAUD_TO_CODE)}",
                          field="--baud")
    faults = load_fault_plan(args.faults) if args.faults else None
    emu = emulator_for_robot(args.robot, baud=args.baud, faults=faults)
    stop = threading.Event()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.set()

    old = signal.signal(signal.SIGTERM, on_signal)
    try:
        port = emu.start()
        print(f"port: {port}", flush=True)
        print(f"servos: {len(emu.servo_ids)} (ids {emu.servo_ids[0]}..{emu.servo_ids[-1]}), "
              f"wire timing: {'%d bit/s' % args.baud if args.baud else 'off'}", flush=True)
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
    return EXIT_OK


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
