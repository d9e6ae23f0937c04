"""Before motion: every sampled posture of a phase is checked against the same limits as silvia verify.

Batched over the samples of the phase's spline (the per-tick evaluator itself): joint limits of
the expected and goal postures, contacts held in place, swing toes on their path and outside the
surfaces, toes and leg links (femur, tibia) outside the obstacle volumes, forces in the friction
cones, joint torques within tau_max/S_tau and the pairs' stall torque, loaded legs away from
singular postures, the body held by its contacts, equilibrium.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from silvia.bartoe import bar_toe_of
from silvia.kinematics import LegKinematics, RobotKinematics, rpy_to_matrix
from silvia.obstacles import Obstacle, leg_link_segments
from silvia.plan import Plan
from silvia.robot import BarToe, MotionLimits, Robot
from silvia.scenario import Surface

from .path import TimedPhase, TrajectoryOptions, min_jerk
from .vjm import body_stiffness

__all__ = ["BuildContext", "angular_jacobians", "check_path", "surface_at", "unheld_motion"]

ToesOfS = Callable[[float], dict[str, np.ndarray]]

@dataclass
class BuildContext:
    plan: Plan
    robot: Robot
    kin: RobotKinematics
    k: np.ndarray
    sat: np.ndarray
    limits: MotionLimits
    opt: TrajectoryOptions
    slices: dict[str, slice]
    lower: np.ndarray
    upper: np.ndarray
    joint_names: tuple[str, ...]
    reasons: list[str] = field(default_factory=list)


def angular_jacobians(lk: LegKinematics, rot: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(last link's rotation (N, 3, 3), its angular Jacobian J_w (N, 3, n)), world, at the body
    orientations ``rot`` (N, 3, 3) and joint angles ``q`` (N, n): a bar toe's axis and torque."""
    frames = [lk.tip_frame(qi) for qi in q]
    return rot @ np.array([f[0] for f in frames]), rot @ np.array([f[1] for f in frames])


