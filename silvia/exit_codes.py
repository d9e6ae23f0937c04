"""Exit codes of every ``silvia`` subcommand, defined once so scripts can rely on them.

0 the job ran and its answer is positive; 1 the job ran but its answer is negative (infeasible
plan, plan that does not verify, no servo answered); 2 bad input (file, flag, value: nothing was
sent to a servo); 3 a round was aborted (the posture is held, torque on); 130 interrupted by the
operator (Ctrl+C, the shell's 128 + SIGINT convention); 141 the reader of stdout went away
(``silvia scan ... | head``; the shell's 128 + SIGPIPE convention).
"""

from __future__ import annotations

from enum import IntEnum

__all__ = ["ExitCode", "EXIT_OK", "EXIT_NEGATIVE", "EXIT_BAD_INPUT", "EXIT_ABORTED", "EXIT_INTERRUPTED", "EXIT_PIPE_CLOSED"]


class ExitCode(IntEnum):
    """Process exit status of a subcommand."""

    OK = 0
    NEGATIVE = 1
    BAD_INPUT = 2
    ABORTED = 3
    INTERRUPTED = 130
    PIPE_CLOSED = 141


EXIT_OK = ExitCode.OK
EXIT_NEGATIVE = ExitCode.NEGATIVE
EXIT_BAD_INPUT = ExitCode.BAD_INPUT
EXIT_ABORTED = ExitCode.ABORTED
EXIT_INTERRUPTED = ExitCode.INTERRUPTED
EXIT_PIPE_CLOSED = ExitCode.PIPE_CLOSED
