"""Margins of the postures between a plan's rounds, as the pre-motion gate checks them.

For each plan file: the least joint gap to a limit, the least reach slack and the largest torque
use over the samples no round contains (the transfer, lift, carry, place, press and the idle toes'
clear/touch), for all legs and for the swinging legs only (:func:`silvia.execution.transfer_margins`),
with the executor settings ``silvia run`` uses (silvia/config/executor.yaml: obstacle clearance,
idle standoff, place force). This is the table in docs/execution.md, "Margins of the bundled
scenarios' recommended plans".

    PYTHONPATH=. python scripts/transfer_margins.py out/*.plan.yaml
"""
from __future__ import annotations

import argparse
import math
import os
import time
from pathlib import Path

from silvia.execution.config import load_executor_config
from silvia.execution.path import TrajectoryOptions
from silvia.execution.transfer import transfer_margins
from silvia.plan import load_plan


def _options() -> TrajectoryOptions:
    cfg = load_executor_config()
    return TrajectoryOptions(obstacle_clearance_m=cfg.swing.obstacle_clearance_m,
                             idle_standoff_m=cfg.swing.idle_standoff_m,
                             place_force_n=cfg.swing.place_force_n,
                             contact_torque_tol_nm=cfg.contact_torque.tolerance_nm)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("plans", nargs="+", type=Path)
    args = ap.parse_args()
    opt = _options()
    print(f"load average {os.getloadavg()[0]:.2f}; place_force_n {opt.place_force_n:g} N, "
          f"idle_standoff_m {opt.idle_standoff_m:g}, obstacle_clearance_m {opt.obstacle_clearance_m:g}")
    print("| plan (sequence) | joint gap, all / movers | reach slack all / movers | torque use all / movers "
          "| IK failures | CPU |")
    print("|---|---|---|---|---|---|")
    for path in args.plans:
        plan = load_plan(path)
        t0 = time.process_time()
        a = transfer_margins(plan, plan.robot, opt)
        m = transfer_margins(plan, plan.robot, opt, movers_only=True)
        cpu = time.process_time() - t0
        if a is None or m is None:
            print(f"| {path.name} ({plan.sequence}) | no rounds | | | | |")
            continue
        print(f"| {path.name} ({plan.sequence}) | {math.degrees(a.joint_limit_rad):.1f}° / "
              f"{math.degrees(m.joint_limit_rad):.1f}° | {a.reach_slack_m * 1e3:.1f} / {m.reach_slack_m * 1e3:.1f} mm "
              f"| {a.torque_use:.3f} / {m.torque_use:.3f} | {a.ik_failures} | {cpu:.2f} s |")
        print(f"|   tightest at | {a.joint_limit_at} | {a.reach_at} | {a.torque_at} | | |")


if __name__ == "__main__":
    main()