def _bar_rows(jp: np.ndarray, jw: np.ndarray, r: np.ndarray, across: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Rows (N, 2, 6) of the body twists x = (d, w) a flat, loaded bar blocks: the joints follow the
    pinned toe, dq = -J_p^-1 (d + w × r), and the bar turns by w + J_w dq, which its two end contacts
    resist across it (b) and about the normal (n); only the roll about its own axis is free."""
    n_s = jp.shape[0]
    g = np.zeros((n_s, 3, 6))
    g[:, :, :3] = np.eye(3)
    rx = np.zeros((n_s, 3, 3))
    rx[:, 0, 1], rx[:, 0, 2], rx[:, 1, 0], rx[:, 1, 2], rx[:, 2, 0], rx[:, 2, 1] = -r[:, 2], r[:, 1], r[:, 2], -r[:, 0], -r[:, 1], r[:, 0]
    g[:, :, 3:] = -rx
    turn = -jw @ np.linalg.solve(jp, g)
    turn[:, :, 3:] += np.eye(3)
    return np.stack([np.einsum("ni,nij->nj", across, turn), np.einsum("i,nij->nj", normal, turn)], axis=1)


def surface_at(plan: Plan, p: np.ndarray, tol: float) -> Surface | None:
    best = None
    for s in plan.surfaces:
        d = abs(float(s.distance(p)))
        if d <= tol and s.contains(p, tol=tol) and (best is None or d < best[0]):
            best = (d, s)
    return None if best is None else best[1]


def check_path(ctx: BuildContext, where: str, tp: TimedPhase, contacts: dict[str, Surface], duration: float,
                t0: float, toes_of_s: ToesOfS) -> None:
    """Every sampled posture: limits, contacts held, swing toes outside surfaces, statics of the forces.

    Evaluated on the spline itself (``check_oversampling`` points per waypoint interval), batched
    over the samples. The first sample of each kind of violation is reported.
    """
    opt, plan, robot = ctx.opt, ctx.plan, ctx.robot
    prm = plan.parameters
    tau_lim = prm.tau_max / prm.s_tau
    mg = robot.weight
    eq_tol = prm.force_threshold * mg * len(robot.legs)
    path = tp.path
    n = path.n
    u = np.linspace(0.0, 1.0, (path.waypoints.shape[0] - 1) * opt.check_oversampling + 1)
    qq = np.array([path.eval(float(x)) for x in u])  # (N, 2n), the per-tick evaluator itself
    s = min_jerk(u)
    com = path.c0 + s[:, None] * path.dc
    rot = rpy_to_matrix(path.r0 + s[:, None] * path.dr)  # (N, 3, 3)
    forces = path.f0 + s[:, None, None] * path.df  # (N, L, 3)
    torques = path.t0 + s[:, None, None] * path.dt  # (N, L, 3): bar toes' contact torques
    bar_rows: dict[str, np.ndarray] = {}
    intended = [toes_of_s(float(x)) for x in s]
    found: dict[str, str] = {}

    def bad(key: str, mask: np.ndarray, text) -> None:
        idx = np.nonzero(mask)[0]
        if idx.size and key not in found:
            i = int(idx[0])
            found[key] = f"{where}, t = {t0 + u[i] * duration:.3f} s ({u[i] * 100:.0f} %): {text(i)}"

    for label, q in (("expected", qq[:, :n]), ("goal", qq[:, n:])):
        over = np.maximum(ctx.lower - q, q - ctx.upper)
        for k in range(n):
            bad(f"limit {label} {k}", over[:, k] > opt.joint_tol_rad,
                lambda i, k=k, q=q, over=over: f"{label} {ctx.joint_names[k]} = {math.degrees(q[i, k]):.2f} deg is "
                f"{math.degrees(over[i, k]):.2f} deg outside its limits")
    ftot = forces.sum(axis=1) + np.array([0.0, 0.0, -mg])
    mtot = np.zeros_like(ftot)
    stiff: dict[str, np.ndarray] = {}
    toes: dict[str, np.ndarray] = {}
    for li, leg in enumerate(robot.leg_names):
        sl = ctx.slices[leg]
        q = qq[:, :n][:, sl]
        lk = ctx.kin[leg]
        toe = np.einsum("nij,nj->ni", rot, lk.fk(q) - np.asarray(robot.com)) + com
        toes[leg] = toe
        f = forces[:, li]
        tc = torques[:, li]
        mtot += np.cross(toe - com, f) + tc
        if leg in contacts:
            drift = np.linalg.norm(toe - toe[0], axis=1)
            bad(f"drift {leg}", drift > opt.contact_drift_m,
                lambda i: f"{leg} contact toe drifts {drift[i] * 1000:.2f} mm (tolerance {opt.contact_drift_m * 1000:.2f} mm)")
        else:
            dev = np.linalg.norm(toe - np.array([t[leg] for t in intended]), axis=1)
            bad(f"path {leg}", dev > opt.swing_path_tol_m,
                lambda i: f"swing toe {leg} leaves its path by {dev[i] * 1000:.1f} mm (tolerance "
                f"{opt.swing_path_tol_m * 1000:.1f} mm)")
            for srf in plan.surfaces:
                if srf.bounds is None:
                    d = srf.distance(toe)
                    bad(f"pen {leg} {srf.name}", d < -opt.contact_tol_m,
                        lambda i, d=d, srf=srf: f"swing toe {leg} is {-d[i] * 1000:.1f} mm inside {srf.name}")
        for link, o, depth in _obstacle_depths(ctx, leg, rot, com, q):
            bad(f"obstacle {leg} {link} {o.name}", depth > opt.obstacle_tol_m,
                lambda i, link=link, o=o, depth=depth: f"{leg} {link} is {depth[i] * 1000:.1f} mm inside obstacle "
                f"{o.name!r} (tolerance {opt.obstacle_tol_m * 1000:.1f} mm)")
        jw = rot @ lk.jacobian(q)  # (N, 3, 3)
        smin = np.linalg.svd(jw, compute_uv=False)[:, -1]
        loaded = np.any(f != 0.0, axis=1)
        if leg in contacts:
            comp = jw @ (jw.transpose(0, 2, 1) / ctx.k[sl][None, :, None])  # J k^-1 J^T
            ok = smin >= ctx.limits.min_leg_singular_value_m
            kk = np.zeros_like(comp)
            kk[ok] = np.linalg.inv(comp[ok])
            stiff[leg] = kk
        if not loaded.any():
            continue
        bad(f"air {leg}", loaded & (leg not in contacts), lambda i: f"{leg} is loaded but not in contact")
        if leg not in contacts:
            continue
        srf = contacts[leg]
        fc = f @ srf.rotation  # contact frame (t1, t2, n)
        fn, ft = fc[:, 2], np.hypot(fc[:, 0], fc[:, 1])
        bad(f"friction {leg}", loaded & ((fn < -opt.friction_tol_n) | (ft > srf.mu / prm.s_mu * np.maximum(fn, 0.0) + opt.friction_tol_n)),
            lambda i: f"{leg} force leaves the friction cone mu/S_mu on {srf.name} (tangential {ft[i]:.2f} N, normal {fn[i]:.2f} N)")
        tau = np.einsum("nji,nj->ni", jw, f)  # J^T f
        bar = bar_toe_of(robot, leg)
        if bar is not None:
            _bar_samples(ctx, leg, bar, srf, rot, q, jw, toe - com, f, tc, loaded, tau, bar_rows, bad)
        for k, jn in enumerate(robot.leg(leg).joint_names):
            bad(f"torque {jn}", np.abs(tau[:, k]) > tau_lim + opt.torque_tol_nm,
                lambda i, k=k, jn=jn: f"{jn} needs {tau[i, k]:+.2f} N·m, limit tau_max/S_tau = {tau_lim:.2f} N·m")
            bad(f"sat {jn}", np.abs(tau[:, k]) > ctx.sat[sl][k],
                lambda i, k=k, jn=jn: f"{jn} needs {tau[i, k]:+.2f} N·m, beyond the pair's stall torque "
                f"{ctx.sat[sl][k]:.2f} N·m: the servo spring saturates")
        bad(f"sing {leg}", loaded & (smin < ctx.limits.min_leg_singular_value_m),
            lambda i: f"loaded leg {leg} is near a singular posture (sigma_min(J) = {smin[i] * 1000:.1f} mm, minimum "
            f"{ctx.limits.min_leg_singular_value_m * 1000:.1f} mm): its stiffness (J k^-1 J^T)^-1 is ill-posed")
    if opt.require_held_body:
        why = unheld_motion(ctx, com, toes, stiff, contacts, bar_rows)
        bad("held", why != "", lambda i: why[i])
    bad("equilibrium", (np.linalg.norm(ftot, axis=1) > eq_tol) | (np.linalg.norm(mtot, axis=1) > eq_tol),
        lambda i: f"forces out of equilibrium by {np.linalg.norm(ftot[i]):.3f} N, {np.linalg.norm(mtot[i]):.3f} N·m")
    ctx.reasons.extend(found.values())


def _obstacle_depths(ctx: BuildContext, leg: str, rot: np.ndarray, com: np.ndarray,
                     q: np.ndarray) -> list[tuple[str, Obstacle, np.ndarray]]:
    """Per obstacle, the depth of the leg's toe and of its links (femur, tibia) at every sample."""
    if not ctx.plan.obstacles:
        return []
    pts = ctx.kin[leg].chain_points(q)  # (N, n + 2, 3), body frame
    world = np.einsum("nij,nkj->nki", rot, pts - np.asarray(ctx.robot.com)) + com[:, None, :]
    links = leg_link_segments(world, ctx.robot.leg(leg).joint_names)
    lo, hi = world.reshape(-1, 3).min(axis=0), world.reshape(-1, 3).max(axis=0)
    out = []
    for o in ctx.plan.obstacles:
        v = np.asarray(o.vertices)
        if np.any(lo > v.max(axis=0) + ctx.opt.obstacle_tol_m) or np.any(hi < v.min(axis=0) - ctx.opt.obstacle_tol_m):
            continue  # the leg's bounding box over the phase misses the obstacle's: nothing can be inside
        out.append(("toe", o, o.depth(world[:, -1])))
        out.extend((link, o, o.segment_depths(a, b)) for link, a, b in links)
    return out


def unheld_motion(ctx: BuildContext, com: np.ndarray, toes: dict[str, np.ndarray], stiff: dict[str, np.ndarray],
                   contacts: dict[str, Surface], bar_rows: dict[str, np.ndarray] | None = None) -> np.ndarray:
    """Per sample, '' when the contacting legs' springs resist every body motion, else why not.

    The body stiffness H = sum G_i^T K_i G_i (:func:`silvia.execution.vjm.body_stiffness`) of the
    legs in contact must be positive definite: with two point contacts (or all on one line) the body
    turns about their line without deflecting a spring, an unstable inverted pendulum. A loaded bar
    toe blocks the body twists of ``bar_rows`` (:func:`_bar_rows`; its two end contacts hold it up to
    (L/2)·f_n, which the bar checks bound): H need only be positive definite on the twists they leave.
    """
    legs = " ".join(contacts) or "no leg"
    n_samples = com.shape[0]
    bar_rows = bar_rows or {}
    if bar_rows:
        return _unheld_with_bars(ctx, com, toes, stiff, contacts, bar_rows)
    if len(contacts) < 3:
        why = (f"the body is held by {legs} only: it can turn about their line without deflecting a spring "
               "and would tip (plan with a support of 3 or more legs, silvia plan --min-support 3)")
        return np.array([why] * n_samples, dtype=object)
    sc = np.diag([1.0, 1.0, 1.0] + [1.0 / ctx.opt.held_body_length_m] * 3)
    out = np.array([""] * n_samples, dtype=object)
    for i in range(n_samples):
        h = body_stiffness({leg: toes[leg][i] for leg in contacts}, {leg: stiff[leg][i] for leg in contacts}, com[i])
        ev = np.linalg.eigvalsh(sc @ (0.5 * (h + h.T)) @ sc)
        if ev[0] <= ctx.opt.held_body_rel_eig * ev[-1]:
            out[i] = f"the contacts {legs} leave a body motion unsprung (on one line, or near-singular legs): it would tip"
    return out


def _bar_samples(ctx: BuildContext, leg: str, bar: BarToe, srf: Surface, rot: np.ndarray, q: np.ndarray,
                 jp: np.ndarray, r: np.ndarray, f: np.ndarray, tc: np.ndarray, loaded: np.ndarray, tau: np.ndarray,
                 bar_rows: dict[str, np.ndarray], bad: Callable[..., None]) -> None:
    """A stance bar toe at every sample: its passive torque in the joints (J_w^T tau, added to
    ``tau``), flat and within what its two ends give (silvia.bartoe's limits, as silvia verify at the
    rounds), and, loaded, the body twists it blocks (``bar_rows``)."""
    opt = ctx.opt
    rtip, jw = angular_jacobians(ctx.kin[leg], rot, q)
    tau += np.einsum("nji,nj->ni", jw, tc)
    n = np.asarray(srf.normal, dtype=float)
    axis = rtip @ np.asarray(bar.axis, dtype=float)
    along = axis @ n
    a = axis - along[:, None] * n
    a /= np.maximum(np.linalg.norm(a, axis=1), 1e-12)[:, None]
    b = np.cross(n, a)
    tilt = np.arcsin(np.minimum(np.abs(along), 1.0))
    fn = f @ n
    roll, tip = np.einsum("ni,ni->n", tc, a), np.einsum("ni,ni->n", tc, b)
    flat = loaded & (tilt > bar.max_tilt + 1e-6)
    bad(f"bar tilt {leg}", flat, lambda i: f"{leg}'s bar is {math.degrees(tilt[i]):.2f} deg out of {srf.name}'s plane "
        f"(max_tilt {math.degrees(bar.max_tilt):.2f} deg): it stands on one end")
    tol = opt.contact_torque_tol_nm
    over = (np.abs(roll) > tol) | (np.abs(tip) > 0.5 * bar.length * np.maximum(fn, 0.0) + tol)
    bad(f"bar torque {leg}", over, lambda i: f"{leg}'s bar would have to give {roll[i]:+.3f} N·m about its own axis and "
        f"{tip[i]:+.3f} N·m across it, limits 0 and (L/2)·f_n = {0.5 * bar.length * max(fn[i], 0.0):.3f} N·m")
    held = loaded & ~flat & (fn > opt.friction_tol_n)
    if held.any():
        rows = _bar_rows(jp, jw, r, b, n)
        rows[~held] = 0.0
        bar_rows[leg] = rows


def _unheld_with_bars(ctx: BuildContext, com: np.ndarray, toes: dict[str, np.ndarray], stiff: dict[str, np.ndarray],
                      contacts: dict[str, Surface], bar_rows: dict[str, np.ndarray]) -> np.ndarray:
    legs = " ".join(contacts) or "no leg"
    length = ctx.opt.held_body_length_m
    sc = np.diag([1.0, 1.0, 1.0] + [1.0 / length] * 3)
    out = np.array([""] * com.shape[0], dtype=object)
    for i in range(com.shape[0]):
        if contacts:
            h = body_stiffness({leg: toes[leg][i] for leg in contacts}, {leg: stiff[leg][i] for leg in contacts}, com[i])
        else:
            h = np.zeros((6, 6))
        hs = sc @ (0.5 * (h + h.T)) @ sc
        top = max(float(np.linalg.eigvalsh(hs)[-1]), 1e-300)
        a = np.concatenate([rows[i] for rows in bar_rows.values()]) @ sc      # blocked twists, scaled
        _, sv, vt = np.linalg.svd(a)
        rank = int(np.sum(sv > 1e-9 * max(float(sv[0]) if sv.size else 0.0, 1e-300)))
        free = vt[rank:].T                                                     # twists no bar blocks
        if free.shape[1] == 0:
            continue
        ev = np.linalg.eigvalsh(free.T @ hs @ free)
        if ev[0] <= ctx.opt.held_body_rel_eig * top:
            bars = " ".join(bar_rows)
            out[i] = (f"the contacts {legs} leave a body motion unsprung, also with the bar toes of {bars} resisting "
                      "their tip and torsion: it would tip")
    return out
