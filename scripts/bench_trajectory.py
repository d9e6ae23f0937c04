"""Trajectory building and sampling cost on a parallel-wall plan.

    PYTHONPATH=$PWD python scripts/bench_trajectory.py [PLAN.yaml] [--samples N] [--repeat R]

Without a plan, plans the parallel wall with the tripod sequence first (about 1 s). Prints the
build time (gate + VJM + phases + checks) and the cost of one sample(t): median, p99 and max over
R batches of N random times (medians of the batch statistics).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from drivers.servo_map import load_servo_map
from silvia.cli import main as silvia_main
from silvia.execution import build_round_trajectories, check_plan_for_execution, joint_stiffness
from silvia.execution.timing import measure_sampling
from silvia.plan import load_plan
from silvia.robot import bundled_robot_path, load_robot


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("plan", nargs="?", help="a plan file (default: plan the tripod parallel wall)")
    ap.add_argument("--samples", type=int, default=5000)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(args.plan) if args.plan else Path(tmp) / "pw.yaml"
        if not args.plan:
            rc = silvia_main(["plan", "parallel-wall", "--sequence", "LF LR RM / LM RF RR", "--workers", "1", "-o", str(path)])
            if rc != 0:
                raise SystemExit(rc)
        plan = load_plan(path)
    robot = load_robot("silvia")
    servo_map = load_servo_map(bundled_robot_path("silvia"))
    stiffness = joint_stiffness(servo_map)
    builds = []
    for _ in range(3):
        t0 = time.perf_counter()
        check_plan_for_execution(plan, robot, servo_map)
        trajs = build_round_trajectories(plan, stiffness, robot, servo_map)
        builds.append(time.perf_counter() - t0)
    print(f"plan: {plan.sequence}, {len(trajs)} rounds, {sum(t.duration_s for t in trajs):.2f} s of motion, "
          f"phases {[len(t.phases) for t in trajs]}")
    print(f"gate + build: median {statistics.median(builds):.3f} s over {len(builds)} builds")
    runs = [measure_sampling(trajs, args.samples, seed=k) for k in range(args.repeat)]
    med = statistics.median(r.median_us for r in runs)
    p99 = statistics.median(r.p99_us for r in runs)
    mx = max(r.max_us for r in runs)
    print(f"sample(t): median {med:.1f} us, p99 {p99:.1f} us, max {mx:.1f} us "
          f"({args.repeat} x {args.samples} random times)")


if __name__ == "__main__":
    main()
