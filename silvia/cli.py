"""The ``silvia`` command line: one subcommand per job.

Exit codes: 0 success, 1 the job ran but its answer is negative (infeasible plan, plan that
does not verify, fault found), 2 bad input (file, flag, value). Every error message names what is
wrong and how to fix it.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Callable, Sequence

from silvia.errors import SilviaError

__all__ = ["main"]

EXIT_OK = 0
EXIT_NEGATIVE = 1
EXIT_BAD_INPUT = 2


def _register_commands(sub: "argparse._SubParsersAction[argparse.ArgumentParser]") -> None:
    """Each module adds its own subcommand; the handler is stored as ``func`` on the parser."""
    from silvia.commands import plan_cmd, verify_cmd

    plan_cmd.add_command(sub)
    verify_cmd.add_command(sub)
    from silvia.commands import show_cmd; show_cmd.add_command(sub)  # noqa: E702
    from silvia.commands import daemon_cmd; daemon_cmd.add_command(sub)  # noqa: E702
    from silvia.commands import ctl_cmd; ctl_cmd.add_command(sub)  # noqa: E702

    from drivers.commands import emulator_cmd, scan_cmd

    emulator_cmd.add_command(sub)
    scan_cmd.add_command(sub)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="silvia", description="SiLVIA ground-to-wall transition stack")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-vv for debug)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    _register_commands(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    level = logging.WARNING - 10 * min(args.verbose, 2)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    func: Callable[[argparse.Namespace], int] = args.func
    try:
        return func(args)
    except SilviaError as e:
        print(f"silvia {args.command}: error: {e}", file=sys.stderr)
        return getattr(e, "exit_code", EXIT_BAD_INPUT)
    except KeyboardInterrupt:
        print(f"silvia {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
