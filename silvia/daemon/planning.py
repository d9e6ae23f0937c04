"""``plan`` requests: solve AND check in a separate, lower-priority process.

Neither the solve nor the checks a plan goes through before it may move the robot (parsing the
plan file, ``silvia verify``, the execution gate, the trajectory build) run in the daemon's
process: they are pure Python for the most part and would hold the interpreter lock (the GIL)
that the control loop needs every tick (measured: ~1.2 s of checks delayed hold ticks by up to
the 5 ms switch interval). The worker (:mod:`silvia.daemon.plan_worker`) writes the plan file
atomically, runs :class:`silvia.daemon.checks.PlanChecker` on it and sends back its report and
the pickled, checked ``(plan, prepared)``. The daemon unpickles it (about 1 ms) only when it can
load the plan now; while a round is held or running it keeps the report and the file only.
"""

from __future__ import annotations

import json
import os
import pickle
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from silvia.daemon.protocol import plan_cli_args
from silvia.errors import SilviaError

__all__ = ["PlanFailed", "PlanResult", "WorkerPlanner"]


class PlanFailed(SilviaError):
    """The solve found no plan (the reason from ``silvia plan``), timed out, or crashed."""


@dataclass(frozen=True)
class PlanResult:
    """What the worker sent back. ``ok``: the plan is written and passed every check."""

    path: Path | None
    report: dict[str, Any]
    blob: bytes | None = None

    @property
    def ok(self) -> bool:
        return bool(self.report.get("ok")) and self.blob is not None

    def load(self) -> tuple[Any, Any]:
        """The checked ``(plan, prepared)`` (unpickled from our own worker: same code, same user)."""
        if self.blob is None:
            raise PlanFailed(f"no checked plan to load: {self.report.get('reason')}")
        return pickle.loads(self.blob)


class WorkerPlanner:
    """Callable ``planner(scenario, settings) -> PlanResult``; raises :class:`PlanFailed` when the
    worker timed out or crashed (a negative answer is a PlanResult with ``ok`` False)."""

    def __init__(self, out_dir: Path, *, timeout_s: float, niceness: int, workers: int = 1,
                 robot: str = "silvia", executor_config: Path | None = None, scheduler: str = "other",
                 own_session: bool = False):
        self.out_dir = out_dir
        self.workers = workers
        self.timeout_s = timeout_s
        self.niceness = niceness
        self.robot = robot
        self.executor_config = executor_config
        self.scheduler = scheduler
        self.own_session = own_session
        self._running: subprocess.Popen[bytes] | None = None

    def stop(self) -> None:
        """Stop a worker that is still solving (the daemon is shutting down; in its own session the
        worker would not get the terminal's signals and would finish for nobody)."""
        proc = self._running
        if proc is not None and proc.poll() is None:
            proc.kill()

    def command(self, scenario: str, settings: dict[str, Any], out: Path) -> list[str]:
        cmd = [sys.executable, "-m", "silvia.daemon.plan_worker", "--robot", self.robot, "-o", str(out)]
        if self.executor_config is not None:
            cmd += ["--executor-config", str(self.executor_config)]
        return cmd + ["--", *plan_cli_args(scenario, settings), "--workers", str(self.workers)]

    def __call__(self, scenario: str, settings: dict[str, Any]) -> PlanResult:
        stem = Path(scenario).stem if scenario.endswith((".yaml", ".yml")) else Path(scenario).name
        out = self.out_dir / f"{stem}-{time.strftime('%Y%m%dT%H%M%S')}-{os.getpid()}.plan.yaml"
        nice = self.niceness
        policy = {"other": getattr(os, "SCHED_OTHER", None), "batch": getattr(os, "SCHED_BATCH", None),
                  "idle": getattr(os, "SCHED_IDLE", None)}[self.scheduler]

        own = self.own_session

        def lower_priority() -> None:  # in the child, before exec (never above the daemon's priority)
            if policy is not None and hasattr(os, "sched_setscheduler"):
                os.sched_setscheduler(0, policy, os.sched_param(0))
            os.nice(nice)

        popen = subprocess.Popen(self.command(scenario, settings, out), stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, preexec_fn=lower_priority, start_new_session=own,
                                 env={**os.environ, "PYTHONPATH": os.pathsep.join(
                                     p for p in [str(Path(__file__).resolve().parents[2]),
                                                 os.environ.get("PYTHONPATH", "")] if p)})
        self._running = popen
        try:
            stdout, stderr = popen.communicate(timeout=self.timeout_s)
        except subprocess.TimeoutExpired:
            popen.kill()
            popen.communicate()
            raise PlanFailed(f"planning {scenario} took longer than {self.timeout_s:g} s (planning.timeout_s); "
                             "the worker was stopped") from None
        finally:
            self._running = None
        proc = subprocess.CompletedProcess(popen.args, popen.returncode, stdout, stderr)
        head, _, blob = proc.stdout.partition(b"\n")
        try:
            report = json.loads(head)
        except ValueError:
            err = proc.stderr.decode(errors="replace").strip()
            raise PlanFailed(f"planning {scenario} failed (exit {proc.returncode}): "
                             f"{err.splitlines()[-1] if err else 'the worker sent no report'}") from None
        path = Path(report["plan"]) if report.get("plan") else None
        if report.get("ok") and proc.returncode == 0 and blob:
            return PlanResult(path, report, blob)
        return PlanResult(path, {**report, "ok": False})
