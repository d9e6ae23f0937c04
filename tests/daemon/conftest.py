"""Daemon test fixtures: a ``silvia daemon`` subprocess on a private socket, killed at the end."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from daemon_helpers import ROOT, daemon_env


@pytest.fixture
def short_tmp():
    """A short folder (Unix socket paths are limited to 107 bytes)."""
    d = Path(tempfile.mkdtemp(prefix="svd-", dir="/tmp"))
    os.chmod(d, 0o700)
    yield d
    shutil.rmtree(d, ignore_errors=True)


class DaemonProc:
    def __init__(self, args: list[str], tmp: Path, sock: Path):
        self.sock = sock
        self.log = open(tmp / f"daemon-{time.monotonic_ns()}.log", "w+")
        self.proc = subprocess.Popen([sys.executable, "-m", "silvia.cli", "daemon", *args, "--socket", str(sock)],
                                     stdout=self.log, stderr=subprocess.STDOUT, env=daemon_env(tmp), cwd=str(tmp))
        deadline = time.monotonic() + 90
        while not sock.exists():
            if self.proc.poll() is not None or time.monotonic() > deadline:
                raise AssertionError(f"daemon did not come up (rc {self.proc.poll()}):\n{self.output()}")
            time.sleep(0.05)

    def output(self) -> str:
        self.log.flush()
        self.log.seek(0)
        return self.log.read()

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(30)
        self.log.close()


@pytest.fixture
def start_daemon(short_tmp):
    started: list[DaemonProc] = []

    def start(*args: str, sock: Path | None = None) -> DaemonProc:
        d = DaemonProc(list(args), short_tmp, sock or short_tmp / "d.sock")
        started.append(d)
        return d

    yield start
    for d in started:
        d.stop()


@pytest.fixture(scope="session")
def plan_file(tmp_path_factory):
    from tests.shared_solves import plan_file as shared_plan_file

    return shared_plan_file(tmp_path_factory.mktemp("daemon-plan"), "parallel-wall", "--starts", "3")
