"""Virtual-spring stiffness k of each joint (``silvia calibrate stiffness``), the k of VJM.

Set-up (hardware: the routine tells the operator and waits for confirmation): the robot on its
stand, body level and clamped; a rigid block under the toe of each leg to be measured, touching
it; nothing else touching the leg. The routine then presses the toe down onto the block with
about ``preload_n`` (goal offsets from the leg's Jacobian), so that the toe stays loaded in both
sweep directions. With the toe held, the leg's joints cannot move, so a commanded step of one
joint becomes a deflection d = goal − q of that joint's two servos alone:

    τ = k·d + b        (τ: the joint's torque from both servos' currents and calibrated K_t;
                        b: the preload's share, constant during the sweep)

Each joint is swept 0 → +range → 0 → −range → 0 in ``steps_per_side`` steps per quarter, settling
after each, and k comes from least squares, with R², the RMS residual and the hysteresis (the
largest difference of the fit residuals between the two sweep directions at one commanded
offset). A fit is refused, naming the joint and the reason, when the joint itself followed the
command (the toe slipped or lifted), the torque hardly changed (no contact), or R², residual or
hysteresis miss their thresholds. Any joint torque or temperature past its limit aborts: hold,
then back to the start posture.

Run the torque-constant routine first: k is only as good as the torque behind it.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from calibration.errors import CalibrationError
from calibration.measure import LimitPassed, Session
from calibration.rig import Rig
from calibration.settings import MonitorLimits, StiffnessSettings
from drivers.errors import DriverError
from drivers.joints import JointBus
from silvia.calibration_data import Calibration, JointCalibration, StiffnessFit
from silvia.kinematics import RobotKinematics
from silvia.robot import Robot

__all__ = ["StiffnessResult", "apply_stiffness_results", "fit_stiffness", "measure_stiffness", "sweep_offsets"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class StiffnessResult:
    joint: str
    k_nm_per_rad: float
    r2: float
    residual_nm: float
    hysteresis_nm: float
    torque_span_nm: float
    follow_fraction: float        # how far the joint itself moved, relative to the commanded span
    points: int
    range_rad: float
    ok: bool
    reason: str = ""


def sweep_offsets(range_rad: float, steps_per_side: int) -> tuple[np.ndarray, np.ndarray]:
    """(offsets [rad], direction of approach +1/−1, 0 for the first point): 0 → +r → 0 → −r → 0."""
    n = steps_per_side
    a = range_rad
    up = [a * i / n for i in range(n + 1)]
    seq = up + [a - a * i / n for i in range(1, n + 1)] + [-a * i / n for i in range(1, n + 1)] + \
        [-a + a * i / n for i in range(1, n + 1)]
    offs = np.array(seq)
    dirs = np.concatenate([[0.0], np.sign(np.diff(offs))])
    return offs, dirs


def fit_stiffness(deflection: np.ndarray, torque: np.ndarray, commanded: np.ndarray,
                  directions: np.ndarray) -> tuple[float, float, float, float, float]:
    """(k, intercept, R², RMS residual, hysteresis) of τ = k·d + b; inputs shape (n,)."""
    d = np.asarray(deflection, float)
    t = np.asarray(torque, float)
    a = np.column_stack([d, np.ones_like(d)])
    (k, b), *_ = np.linalg.lstsq(a, t, rcond=None)
    res = t - (k * d + b)
    ss_tot = float(np.sum((t - t.mean()) ** 2))
    r2 = 1.0 - float(np.sum(res ** 2)) / ss_tot if ss_tot > 0 else 0.0
    hyst = 0.0
    for c in np.unique(np.round(commanded, 9)):
        at = np.isclose(commanded, c, atol=1e-9)
        ups, downs = res[at & (directions > 0)], res[at & (directions < 0)]
        if len(ups) and len(downs):
            hyst = max(hyst, abs(float(ups.mean()) - float(downs.mean())))
    return float(k), float(b), r2, float(np.sqrt(np.mean(res ** 2))), hyst


def _judge(name: str, k: float, r2: float, resid: float, hyst: float, span: float, follow: float,
           s: StiffnessSettings) -> str:
    if follow > s.max_follow_fraction:
        return (f"the joint moved {follow:.0%} of the commanded sweep (limit {s.max_follow_fraction:.0%}): the toe is "
                "not blocked (it slipped or lifted); seat the toe firmly on a rough block and retry")
    if span < s.min_torque_span_nm:
        return (f"the torque changed by only {span:.2f} N·m over the sweep (at least {s.min_torque_span_nm:g}): the "
                "toe does not touch its block")
    if k <= 0:
        return f"the fitted stiffness {k:.2f} N·m/rad is not positive: the measurements are inconsistent"
    if r2 < s.min_r2:
        return f"R² {r2:.4f} is below {s.min_r2:g}: torque is not linear in the deflection (slip or backlash)"
    if resid > s.max_residual_fraction * span:
        return (f"RMS residual {resid:.3f} N·m is {resid / span:.1%} of the torque span (limit "
                f"{s.max_residual_fraction:.0%}): inconsistent measurements")
    if hyst > s.max_hysteresis_fraction * span:
        return (f"hysteresis {hyst:.3f} N·m is {hyst / span:.1%} of the torque span (limit "
                f"{s.max_hysteresis_fraction:.0%}): the toe probably slipped; re-seat it and retry")
    return ""


@dataclass(frozen=True)
class PreloadPlan:
    """How hard, and in which direction, to press the toe, and how far each joint may be swept."""

    force_n: np.ndarray                 # contact force ON the toe [N, body frame] to hold during the sweeps
    torques_nm: np.ndarray              # the joint torques that produce it, τ = −Jᵀ·f
    range_rad: dict[str, float]         # sweep half-width per joint


def _in_cone(f: np.ndarray, mu: float) -> np.ndarray:
    """f (..., 3) inside the friction cone of a block with normal +z."""
    return np.linalg.norm(f[..., :2], axis=-1) <= mu * f[..., 2]


def plan_preload(jac: np.ndarray, joint_names: Sequence[str], sweep: Sequence[str], s: StiffnessSettings,
                 torque_limit_nm: float) -> PreloadPlan:
    """Choose the preload force (normal ``preload_n``, tangential part searched within the cone of
    ``preload_mu``) that lets the joints of ``sweep`` be swept furthest, each sweep keeping the
    contact force inside the cone of ``assumed_mu`` (so the toe neither lifts nor slips on a block
    at least that rough) and every joint torque below 80 % of the limit. The sweep of joint j
    changes the toe force by ±Δτ·(J⁻ᵀ e_j); its half-width is min(range_rad, Δτ_max/k_guess)."""
    jac = np.asarray(jac, float)
    g = -np.linalg.inv(jac.T)                                    # column j: toe force per N·m of joint j
    radii = np.linspace(0.0, s.preload_mu, 6)
    angles = np.linspace(0.0, 2 * np.pi, 24, endpoint=False)
    cands = [np.array([0.0, 0.0, 1.0])] + [np.array([r * np.cos(a), r * np.sin(a), 1.0]) for r in radii[1:] for a in angles]
    f_all = s.preload_n * np.array(cands)                        # (c, 3)
    tau_all = -(f_all @ jac)                                     # (c, n): τ = −Jᵀ f
    cap = 0.8 * torque_limit_nm
    idx = [list(joint_names).index(n) for n in sweep]
    best, best_score, best_dt = None, -1.0, None
    scales = np.linspace(0.0, 1.0, 201)[1:]
    for c in range(len(f_all)):
        room = cap - np.abs(tau_all[c])
        if np.any(room <= 0):
            continue
        dts = []
        for j in idx:
            # largest Δτ (N·m) whose ± force change keeps the contact in the cone of assumed_mu
            hi = min(room[j], s.preload_k_guess_nm_per_rad * s.range_rad * 4)
            steps = hi * scales
            f_plus = f_all[c] + steps[:, None] * g[:, j]
            f_minus = f_all[c] - steps[:, None] * g[:, j]
            ok = _in_cone(f_plus, s.assumed_mu) & _in_cone(f_minus, s.assumed_mu)
            dts.append(float(steps[ok].max()) if ok.any() and ok[0] else 0.0)
            if not ok.all():
                first_bad = int(np.argmin(ok))
                dts[-1] = float(steps[first_bad - 1]) if first_bad > 0 else 0.0
        score = min(dts) if dts else 0.0
        if score > best_score:
            best, best_score, best_dt = c, score, dts
    if best is None:
        raise CalibrationError(f"no preload of {s.preload_n:g} N keeps the joint torques below 80 % of the "
                               f"{torque_limit_nm:g} N·m limit; lower stiffness.preload_n in the settings file")
    ranges = {n: min(s.range_rad, 0.8 * dt / s.preload_k_guess_nm_per_rad) for n, dt in zip(sweep, best_dt)}
    return PreloadPlan(f_all[best], tau_all[best], ranges)


def _preload(session: Session, robot: Robot, leg: str, names: list[str], sweep: list[str], s: StiffnessSettings,
             limits: MonitorLimits) -> tuple[dict[str, float], PreloadPlan]:
    """Press the toe onto its block as planned: goal offsets from the planned torques and
    ``preload_k_guess``, then three damped corrections from the measured torques (so a joint
    stiffer than guessed does not get a larger preload). Returns the hold goals and the plan."""
    frame = session.read()
    q = np.array([frame.joints[n].position_rad for n in names])
    base = np.array([frame.joints[n].torque_nm for n in names])
    plan = plan_preload(np.asarray(RobotKinematics(robot)[leg].jacobian(q)), names, sweep, s, limits.torque_limit_nm)
    target = base + plan.torques_nm
    goals = session.joints.goals_rad()
    hold = {n: goals[n] + float(t - b) / s.preload_k_guess_nm_per_rad for n, t, b in zip(names, target, base)}
    session.ramp_to(hold)
    for _ in range(3):
        session.settle(s.settle_s)
        smp = session.sample(names, s.samples, s.sample_interval_s)
        err = target - np.array([smp[n].torque_nm for n in names])
        hold = {n: hold[n] + 0.5 * float(e) / s.preload_k_guess_nm_per_rad for n, e in zip(names, err)}
        session.command(hold)
    session.settle(s.settle_s)
    return hold, plan


def measure_stiffness(joints: JointBus, rig: Rig, robot: Robot, names: Sequence[str], settings: StiffnessSettings,
                      limits: MonitorLimits) -> list[StiffnessResult]:
    """Sweep each joint of ``names`` with its toe blocked; one result per joint (ok or refused)."""
    legs = [leg.name for leg in robot.legs if any(j.name in names for j in leg.joints)]
    out: list[StiffnessResult] = []
    done = 0
    for leg in legs:
        leg_joints = [j.name for j in robot.leg(leg).joints]
        todo = [n for n in leg_joints if n in names]
        session = Session(joints, rig, limits, leg_joints)
        rig.confirm(f"leg {leg}: robot on its stand, body level; put a rigid, rough block under the {leg} toe so that "
                    "it just touches; nothing else may touch this leg")
        try:
            start = {n: joints.goals_rad()[n] for n in leg_joints}
            rig.report(f"[stiffness] leg {leg}: pressing the toe onto its block (about {settings.preload_n:g} N)")
            hold, plan = _preload(session, robot, leg, leg_joints, todo, settings, limits)
            lost = ""
            for name in todo:
                done += 1
                if lost:
                    out.append(StiffnessResult(name, float("nan"), float("nan"), float("nan"), float("nan"), 0.0, 0.0, 0,
                                               0.0, False, f"not measured: {lost}; re-seat the toe and run this leg again"))
                    rig.report(f"[stiffness] {name}: not measured ({lost})")
                    continue
                rng = plan.range_rad[name]
                offs, dirs = sweep_offsets(rng, settings.steps_per_side)
                defl, torque, pos = [], [], []
                for i, off in enumerate(offs):
                    rig.report(f"[stiffness] {name} (joint {done}/{len(names)}): step {i + 1}/{len(offs)}, "
                               f"offset {off:+.4f} rad")
                    session.command({name: hold[name] + float(off)})
                    session.settle(settings.settle_s)
                    smp = session.sample([name], settings.samples, settings.sample_interval_s)[name]
                    defl.append(smp.goal_rad - smp.position_rad)
                    torque.append(smp.torque_nm)
                    pos.append(smp.position_rad)
                session.command({name: hold[name]})
                session.settle(settings.settle_s)
                k, _, r2, resid, hyst = fit_stiffness(np.array(defl), np.array(torque), offs, dirs)
                span = float(np.ptp(torque))
                follow = float(np.ptp(pos)) / (2 * rng)
                reason = _judge(name, k, r2, resid, hyst, span, follow, settings)
                out.append(StiffnessResult(name, k, r2, resid, hyst, span, follow, len(offs), rng, not reason, reason))
                if follow > settings.max_follow_fraction or hyst > settings.max_hysteresis_fraction * max(span, 1e-9):
                    lost = f"the toe of leg {leg} moved during the {name} sweep"
                rig.report(f"[stiffness] {name}: sweep ±{rng:.4f} rad, k {k:.2f} N·m/rad, R² {r2:.5f}, residual {resid:.4f} N·m, "
                           f"hysteresis {hyst:.4f} N·m, torque span {span:.2f} N·m, joint moved {follow:.1%}"
                           + (f"; REFUSED: {reason}" if reason else ""))
            rig.report(f"[stiffness] leg {leg}: releasing the toe")
            session.ramp_to(start)
        except (LimitPassed, DriverError) as e:
            raise session.abort(str(e)) from e
    return out


def apply_stiffness_results(cal: Calibration, results: Sequence[StiffnessResult]) -> dict[str, JointCalibration]:
    return {r.joint: replace(cal.joint(r.joint), stiffness=StiffnessFit(r.k_nm_per_rad, r.r2, r.residual_nm,
                                                                         r.hysteresis_nm, r.points, r.range_rad))
            for r in results if r.ok}
