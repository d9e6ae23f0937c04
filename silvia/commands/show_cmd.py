"""``silvia show``: a plan as a rerun recording (3D round by round, and the paper's Fig. 4 view)."""

from __future__ import annotations

import argparse
import logging
from pathlib import Path
from typing import Any

from silvia.exit_codes import EXIT_NEGATIVE, EXIT_OK

__all__ = ["add_command", "run"]

logger = logging.getLogger(__name__)


def add_command(sub: Any) -> None:
    p = sub.add_parser("show", help="write a plan as a rerun recording (.rrd) or show it in the viewer",
                       description="Draw the plan round by round: surfaces, body, legs, toes, contact forces coloured "
                       "by friction use, the support polygon; and per leg the normal force and toe height over the "
                       "rounds (the paper's Fig. 4). Open the file with: rerun FILE.rrd")
    p.add_argument("plan", type=Path, help="a silvia-plan/1 YAML file")
    p.add_argument("-o", "--output", type=Path, default=None,
                   help="recording to write (default: the plan's name with .rrd next to it)")
    p.add_argument("--spawn", action="store_true", help="also open the rerun viewer on the recording")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from silvia.plan import load_plan
    from silvia.recording import record_plan

    plan = load_plan(args.plan)
    out = args.output or args.plan.with_suffix(".rrd")
    record_plan(plan, out)
    print(f"{out}: {len(plan.rounds)} rounds (sequence {plan.sequence}); open it with: rerun {out}")
    if args.spawn:
        import shutil
        import subprocess
        import sys

        beside = Path(sys.executable).with_name("rerun")  # the viewer installed with rerun-sdk in this venv
        viewer = str(beside) if beside.exists() else (shutil.which("rerun") or "rerun")
        try:
            subprocess.Popen([viewer, str(out)], start_new_session=True)
        except OSError as e:
            print(f"silvia show: could not start the rerun viewer ({e}); open the file with: rerun {out}")
            return EXIT_NEGATIVE
    return EXIT_OK
