"""The ``silvia`` command line: one subcommand per job.

Exit codes are defined once in :mod:`silvia.exit_codes` (0 ok, 1 negative answer, 2 bad input,
3 aborted round, 130 interrupted, 141 the reader of stdout went away). Every error message names what is wrong and how to fix it.

A new subcommand is a module in ``silvia/commands/`` with ``add_command(sub)`` and one line in
``_register_commands`` below.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from collections.abc import Callable, Sequence

from silvia.errors import SilviaError
from silvia.exit_codes import EXIT_BAD_INPUT, EXIT_INTERRUPTED, EXIT_PIPE_CLOSED

__all__ = ["COMMAND_MODULES", "main"]

COMMAND_MODULES = (
    "plan_cmd",
    "verify_cmd",
    "show_cmd",
    "emulator_cmd",
    "scan_cmd",
    "run_cmd",
    "daemon_cmd",
    "ctl_cmd",
    "calibrate_cmd",
    "sweep_cmd",
)
"""Modules of silvia/commands/, one subcommand each, in the order ``silvia --help`` lists them."""


def _register_commands(sub: "argparse._SubParsersAction[argparse.ArgumentParser]") -> None:
    """Each module adds its own subcommand; the handler is stored as ``func`` on the parser."""
    import importlib

    for name in COMMAND_MODULES:
        importlib.import_module(f"silvia.commands.{name}").add_command(sub)


def build_parser() -> argparse.ArgumentParser:
    from silvia import __version__

    parser = argparse.ArgumentParser(prog="silvia", description="SiLVIA ground-to-wall transition stack")
    parser.add_argument("--version", action="version", version=f"silvia {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-vv for debug)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    _register_commands(sub)
    for p in sub.choices.values():  # `silvia plan -v ...` works as well as `silvia -v plan ...`
        p.add_argument("-v", "--verbose", action="count", default=0, dest="verbose_after",
                       help="more log output (-vv for debug)")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    level = logging.WARNING - 10 * min(args.verbose + getattr(args, "verbose_after", 0), 2)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    func: Callable[[argparse.Namespace], int] = args.func
    try:
        code = int(func(args))
        sys.stdout.flush()
        return code
    except BrokenPipeError:
        # the reader went away (`silvia scan ... | head`): stop quietly, as other shell tools do
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return int(EXIT_PIPE_CLOSED)
    except SilviaError as e:
        print(f"silvia {args.command}: error: {e}", file=sys.stderr)
        return int(getattr(e, "exit_code", EXIT_BAD_INPUT))
    except KeyboardInterrupt:
        print(f"silvia {args.command}: interrupted", file=sys.stderr)
        return int(EXIT_INTERRUPTED)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
