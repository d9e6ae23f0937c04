#!/usr/bin/env python3
"""The steps scenario's left-leg reach radius, measured (issue 10; the paper's Section III-B).

The paper lowers Delta_FK of the sphere reach constraint for the left legs "until the leg is
unable to reach the desired positions on the wall in one step". This script measures what that
means for SiLVIA's geometry in parallel-wall-steps (silvia.leg_reach, ``reach_radius_per_leg``):

1. ``geometry``: per left leg, the toe-to-hip distance of its initial (ground) toe and of its wall
   goal in the initial body pose (round 0, the pose of the ground stance). A radius below the
   first makes the scenario itself invalid (round 0 is given); the goal lies outside the sphere
   of that pose for every radius below the second: the largest radius at which the leg cannot
   reach its goal "from its ground stance pose" is just below it.
2. ``goal``: the smallest common left-leg radius at which the goal stance can stand at all (one
   static round, CasADi + IPOPT: every toe on its goal by exact kinematics within the joint
   limits, equilibrium, friction cones mu/S_mu, torques tau_max/S_tau; minimise the largest
   left-leg toe-to-hip distance), from a few body starts. No plan exists below it.
3. ``m2``: the free search at M = 2 with the per-leg foot step limit removed and the radius on LF,
   LM and LR (at M = 2 every leg moves exactly once: a converged, safe plan means every left leg
   reaches its wall goal in one step at that radius). Same call as ``silvia plan``.

Usage: python scripts/steps_reach_radius.py [--parts geometry,goal,m2] [--radii 0.367,0.40,0.415]
       [--starts 8]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import resource
import sys
import time

import casadi as ca
import numpy as np

from planner.select import select_candidates
from planner.solve import plan_transition
from silvia.kinematics import RobotKinematics, rpy_to_matrix
from silvia.leg_reach import hip_world
from silvia.scenario import load_scenario

LEFT = ("LF", "LM", "LR")


def _cpu() -> float:
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def geometry(sc) -> None:
    for leg in LEFT:
        h = hip_world(sc.robot, leg, sc.initial_com, sc.initial_rpy)
        d0 = np.linalg.norm(np.asarray(sc.initial_feet[leg].p) - h)
        dg = np.linalg.norm(np.asarray(sc.goal_feet[leg].p) - h)
        print(f"geometry {leg}: initial toe {d0:.4f} m from the hip in the initial pose, wall goal {dg:.4f} m "
              f"(goal outside the sphere of that pose for r < {dg:.4f}; the scenario needs r >= {d0:.4f})")


def goal_min_radius(sc, starts: int = 5) -> float:
    """Smallest max left-leg |goal toe - hip| over the goal stances that stand (see the docstring)."""
    robot, pl = sc.robot, sc.planner
    kin = RobotKinematics(robot)
    legs = list(robot.leg_names)
    surf = {s.name: s for s in sc.surfaces}
    c, rpy, t = ca.SX.sym("c", 3), ca.SX.sym("rpy", 3), ca.SX.sym("t")
    R = rpy_to_matrix(rpy)
    com_b = ca.DM(robot.com)
    qs = [ca.SX.sym(f"q{leg}", len(robot.leg(leg).joints)) for leg in legs]
    fs = [ca.SX.sym(f"f{leg}", 3) for leg in legs]  # contact frame (t1, t2, n), N
    g, lbg, ubg = [], [], []
    ftot, mtot = ca.DM.zeros(3), ca.DM.zeros(3)
    tau_lim = robot.tau_max / pl.s_tau
    for i, leg in enumerate(legs):
        goal = ca.DM(sc.goal_feet[leg].p)
        s = surf[sc.goal_feet[leg].surface]
        fw = ca.mtimes(ca.DM(s.rotation), fs[i])
        toe = c + ca.mtimes(R, kin[leg].fk(qs[i]) - com_b)
        g.append(toe - goal); lbg += [0.0] * 3; ubg += [0.0] * 3
        mu = s.mu / pl.s_mu
        g.append(mu ** 2 * fs[i][2] ** 2 - fs[i][0] ** 2 - fs[i][1] ** 2); lbg.append(0.0); ubg.append(np.inf)
        tau = ca.mtimes(kin[leg].jacobian(qs[i]).T, ca.mtimes(R.T, fw))
        g.append(tau); lbg += [-tau_lim] * tau.shape[0]; ubg += [tau_lim] * tau.shape[0]
        if leg in LEFT:
            hip = c + ca.mtimes(R, ca.DM(robot.leg(leg).mount_xyz) - com_b)
            g.append(t - ca.sumsqr(goal - hip)); lbg.append(0.0); ubg.append(np.inf)
        ftot = ftot + fw
        mtot = mtot + ca.cross(goal - c, fw)
    g.append(ftot - ca.DM([0.0, 0.0, robot.mass * robot.gravity])); lbg += [0.0] * 3; ubg += [0.0] * 3
    g.append(mtot); lbg += [0.0] * 3; ubg += [0.0] * 3
    x = ca.vertcat(c, rpy, t, *qs, *fs)
    solver = ca.nlpsol("goal_radius", "ipopt", {"x": x, "f": t, "g": ca.vertcat(*g)},
                       {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.max_iter": 1000})
    lbx, ubx = [-1.0] * 3 + [-0.6] * 3 + [0.0], [1.0] * 3 + [0.6] * 3 + [1.0]
    for leg in legs:
        lbx += list(kin[leg].lower); ubx += list(kin[leg].upper)
    for leg in legs:
        lbx += [-1e3, -1e3, 0.0]; ubx += [1e3, 1e3, 1e3]
    best = np.inf
    for k in range(starts):
        dy = 0.1 * k / max(starts - 1, 1)
        com0 = np.array([0.0, dy, 0.18])
        q0 = []
        for leg in legs:
            target = rpy_to_matrix(np.zeros(3)).T @ (np.asarray(sc.goal_feet[leg].p) - com0) + np.asarray(robot.com)
            q, _ = kin[leg].ik_batch(target[None])
            q0 += list(q[0])
        x0 = list(com0) + [0.0] * 3 + [0.2] + q0 + [0.0, 0.0, robot.mass * robot.gravity / 6] * 6
        sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        st = solver.stats()
        if st["success"]:
            r = float(np.sqrt(float(sol["f"])))
            xs = np.asarray(sol["x"]).ravel()
            print(f"goal: start {k} (COM y {dy:.3f}): r_min {r:.4f} m, body {np.round(xs[:3], 4)}, "
                  f"rpy {np.round(xs[3:6], 4)} ({st['iter_count']} it)")
            best = min(best, r)
        else:
            print(f"goal: start {k}: {st['return_status']}")
    print(f"goal: the goal stance stands only for a left-leg radius >= {best:.4f} m")
    return best


def m2(sc, radii: list[float], starts: int) -> None:
    base = sc
    for r in radii:
        sl = dataclasses.replace(base.planner.step_limits, foot_per_leg=())
        s = base.with_settings(step_limits=sl, reach_radius_per_leg=tuple((leg, r) for leg in LEFT), rounds=2,
                               starts=starts)
        t0, c0 = time.perf_counter(), _cpu()
        res = plan_transition(s, diagnose=False)
        sel = select_candidates(s, res)
        ok, its = sum(x.success for x in res.starts), sum(x.iterations for x in res.starts)
        b = sel.best
        what = ("no safe plan" if b is None else
                f"recommended {b.candidate.sequence.name} ({' / '.join(' '.join(x) for x in b.candidate.sequence.lifted)}), "
                f"least margin {min(b.margins):.3f}")
        print(f"m2: r = {r:.4f}: {ok}/{len(res.starts)} converged, {its} iterations, {time.perf_counter() - t0:.1f} s "
              f"wall, {_cpu() - c0:.1f} s CPU; {what}; {len(sel.ranked)} safe, {len(sel.below)} below the margin, "
              f"{len(sel.rejected)} failed verify", flush=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--parts", default="geometry,goal,m2")
    ap.add_argument("--radii", default="0.367,0.38,0.40,0.415,0.44")
    ap.add_argument("--starts", type=int, default=8)
    ap.add_argument("--scenario", default="parallel-wall-steps")
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.1f} / {os.getloadavg()[1]:.1f} (1 / 5 min), {os.cpu_count()} CPUs")
    sc = load_scenario(args.scenario)
    parts = args.parts.split(",")
    if "geometry" in parts:
        geometry(sc)
    if "goal" in parts:
        goal_min_radius(sc)
    if "m2" in parts:
        m2(sc, [float(x) for x in args.radii.split(",")], args.starts)
    print(f"load average {os.getloadavg()[0]:.1f} at the end")
    return 0


if __name__ == "__main__":
    sys.exit(main())
