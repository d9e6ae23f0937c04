"""`silvia scan ... | head`: a reader that stops early is no error and no traceback."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_scan_into_head_has_no_broken_pipe_traceback(emu) -> None:
    cmd = f"{sys.executable} -m silvia.cli scan --port {emu.port} --ids 1-36 | head -n 1"
    proc = subprocess.run(cmd, shell=True, capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert proc.stdout.strip(), proc.stderr
    assert "BrokenPipeError" not in proc.stderr and "Traceback" not in proc.stderr, proc.stderr


def test_a_closed_stdout_ends_the_command_quietly() -> None:
    """Whatever the subcommand: many lines into `head -n 1` end with exit 141, nothing on stderr."""
    code = ("import sys; from silvia import cli; from silvia.commands import verify_cmd;"
            "verify_cmd.run = lambda a: [print('line', i) for i in range(200000)] and 0;"
            "sys.exit(cli.main(['verify', 'x.yaml']))")
    proc = subprocess.run(f"{sys.executable} -c \"{code}\" | head -n 1; exit ${{PIPESTATUS[0]}}", shell=True,
                          executable="/bin/bash", capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert proc.stdout == "line 0\n"
    assert proc.stderr == "" and proc.returncode == 141, proc.stderr
