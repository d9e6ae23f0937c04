"""``plan`` requests: ``silvia plan`` in a separate, lower-priority process.

The solve never runs in the daemon's process, so it cannot stall the control loop's interpreter
(the GIL) and, niced, it yields the CPU to it. The worker writes the plan atomically (as
``silvia plan -o`` always does); the daemon then loads the file through the same checks as a
``load``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from silvia.daemon.protocol import plan_cli_args
from silvia.errors import SilviaError

__all__ = ["PlanFailed", "WorkerPlanner"]


class PlanFailed(SilviaError):
    """The solve found no plan (the reason from ``silvia plan``), timed out, or crashed."""


class WorkerPlanner:
    """Callable ``planner(scenario, settings) -> Path`` of the written plan."""

    def __init__(self, out_dir: Path, *, timeout_s: float, niceness: int, workers: int = 1):
        self.out_dir = out_dir
        self.workers = workers
        self.timeout_s = timeout_s
        self.niceness = niceness

    def __call__(self, scenario: str, settings: dict[str, Any]) -> Path:
        stem = Path(scenario).stem if scenario.endswith((".yaml", ".yml")) else Path(scenario).name
        out = self.out_dir / f"{stem}-{time.strftime('%Y%m%dT%H%M%S')}-{os.getpid()}.plan.yaml"
        cmd = [sys.executable, "-m", "silvia.cli", "plan", *plan_cli_args(scenario, settings), "--workers", str(self.workers),
               "-o", str(out), "--json"]
        nice = self.niceness

        def lower_priority() -> None:  # in the child, before exec
            os.nice(nice)

        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=self.timeout_s,
                                  preexec_fn=lower_priority, env={**os.environ, "PYTHONPATH": os.pathsep.join(
                                      p for p in [str(Path(__file__).resolve().parents[2]),
                                                  os.environ.get("PYTHONPATH", "")] if p)})
        except subprocess.TimeoutExpired:
            raise PlanFailed(f"planning {scenario} took longer than {self.timeout_s:g} s (planning.timeout_s); "
                             "the worker was stopped") from None
        if proc.returncode == 0 and out.is_file():
            return out
        reason = proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else ""
        try:
            info = json.loads(proc.stdout.strip().splitlines()[-1])
            reason = info.get("reason") or info.get("status") or reason
        except (ValueError, IndexError):
            pass
        raise PlanFailed(f"planning {scenario} failed (exit {proc.returncode}): {reason or 'no reason given'}")
