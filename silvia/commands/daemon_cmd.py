"""``silvia daemon``: the on-robot service that owns the bus and takes commands on a Unix socket."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from silvia.exit_codes import EXIT_ABORTED, EXIT_BAD_INPUT, EXIT_NEGATIVE, EXIT_OK

__all__ = ["add_command", "run"]


def add_command(sub: Any) -> None:
    p = sub.add_parser("daemon", help="run the on-robot service (owns the bus; Unix socket only)",
                       description="Own the servo bus, hold the robot's posture (adopting a robot that is already "
                       "holding), and take load/plan/start/next/abort/retry/retreat/status/subscribe/shutdown "
                       "requests on a Unix socket (mode 0600; never a network port). Talk to it with silvia ctl.")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--port", help="serial port of the U2D2 (real hardware, e.g. /dev/ttyUSB0 or /dev/u2d2)")
    g.add_argument("--emulate", action="store_true", help="run an in-process emulated robot instead")
    p.add_argument("--socket", type=Path, default=None,
                   help="socket path (default: $XDG_RUNTIME_DIR/silvia/daemon.sock, see silvia/config/daemon.yaml)")
    p.add_argument("--plans", type=Path, default=None, help="folder of plan files (load NAME looks here; "
                   "plan writes its result here)")
    p.add_argument("--robot", default="silvia", help="robot name or YAML path (default: silvia)")
    p.add_argument("--config", type=Path, default=None, help="daemon settings YAML (silvia-daemon/1)")
    p.add_argument("--executor-config", type=Path, default=None, help="executor settings YAML (silvia-executor/1)")
    p.add_argument("--record-dir", type=Path, default=None,
                   help="write a rerun recording (.rrd) of every round here")
    p.add_argument("--lockstep", action="store_true",
                   help="with --emulate: simulated time (the emulated robot moves only when the daemon's loops "
                        "step it: deterministic, for tests)")
    p.add_argument("--emulate-plan", type=Path, default=None,
                   help="with --emulate: put the emulated robot in this plan's initial stance")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from silvia.daemon.server import SocketInUse
    from silvia.daemon.service import DaemonOptions, run_daemon
    from silvia.commands.args import check_output_folder
    from silvia.errors import ConfigError

    if args.lockstep and not args.emulate:
        raise ConfigError("--lockstep needs --emulate (it changes the emulator, not the hardware)", field="--lockstep")
    if args.emulate_plan is not None and not args.emulate:
        raise ConfigError("--emulate-plan needs --emulate", field="--emulate-plan")
    if args.record_dir is not None:
        check_output_folder(args.record_dir, "--record-dir")
    try:
        return run_daemon(DaemonOptions(port=args.port, emulate=args.emulate, socket=args.socket, plans=args.plans,
                                        robot=args.robot, config=args.config, record_dir=args.record_dir,
                                        executor_config=args.executor_config, emulate_plan=args.emulate_plan,
                                        lockstep=args.lockstep))
    except SocketInUse as e:
        raise ConfigError(str(e), field="--socket") from None
