#!/usr/bin/env python3
"""max||J(q)^T||_inf of the robot's legs over their joint limits, next to the stored constant.

||J^T||_inf is the largest absolute row sum of J^T, i.e. the largest L1 norm of a Jacobian column
(the toe velocity per unit speed of one joint). It depends on the frame the Jacobian is expressed
in; this script reports it in the leg's mount frame and in the body frame. A dense grid over the
joint box finds the region of the maximum, then a bounded local optimisation (scipy) refines it.

Usage: python scripts/max_jt.py [ROBOT] [--grid N]
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
from scipy.optimize import minimize

from silvia.kinematics import RobotKinematics, rpy_to_matrix
from silvia.robot import load_robot


def jt_inf(jac: np.ndarray) -> np.ndarray:
    """||J^T||_inf for a batch of Jacobians (..., 3, n)."""
    return np.abs(jac).sum(axis=-2).max(axis=-1)


def leg_max(kin, leg, grid: int, frame: str) -> tuple[float, np.ndarray]:
    lk = kin[leg.name]
    rot = rpy_to_matrix(np.asarray(leg.mount_rpy)).T if frame == "mount" else np.eye(3)
    axes = [np.linspace(lo, hi, grid) for lo, hi in zip(lk.lower, lk.upper)]
    qs = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, lk.n)
    vals = jt_inf(rot @ lk.jacobian(qs))
    q0 = qs[int(np.argmax(vals))]
    res = minimize(lambda q: -float(jt_inf(rot @ lk.jacobian(q))), q0, method="Powell",
                   bounds=list(zip(lk.lower, lk.upper)))
    best = max(float(vals.max()), -float(res.fun))
    return best, (res.x if -res.fun >= vals.max() else q0)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("robot", nargs="?", default="silvia")
    ap.add_argument("--grid", type=int, default=41, help="grid points per joint")
    args = ap.parse_args(argv)
    robot = load_robot(args.robot)
    kin = RobotKinematics(robot)
    print(f"robot {robot.name}: stored max||J^T||_inf = {robot.max_jt_inf:.4f} m (the paper's 963.5 mm)")
    print(f"{'leg':<5} {'mount frame [m]':>16} {'body frame [m]':>16}   q at the body-frame maximum [deg]")
    overall = {"mount": 0.0, "body": 0.0}
    for leg in robot.legs:
        vm, _ = leg_max(kin, leg, args.grid, "mount")
        vb, qb = leg_max(kin, leg, args.grid, "body")
        overall["mount"] = max(overall["mount"], vm)
        overall["body"] = max(overall["body"], vb)
        print(f"{leg.name:<5} {vm:>16.4f} {vb:>16.4f}   {np.round(np.degrees(qb), 1).tolist()}")
    for frame, val in overall.items():
        print(f"max over legs, {frame} frame: {val:.4f} m = {val / robot.max_jt_inf:.3f} x the stored constant")
    return 0


if __name__ == "__main__":
    sys.exit(main())
