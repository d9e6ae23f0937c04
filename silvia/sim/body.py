"""The robot's body behind the emulator: a quasi-static compliant hexapod on point toes.

Model (docs/sim.md): massless legs, the whole mass at the COM, point toes, each joint the true
spring of its servos (:mod:`silvia.sim.springs`). Unknowns: the body pose (6), the joint angles
(18) and the contact forces. Every stance toe is held at its contact point on its surface while
it sticks; each stance leg's joint angles then follow from the body pose by inverse kinematics,
and its toe force from the joint torques, f = -J_w^-T τ (J_w = R·J, the force ON the toe, world).
The equilibrium is the body pose at which the toe forces balance gravity,

    Σ f_i - m g e_z = 0,        Σ (a_i - c) × f_i = 0        (a_i contact points, c the COM),

which is the minimum of the springs' and gravity's potential energy over the body pose (the
residual is minus its gradient). It is found by damped Newton warm-started from the last step,
with the Gauss-Newton stiffness H = Σ A_iᵀ K_i A_i, K_i = J_w^-T diag(k) J_w^-1, A_i = [I, -[r_i]×].

Contacts: a toe whose normal force would go below -release_force lets go (its leg swings); a toe
whose force leaves the friction cone becomes free to slide, and Coulomb's law for the step is
solved with the body as one equation per free toe, f_t = P_cone(f_t - r·u) (u its slip in the
step: stick inside the cone, on the cone against the slip outside); a slide counts towards the
slip fall only while the toe presses on by release_force or more; a swing toe that reaches a
surface becomes a sticking contact there. A fall (no equilibrium, tipping, a toe sliding too far,
a stance toe out of reach, no support left) is reported as a :class:`FallReport` in
:attr:`RobotBody.fall` and the body stops moving.

Before torque is on at every joint of every stance leg, the robot is held (supported: body at its
start pose, the operator or a stand holds it); ``body_fixed=True`` holds it for good (a robot on a
calibration stand, toes blocked against a surface).
"""

from __future__ import annotations

import logging
import math
import traceback
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from drivers.emulator import BusEmulator
from silvia.bartoe import bar_toe_of
from silvia.robot import BarToe, Robot
from silvia.scenario import Surface
from silvia.sim.config import SimSettings, load_sim_settings
from silvia.sim.legs import LegChains, cross
from silvia.sim.springs import JointSprings

__all__ = ["BodyState", "Contact", "FallReport", "RobotBody", "RobotFell"]

logger = logging.getLogger(__name__)

#: a toe enters the slide branch at most this often per solve (it can leave it again when its
#: trial force returns inside its cone); the cap makes the active-set loop end in a bounded number
#: of passes. A toe at the cap sticks for the rest of the solve (none reached it in the bundled runs)
_MAX_SLIDE_ENTRIES = 8

FALL_REASONS = ("no_equilibrium", "tipping", "slip", "out_of_reach", "support_lost", "error")


@dataclass(frozen=True)
class FallReport:
    """Why and when the body fell. ``reason`` is one of :data:`FALL_REASONS`."""

    reason: str
    time_s: float
    detail: str
    legs: tuple[str, ...] = ()

    def __str__(self) -> str:
        who = f" (legs {', '.join(self.legs)})" if self.legs else ""
        return f"fall at t={self.time_s:.3f} s: {self.reason}{who}: {self.detail}"


class RobotFell(AssertionError):
    """Raised by :meth:`RobotBody.assert_standing`: a test that ends in a fall fails."""


@dataclass
class Contact:
    """A stance toe: its surface, the point it is held at (world) and how far it has slid."""

    leg: str
    surface: Surface
    anchor: np.ndarray
    slipping: bool = False
    slip_m: float = 0.0
    #: a bar toe lying flat: its axis (world, unit) when it touched down, where its two end contacts
    #: are undeflected (None: a point toe, or a bar that landed on one end)
    bar_ref: np.ndarray | None = None


@dataclass(frozen=True)
class BodyState:
    """One solved physics step (SI, world frame). ``forces`` are the contact forces ON the toes;
    ``modes`` per leg: "stick", "slip" (slid during this step) or "swing"."""

    time_s: float
    com: np.ndarray
    rpy: np.ndarray
    q: Mapping[str, float]                  # actual joint angle per joint [rad]
    joint_torque: Mapping[str, float]       # torque of the servos on each joint [N·m, + towards +q]
    toes: Mapping[str, np.ndarray]          # per leg [m]
    forces: Mapping[str, np.ndarray]        # per leg [N]; zero for swing legs
    modes: Mapping[str, str]
    surfaces: Mapping[str, str | None]
    slip_m: Mapping[str, float]             # distance slid since the toe landed [m]
    supported: bool                         # held by a stand / the operator (not on its legs)
    iterations: int
    fall: FallReport | None = None
    #: per bar leg in stance [N·m, world]: the contact torque ON the toe about its contact point
    contact_torques: Mapping[str, np.ndarray] = field(default_factory=dict)

    @property
    def stance_legs(self) -> tuple[str, ...]:
        return tuple(leg for leg, m in self.modes.items() if m != "swing")

    @property
    def total_force(self) -> np.ndarray:
        return np.sum([f for f in self.forces.values()], axis=0)

    def q_array(self, joint_names: Sequence[str]) -> np.ndarray:
        return np.array([self.q[j] for j in joint_names])


def _rpy_of(rot: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw of R = Rz(y)·Ry(p)·Rx(r)."""
    pitch = -math.asin(max(-1.0, min(1.0, rot[2, 0])))
    roll = math.atan2(rot[2, 1], rot[2, 2])
    yaw = math.atan2(rot[1, 0], rot[0, 0])
    return np.array([roll, pitch, yaw])


def _rot_of(rpy: Sequence[float]) -> np.ndarray:
    from silvia.sim.legs import _rpy
    return _rpy(*[float(x) for x in rpy])


def _exp(w: np.ndarray) -> np.ndarray:
    th = float(np.linalg.norm(w))
    if th < 1e-14:
        return np.eye(3)
    k = w / th
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(th) * kx + (1 - math.cos(th)) * kx @ kx


@dataclass
class _Eval:
    q: np.ndarray          # (S, n)
    err: np.ndarray        # (S,) IK error [m]
    jw: np.ndarray         # (S, 3, n) world Jacobian
    tau: np.ndarray        # (S, n)
    k: np.ndarray          # (S, n)
    f: np.ndarray          # (S, 3)
    r: np.ndarray          # (S, 3) anchor - com
    wrench: np.ndarray     # (6,) net force, net moment about the COM
    tc: np.ndarray         # (S, 3) contact torques of bar toes (zero for point toes)


class RobotBody:
    """The compliant robot standing on ``surfaces``, attached to ``emulator`` by a step hook.

    ``contacts``: per stance leg, (toe point [m, world], surface name). ``q0``: per leg, joint
    angles [rad] (IK seed for stance legs; the start angles of swing legs). The shafts named after
    the robot's joints must already sit at those angles (:func:`silvia.sim.emulated_robot` does
    that). ``body_fixed``: the body stays where it is (calibration stand).
    """

    def __init__(self, emulator: BusEmulator, robot: Robot, surfaces: Sequence[Surface], *,
                 com: Sequence[float], rpy: Sequence[float],
                 contacts: Mapping[str, tuple[Sequence[float], str]],
                 q0: Mapping[str, Sequence[float]] | None = None, body_fixed: bool = False,
                 settings: SimSettings | None = None):
        self.emulator = emulator
        self.robot = robot
        self.surfaces = {s.name: s for s in surfaces}
        #: per surface: (tangents as columns (3, 2), normal (3,)), computed once
        self._frames = {s.name: (np.column_stack(s.tangents), np.asarray(s.normal, dtype=float)) for s in surfaces}
        self.settings = settings or load_sim_settings()
        self.body_fixed = body_fixed
        #: held by the operator past torque-on (a braced start: see hold_until_released)
        self.operator_holds = False
        self.chains = LegChains(robot)
        self.leg_names = robot.leg_names
        self.n = self.chains.n
        self.joint_names = [j.name for leg in robot.legs for j in leg.joints]
        self.springs = JointSprings(emulator, self.joint_names, self.settings.gearbox_hold_stiffness_nm_per_rad)
        self._shafts = [emulator.shaft(j) for j in self.joint_names]
        self.mg = robot.mass * robot.gravity
        self.length = robot.nominal_height      # m: compares rotations with translations
        self.com = np.asarray(com, dtype=float).copy()
        self.rot = _rot_of(rpy)
        self.q = np.zeros((len(self.leg_names), self.n))
        for li, leg in enumerate(self.leg_names):
            if q0 is not None and leg in q0:
                self.q[li] = np.asarray(q0[leg], dtype=float)
            else:
                self.q[li] = [self._shafts[li * self.n + k].angle_rad for k in range(self.n)]
        #: bar toes per leg (robot description toe_contact), and each bar's end-contact stiffness
        #: across it and about the normal, k_end·L²/2 [N·m/rad]
        self.bars: dict[str, BarToe] = {leg: b for leg in self.leg_names if (b := bar_toe_of(robot, leg)) is not None}
        self._bar_k = {leg: 0.5 * self.settings.bar_end_stiffness_n_per_m * b.length ** 2 for leg, b in self.bars.items()}
        self._last_tc: dict[str, np.ndarray] = {}
        self.contacts: dict[str, Contact] = {}
        for leg, (p, sname) in contacts.items():
            if leg not in self.leg_names:
                raise ValueError(f"unknown leg {leg!r}; legs are {list(self.leg_names)}")
            if sname not in self.surfaces:
                raise ValueError(f"leg {leg}: unknown surface {sname!r}; surfaces are {sorted(self.surfaces)}")
            s = self.surfaces[sname]
            p = np.asarray(p, dtype=float)
            self.contacts[leg] = Contact(leg, s, p - float(s.distance(p)) * np.asarray(s.normal),
                                         bar_ref=self._bar_touchdown(leg, s))
        self.supported = True
        self._released_now: set[str] = set()
        self._jac_cache: dict[tuple, np.ndarray] = {}
        self._stable_key: tuple[str, ...] | None = None
        self._stable_lam = math.inf
        self._stable_age = 0
        self.fall: FallReport | None = None
        self.iterations = 0
        self._last_forces: dict[str, np.ndarray] = {}
        self._last_tau = np.zeros((len(self.leg_names), self.n))
        self.springs.snapshot()
        ev = self._evaluate(self.com, self.rot, self._stance_idx())
        if np.any(ev.err > self.settings.reach_error_m):
            bad = [leg for leg, e in zip(self._stance_names(), ev.err) if e > self.settings.reach_error_m]
            raise ValueError(f"stance toe(s) of {bad} out of reach from the body pose com={self.com.tolist()}")
        self._accept(ev)
        self._apply()
        self._state = self._make_state()
        emulator.add_step_hook(self._on_step)

    # -- public ------------------------------------------------------------------------------
    def state(self) -> BodyState:
        """The last solved step (a consistent snapshot; safe from any thread)."""
        return self._state

    def assert_standing(self) -> None:
        """Raise :class:`RobotFell` with the fall report if the body has fallen."""
        if self.fall is not None:
            raise RobotFell(str(self.fall))

    def detach(self) -> None:
        """Remove the step hook and let every shaft move freely again."""
        with self.emulator.lock:
            try:
                self.emulator.remove_step_hook(self._on_step)
            except ValueError:
                pass
            for sh in self._shafts:
                sh.release()

    # -- step ---------------------------------------------------------------------------------
    def _on_step(self, dt: float) -> None:
        if self.fall is not None:
            return
        try:
            self._step()
        except Exception as e:  # a bug must not kill the emulator's clock: report it as a fall
            logger.exception("robot body: step failed")
            self._fall("error", f"{type(e).__name__}: {e} ({traceback.format_exc(limit=2).splitlines()[-1]})")
        self._state = self._make_state()

    def _stance_names(self) -> list[str]:
        return [leg for leg in self.leg_names if leg in self.contacts]

    def _stance_idx(self) -> np.ndarray:
        return np.array([self.leg_names.index(leg) for leg in self._stance_names()], dtype=int)

    def _step(self) -> None:
        self.springs.snapshot()
        for li, leg in enumerate(self.leg_names):
            if leg not in self.contacts:
                for k in range(self.n):
                    j = li * self.n + k
                    self.q[li, k] = self._shafts[j].angle_rad
                    self.springs.track(j, self.q[li, k])
        was_supported = self.supported
        if self.supported and not self.body_fixed and not self.operator_holds:
            idx = self._stance_idx()
            joints = (idx[:, None] * self.n + np.arange(self.n)).ravel()
            if len(joints) and bool(np.all(self.springs.active[joints])):
                self.supported = False
                logger.info("robot body: torque on at every stance joint, the robot stands on its legs")
        saved = (self.com.copy(), self.rot.copy(), self.q.copy(),
                 {k: replace(c, anchor=c.anchor.copy()) for k, c in self.contacts.items()})
        for c in self.contacts.values():
            c.slipping = False
        self._released_now: set[str] = set()
        for _ in range(len(self.leg_names) + 1):
            ok = self._solve(move_body=not self.supported, update_contacts=self.body_fixed or not self.supported)
            if not ok or self.fall is not None:
                break
            if not self._land_swing_toes():
                break
        if self.fall is not None:
            self.com, self.rot, self.q, self.contacts = saved
            return
        self._check_fall()
        if self.fall is None and not was_supported and not self.supported:
            self._check_jump(saved[0], saved[1], tuple(saved[3]))
        if self.fall is not None:
            self.com, self.rot, self.q, self.contacts = saved
            return
        self._apply()

    def hold_until_released(self, hold: bool = True) -> None:
        """Keep the body supported after torque-on until ``hold_until_released(False)``.

        Why: a robot braced between walls stands only by its squeeze. Released at torque-on with
        its goals at the present angles (no squeeze), it sags and its wall toes slide before the
        settle move has pressed them in. On the real robot the operator holds it in the walls
        until the settle is done; this models that. Releasing hands the body to its springs at
        the next step (the stance must then be held by the goals in force).
        """
        self.operator_holds = bool(hold)

    # -- the equilibrium -------------------------------------------------------------------
    def _evaluate(self, com: np.ndarray, rot: np.ndarray, idx: np.ndarray) -> _Eval:
        """IK of every stance leg at the body pose, the servos' true torques, the toe forces and
        the net wrench on the body (about the COM)."""
        names = [self.leg_names[i] for i in idx]
        if len(idx) == 0:
            z = np.zeros((0, 3))
            return _Eval(np.zeros((0, self.n)), np.zeros(0), np.zeros((0, 3, self.n)), np.zeros((0, self.n)),
                         np.zeros((0, self.n)), z, z, np.array([0.0, 0.0, -self.mg, 0.0, 0.0, 0.0]), z)
        anchors = np.array([self.contacts[leg].anchor for leg in names])
        target = (anchors - com) @ rot + self.chains.com_b
        q, _, jac, err = self.chains.ik(target, self.q[idx], idx, tol=self.settings.ik_tolerance_m)
        joints = idx[:, None] * self.n + np.arange(self.n)
        tau, k = self.springs.torque(joints, q)
        jw = rot @ jac
        f, tc = self._contact_wrenches(names, rot, q, idx, jw, tau)
        r = anchors - com
        wrench = np.concatenate([f.sum(axis=0) + np.array([0.0, 0.0, -self.mg]), (cross(r, f) + tc).sum(axis=0)])
        return _Eval(q, err, jw, tau, k, f, r, wrench, tc)

    def _bar_touchdown(self, leg: str, surface: Surface) -> np.ndarray | None:
        """The axis (world) of ``leg``'s bar as it touches ``surface`` now, if it lies flat (within
        its max_tilt); None for a point toe or a bar that touches with one end."""
        bar = self.bars.get(leg)
        if bar is None:
            return None
        li = self.leg_names.index(leg)
        _, _, rtip, _ = self.chains.fk_frames(self.q[li][None], np.array([li]))
        a = self.rot @ rtip[0] @ np.asarray(bar.axis, dtype=float)
        if abs(float(a @ np.asarray(surface.normal, dtype=float))) > math.sin(bar.max_tilt) + 1e-9:
            logger.info("robot body: %s's bar touches %s tilted beyond max_tilt: on one end", leg, surface.name)
            return None
        return a / np.linalg.norm(a)

    def _contact_wrenches(self, names: list[str], rot: np.ndarray, q: np.ndarray, idx: np.ndarray,
                          jw: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Toe forces (..., S, 3) and contact torques (..., S, 3), world, ON the toes, from the
        joints' torques ``tau`` (..., S, n) at angles ``q`` (body orientation(s) ``rot``).

        A point toe: f = -J_p^-T tau. A flat bar toe (silvia.bartoe: its two end contacts) also
        resists turning across itself (about b = n × a) and about the surface normal n, by the end
        contacts' stiffness k_end·L²/2 from its touch-down axis, each capped by what the ends can
        give: |tau·b| <= (L/2)·f_n (the centre of pressure on the bar) and |tau·n| <= (L/2)·(mu·f_n -
        |f_t|) (friction at the ends left by the force's own). The joints then hold J_p^T f +
        J_w^T tau_c, so f = -J_p^-T (tau + J_w^T tau_c); the caps depend on f, so they are iterated
        (a contraction: the bar's torque moves f by at most ~L/leg length of itself)."""
        jpt = np.swapaxes(jw, -1, -2)
        f = -np.linalg.solve(jpt, tau[..., None])[..., 0]
        tc = np.zeros_like(f)
        bars = [(i, leg) for i, leg in enumerate(names) if self.contacts[leg].bar_ref is not None]
        if not bars:
            return f, tc
        _, _, rtip, axes = self.chains.fk_frames(q, idx)
        for i, leg in bars:
            c, bar, kb = self.contacts[leg], self.bars[leg], self._bar_k[leg]
            n = np.asarray(c.surface.normal, dtype=float)
            a = np.einsum("...ij,...j->...i", rot, rtip[..., i, :, :] @ np.asarray(bar.axis, dtype=float))
            ap = a - (a @ n)[..., None] * n
            ap = ap / np.linalg.norm(ap, axis=-1, keepdims=True)
            b = cross(np.broadcast_to(n, ap.shape), ap)
            w = cross(np.broadcast_to(c.bar_ref, a.shape), a)            # rotation from touch-down
            tip_el, tor_el = -kb * np.einsum("...i,...i->...", w, b), -kb * (w @ n)
            jwa = rot @ axes[..., i, :, :]                                # (..., 3, n) world
            m = -np.linalg.solve(jpt[..., i, :, :], np.swapaxes(jwa, -1, -2))  # d f / d tau_c
            f0 = f[..., i, :]
            tip, tor = tip_el, tor_el
            for _ in range(4):
                t = tip[..., None] * b + tor[..., None] * n
                fi = f0 + np.einsum("...ij,...j->...i", m, t)
                fn = fi @ n
                ft = np.linalg.norm(fi - fn[..., None] * n, axis=-1)
                cap_tip = 0.5 * bar.length * np.maximum(fn, 0.0)
                cap_tor = 0.5 * bar.length * np.maximum(c.surface.mu * fn - ft, 0.0)
                tip, tor = np.clip(tip_el, -cap_tip, cap_tip), np.clip(tor_el, -cap_tor, cap_tor)
            t = tip[..., None] * b + tor[..., None] * n
            tc[..., i, :] = t
            f[..., i, :] = f0 + np.einsum("...ij,...j->...i", m, t)
        return f, tc

    def _perturbed(self, ev: _Eval, idx: np.ndarray, coms: np.ndarray, rots: np.ndarray,
                   anchors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(toe forces (B, S, 3), net wrenches (B, 6)) at B nearby poses / contact points, every
        stance leg re-solved by IK at once. The springs are piecewise linear in q, so their torque
        there is τ - k·Δq exactly (away from a saturation kink)."""
        target = np.einsum("bsi,bij->bsj", anchors - coms[:, None], rots) + self.chains.com_b
        # a perturbation of 1e-6 needs one linear IK step from the solved legs (exact to O(eps²))
        jac_b = np.swapaxes(self.rot, -1, -2) @ ev.jw
        base = np.array([self.contacts[self.leg_names[i]].anchor for i in idx])
        base_target = (base - self.com) @ self.rot + self.chains.com_b
        dq = np.linalg.solve(jac_b, (target - base_target)[..., None])[..., 0]
        q = ev.q + dq
        _, jac = self.chains.fk_jac(q, idx)
        tau = ev.tau - ev.k * (q - ev.q)
        jw = rots[:, None] @ jac
        names = [self.leg_names[i] for i in idx]
        f, tc = self._contact_wrenches(names, rots, q, idx, jw, tau)
        r = anchors - coms[:, None]
        w = np.concatenate([f.sum(axis=1) + np.array([0.0, 0.0, -self.mg]), (cross(r, f) + tc).sum(axis=1)], axis=1)
        return f, w

    def _residual(self, ev_f: np.ndarray, wrench: np.ndarray, names: list[str], sliding: dict,
                  move_body: bool, anchors: np.ndarray) -> np.ndarray:
        """Equations: the body's equilibrium (if it moves) and, per toe in the slide branch, Coulomb's
        law as one equation (Alart-Curnier): f_t - P(f_t - r·u) = 0 (2 each), with u the toe's slip
        in this step (tangential, from where it stood at the step's start), r its tangential
        stiffness and P the projection onto the friction disc |f_t| <= mu·max(n·f, 0).

        Inside the disc it says r·u = 0 (the toe sticks); outside, f_t = mu·f_n·(f_t - r·u)/|f_t - r·u|
        with f_t - r·u along f_t, so r·u is antiparallel to f_t: the friction is on the cone and
        opposes the slip. Stick, slide and its direction are one smooth-by-parts equation solved
        with the body, so the slide is the one the whole stance allows (not a direction fixed in
        advance), and a toe moving along its own friction is not a root. The max: a toe pulled off
        its surface (inside the release band) has no friction."""
        parts = [wrench] if move_body else []
        for i, leg in enumerate(names):
            if leg in sliding:
                c = self.contacts[leg]
                t, n = self._frames[c.surface.name]
                f = ev_f[..., i, :]
                ft = f @ t
                z = ft - self._r[leg] * ((anchors[..., i, :] - sliding[leg]) @ t)
                rho = c.surface.mu * np.maximum(f @ n, 0.0)
                zn = np.linalg.norm(z, axis=-1)
                shrink = np.where(zn > rho, rho / np.maximum(zn, 1e-300), 1.0)
                parts.append(ft - shrink[..., None] * z)
        return np.concatenate(parts, axis=-1) if parts else np.zeros(ev_f.shape[:-2] + (0,))

    def _jacobian(self, ev: _Eval, idx: np.ndarray, names: list[str], sliding: dict, move_body: bool,
                  eps: float = 1e-6) -> np.ndarray:
        """d(residual)/d(unknowns) by finite differences: body twist (6, if it moves), then the
        tangential position (2) of each sliding toe's contact point."""
        anchors = np.array([self.contacts[leg].anchor for leg in names])
        coms, rots, anc = [], [], []
        if move_body:
            for k in range(3):
                dc = np.zeros(3)
                dc[k] = eps
                coms.append(self.com + dc)
                rots.append(self.rot)
                anc.append(anchors)
            for e in np.eye(3):
                coms.append(self.com)
                rots.append(_exp(eps * e) @ self.rot)
                anc.append(anchors)
        for i, leg in enumerate(names):
            if leg in sliding:
                t = self._frames[self.contacts[leg].surface.name][0]
                for k in range(2):
                    a = anchors.copy()
                    a[i] += eps * t[:, k]
                    coms.append(self.com)
                    rots.append(self.rot)
                    anc.append(a)
        anc_arr = np.array(anc)
        f, w = self._perturbed(ev, idx, np.array(coms), np.array(rots), anc_arr)
        base = self._residual(ev.f, ev.wrench, names, sliding, move_body, anchors)
        pert = self._residual(f, w, names, sliding, move_body, anc_arr)
        return ((pert - base) / eps).T

    def _anchors(self, names: list[str]) -> np.ndarray:
        return np.array([self.contacts[leg].anchor for leg in names]).reshape(len(names), 3)

    def _tangential_stiffness(self, ev: _Eval, i: int, leg: str) -> float:
        """r of toe ``leg`` [N/m] (Alart-Curnier's parameter): the mean tangential stiffness of its
        leg with the body held, K = J_w^-T diag(k) J_w^-1. It does not change the solution, only how
        the slide and stick branches compare in the Newton residual; computed when the toe first
        becomes free in a solve and kept for the solve (the equation must not change under Newton)."""
        if leg not in self._r:
            t = self._frames[self.contacts[leg].surface.name][0]
            try:
                jinv = np.linalg.inv(ev.jw[i])
                r = 0.5 * float(np.trace(t.T @ jinv.T @ np.diag(np.maximum(ev.k[i], 0.0)) @ jinv @ t))
            except np.linalg.LinAlgError:
                r = math.nan
            self._r[leg] = r if math.isfinite(r) and r > 1.0 else 1.0e3
        return self._r[leg]

    def _update_branches(self, ev: _Eval, names: list[str], sliding: dict) -> bool:
        """At a solution of the current equations: a toe solved as free to slide whose trial force
        f_t - r·u is inside its friction disc sticks (its slip is the Newton residual's ~1e-8 m:
        it goes back exactly to its start and its unknowns go); a sticking toe whose force is
        outside its cone becomes free to slide (its contact point an unknown from where it stood at
        the start). True if anything changed (solve again). Entries per toe are capped
        (_MAX_SLIDE_ENTRIES), so the loop ends: each pass either changes nothing or spends one."""
        s = self.settings
        changed = False
        for i, leg in enumerate(names):
            c = self.contacts[leg]
            t, n = self._frames[c.surface.name]
            ft = ev.f[i] @ t
            rho = c.surface.mu * max(float(ev.f[i] @ n), 0.0)
            if leg in sliding:
                z = ft - self._r[leg] * ((c.anchor - sliding[leg]) @ t)
                if float(np.linalg.norm(z)) <= rho:
                    c.anchor = sliding.pop(leg).copy()
                    changed = True
            elif float(np.linalg.norm(ft)) > rho * (1.0 + s.friction_tolerance) and float(np.linalg.norm(ft)) > 1e-9:
                if self._entries.get(leg, 0) >= _MAX_SLIDE_ENTRIES:
                    logger.debug("robot body: %s outside its cone after %d slide entries: it sticks for the rest "
                                 "of the solve", leg, _MAX_SLIDE_ENTRIES)
                    continue
                self._tangential_stiffness(ev, i, leg)
                sliding[leg] = c.anchor.copy()
                self._entries[leg] = self._entries.get(leg, 0) + 1
                changed = True
        return changed

    def _solve(self, *, move_body: bool, update_contacts: bool) -> bool:
        """Newton on the equilibrium and the free toes' Coulomb law together (each free toe's
        projection decides stick or slide at every iterate: semismooth); at a solution, change
        which toes are free (`_update_branches`) or let go of a toe pulled off its surface
        (`_release_pulled`), and solve again."""
        s = self.settings
        sliding: dict[str, np.ndarray] = {}   # leg -> its contact point at the start of the solve
        self._r: dict[str, float] = {}
        self._entries: dict[str, int] = {}    # stick -> slide entries per toe in this solve
        ev = None
        it = 0
        stalls, best = 0, math.inf
        pending: _Eval | None = None      # the line search's last evaluation: where we are now
        jac: np.ndarray | None = None
        key: tuple = ()
        fresh = False
        start = {leg: c.anchor.copy() for leg, c in self.contacts.items()}
        while it < s.max_iterations:
            it += 1
            idx = self._stance_idx()
            names = [self.leg_names[i] for i in idx]
            if not len(idx):
                if self.supported:
                    ev = self._evaluate(self.com, self.rot, idx)
                    break
                self._fall("support_lost", "no toe touches a surface")
                return False
            ev = pending if pending is not None else self._evaluate(self.com, self.rot, idx)
            pending = None
            res = self._residual(ev.f, ev.wrench, names, sliding, move_body, self._anchors(names))
            force_err = np.linalg.norm(np.concatenate([res[:3], res[6:]])) if move_body else np.linalg.norm(res)
            moment_err = np.linalg.norm(res[3:6]) if move_body else 0.0
            if force_err <= s.force_tolerance_n and moment_err <= s.moment_tolerance_nm:
                if not update_contacts or not (self._update_branches(ev, names, sliding)
                                               or self._release_pulled(ev, names, sliding)):
                    break
                jac, stalls, best = None, 0, math.inf     # new equations: progress counts afresh
                continue
            merit = float(np.linalg.norm(res / self._scale(len(res), move_body)))
            if sliding and merit > 0.9 * best:
                stalls += 1
                if stalls >= 3:
                    # Newton stalls at a kink of the cone: accept a near-equilibrium (the next
                    # step refines it; slipping is path-dependent anyway), else a fresh Jacobian
                    if force_err <= s.slip_force_tolerance_n and moment_err <= s.slip_moment_tolerance_nm:
                        if update_contacts and self._release_pulled(ev, names, sliding):
                            jac, stalls, best = None, 0, math.inf
                            continue
                        logger.debug("robot body: a slide accepted near its equilibrium (residual %.3g N, "
                                     "%.3g N·m)", force_err, moment_err)
                        break
                    stalls = 0
                    jac = None
            else:
                stalls = 0
            best = min(best, merit)
            # chord Newton: the stiffness changes little from step to step, so the last Jacobian
            # of the same contact set is reused while it still cuts the residual well
            key = (tuple(names), tuple(sliding), move_body)
            if jac is None or jac.shape[0] != len(res):
                cached = self._jac_cache.get(key)
                if cached is not None and cached.shape[0] == len(res):
                    jac, fresh = cached, False
                else:
                    jac, fresh = self._jacobian(ev, idx, names, sliding, move_body), True
                    self._jac_cache[key] = jac
            if sliding:
                slid = {leg: self.contacts[leg].slip_m + float(np.linalg.norm(self.contacts[leg].anchor - st))
                        for leg, st in sliding.items()}
                over = {leg: d for leg, d in slid.items() if d > s.slip_fall_m and self._counts_as_a_fall(leg, ev, names)}
                far = max(over, key=over.get) if over else None
                if far is not None:
                    self._fall("slip", f"{far}'s toe slid {slid[far] * 1000:.1f} mm along "
                               f"{self.contacts[far].surface.name} (limit {s.slip_fall_m * 1000:.0f} mm) and "
                               "friction still cannot hold it", (far,))
                    return False
            self._newton_update(jac, res, idx, names, sliding, move_body, ev)
            extra, pending, new_merit = self._line_search(res, idx, names, sliding, move_body)
            it += extra
            if not fresh or extra > 0 or new_merit > 0.25 * merit:
                jac = None                                   # stale: compute a fresh one
                self._jac_cache.pop(key, None)
        else:
            self.iterations = it
            if sliding:
                self._fall("slip", f"the toes of {', '.join(sliding)} keep sliding: no equilibrium within "
                           f"{s.max_iterations} iterations", tuple(sliding))
            else:
                self._no_equilibrium(ev)
            return False
        self.iterations = it
        if ev is not None:
            fn = {leg: float(ev.f[i] @ self._frames[self.contacts[leg].surface.name][1]) for i, leg in enumerate(names)}
            for leg, c in self.contacts.items():
                d = float(np.linalg.norm(c.anchor - start.get(leg, c.anchor)))
                if d > 0.0:
                    c.slipping = True
                    if fn.get(leg, 0.0) >= s.release_force_n:
                        c.slip_m += d          # only a toe that presses on its surface loses footing
            self._accept(ev)
        return True

    def _counts_as_a_fall(self, leg: str, ev: _Eval, names: list[str]) -> bool:
        """A toe sliding past the slip limit is a fall only while it presses on its surface
        (n·f >= release_force_n): a lighter toe moves with its leg as a lifted toe would."""
        i = names.index(leg)
        return float(ev.f[i] @ self._frames[self.contacts[leg].surface.name][1]) >= self.settings.release_force_n

    def _release_pulled(self, ev: _Eval, names: list[str], sliding: dict) -> bool:
        """At a solution: let go of the toe pulled hardest off its surface, if beyond
        ``release_force_n`` (a surface never holds a toe by pulling; the band below it is goal
        rounding). True if one let go."""
        normals = np.array([self._frames[self.contacts[n].surface.name][1] for n in names])
        fn = np.einsum("ij,ij->i", ev.f, normals)
        worst = int(np.argmin(fn))
        if fn[worst] < -self.settings.release_force_n:
            sliding.pop(names[worst], None)
            self._release(names[worst])
            return True
        return False

    def _scale(self, n: int, move_body: bool) -> np.ndarray:
        """Per equation/unknown: moments and rotations per body length, so they compare with N, m."""
        scale = np.ones(n)
        if move_body:
            scale[3:6] = self.length
        return scale

    def _newton_update(self, jac: np.ndarray, res: np.ndarray, idx: np.ndarray, names: list[str],
                       sliding: dict, move_body: bool, ev: _Eval) -> None:
        s = self.settings
        nb = 6 if move_body else 0
        scale = self._scale(len(res), move_body)
        a = jac / np.outer(scale, scale)
        bvec = res / scale
        # Levenberg damping: sliding toes on one plane leave directions with no stiffness at all
        lam = (1e-6 if sliding else 1e-9) * max(float(np.abs(np.trace(a))), 1.0)
        try:
            dz = -np.linalg.solve(a - lam * np.eye(len(res)), bvec) / scale
        except np.linalg.LinAlgError:
            dz = -np.linalg.lstsq(a, bvec, rcond=None)[0] / scale
        ratio = 1.0
        if move_body:
            ratio = max(ratio, np.linalg.norm(dz[:3]) / s.max_step_m, np.linalg.norm(dz[3:6]) / s.max_step_rad)
        slide = dz[nb:].reshape(-1, 2)
        if len(slide):
            ratio = max(ratio, float(np.max(np.linalg.norm(slide, axis=1))) / s.max_slide_per_iteration_m)
        self._dz = dz / ratio
        self._from = (self.com.copy(), self.rot.copy(), {leg: self.contacts[leg].anchor.copy() for leg in names})
        self.q[idx] = ev.q
        self._move(self._dz, 1.0, names, sliding, move_body)

    def _move(self, dz: np.ndarray, step: float, names: list[str], sliding: dict, move_body: bool) -> None:
        com, rot, anchors = self._from
        nb = 6 if move_body else 0
        if move_body:
            self.com = com + step * dz[:3]
            self.rot = _exp(step * dz[3:6]) @ rot
        k = nb
        for leg in names:
            if leg in sliding:
                t = self._frames[self.contacts[leg].surface.name][0]
                self.contacts[leg].anchor = anchors[leg] + step * (t @ dz[k:k + 2])
                k += 2

    def _line_search(self, res: np.ndarray, idx: np.ndarray, names: list[str], sliding: dict,
                     move_body: bool, tries: int = 6) -> tuple[int, _Eval, float]:
        """Halve the Newton step until the scaled residual decreases (the springs, the legs'
        geometry and the friction cones make the equations far from linear). Returns (extra
        evaluations spent, the evaluation where it stopped, its merit)."""
        scale = self._scale(len(res), move_body)
        merit0 = float(np.linalg.norm(res / scale))
        step = 1.0
        for k in range(tries):
            ev = self._evaluate(self.com, self.rot, idx)
            merit = float(np.linalg.norm(self._residual(ev.f, ev.wrench, names, sliding, move_body,
                                                        self._anchors(names)) / scale))
            if merit < merit0 or k == tries - 1:
                return k, ev, merit
            step *= 0.5
            self._move(self._dz, step, names, sliding, move_body)
        raise AssertionError("unreachable")

    def _bars_at_their_tip(self, ev: _Eval | None) -> list[str]:
        """Stance bar toes whose torque across the bar is at (L/2)·f_n: pivoting on one end."""
        if ev is None or not len(ev.tc):
            return []
        out = []
        for i, leg in enumerate(self._stance_names()[:len(ev.tc)]):
            c = self.contacts[leg]
            if c.bar_ref is None:
                continue
            n = np.asarray(c.surface.normal, dtype=float)
            tip = float(np.linalg.norm(ev.tc[i] - (ev.tc[i] @ n) * n))
            cap = 0.5 * self.bars[leg].length * max(float(ev.f[i] @ n), 0.0)
            if cap > 0.0 and tip >= cap * (1.0 - 1e-6):
                out.append(leg)
        return out

    def _no_equilibrium(self, ev: _Eval | None) -> None:
        names = self._stance_names()
        tipped = self._bars_at_their_tip(ev)
        if tipped:
            self._fall("tipping", f"the bar toes of {', '.join(tipped)} are at the moment they can give, (L/2)·f_n, "
                       "and the body still needs more: it tips over their ends", tuple(names))
            return
        lam = self.stability() if names else -math.inf
        if lam < self.settings.stability_margin:
            self._fall("tipping", f"the loaded toes ({', '.join(names)}) cannot hold the body up: it tips "
                       f"(smallest stiffness {lam:.3g} N/m)", tuple(names))
        else:
            w = ev.wrench if ev is not None else np.zeros(6)
            self._fall("no_equilibrium", f"no static equilibrium within {self.settings.max_iterations} "
                       f"iterations (net force {np.linalg.norm(w[:3]):.3g} N, moment "
                       f"{np.linalg.norm(w[3:]):.3g} N·m)", tuple(names))

    def _accept(self, ev: _Eval) -> None:
        idx = self._stance_idx()
        names = [self.leg_names[i] for i in idx]
        self.q[idx] = ev.q
        self._last_forces = {leg: ev.f[i].copy() for i, leg in enumerate(names)}
        self._last_tc = {leg: ev.tc[i].copy() for i, leg in enumerate(names) if leg in self.bars}
        self._last_err = {leg: float(ev.err[i]) for i, leg in enumerate(names)}
        self._last_tau[idx] = ev.tau
        joints = idx[:, None] * self.n + np.arange(self.n)
        self.springs.settle(joints, ev.q)

    def _release(self, leg: str) -> None:
        logger.info("robot body: %s lets go of %s", leg, self.contacts[leg].surface.name)
        del self.contacts[leg]
        self._released_now.add(leg)
        li = self.leg_names.index(leg)
        self._last_tau[li] = 0.0
        self._last_forces.pop(leg, None)
        self._last_tc.pop(leg, None)
        for k in range(self.n):
            self._shafts[li * self.n + k].release()

    def _land_swing_toes(self) -> bool:
        """Swing toes that reached a surface become contacts; True if any did."""
        landed = False
        toes = self._toes_world()
        for li, leg in enumerate(self.leg_names):
            if leg in self.contacts:
                continue
            if leg in self._released_now:
                continue
            p = toes[li]
            for surf in self.surfaces.values():
                d = float(surf.distance(p))
                if d < -self.settings.landing_depth_m:
                    foot = p - d * np.asarray(surf.normal)
                    if surf.contains(foot):
                        self.contacts[leg] = Contact(leg, surf, foot, bar_ref=self._bar_touchdown(leg, surf))
                        logger.info("robot body: %s lands on %s", leg, surf.name)
                        landed = True
                        break
        return landed

    def _toes_world(self) -> np.ndarray:
        """Toe positions (world): the contact point of a stance toe, FK for a swing toe."""
        out = np.zeros((len(self.leg_names), 3))
        swing = [li for li, leg in enumerate(self.leg_names) if leg not in self.contacts]
        for li, leg in enumerate(self.leg_names):
            if leg in self.contacts:
                out[li] = self.contacts[leg].anchor
        if swing:
            idx = np.array(swing)
            toe_b, _ = self.chains.fk_jac(self.q[idx], idx)
            out[idx] = self.com + (toe_b - self.chains.com_b) @ self.rot.T
        return out

    # -- falls -----------------------------------------------------------------------------
    def _fall(self, reason: str, detail: str, legs: tuple[str, ...] = ()) -> None:
        if self.fall is None:
            self.fall = FallReport(reason, self.emulator.sim_time_s, detail, legs)
            logger.warning("robot body: %s", self.fall)

    def _check_fall(self) -> None:
        s = self.settings
        for leg, c in self.contacts.items():
            if c.slip_m > s.slip_fall_m:
                self._fall("slip", f"{leg}'s toe slid {c.slip_m * 1000:.1f} mm along {c.surface.name} "
                           f"(limit {s.slip_fall_m * 1000:.0f} mm)", (leg,))
                return
        for leg, e in self._last_err.items():
            if e > s.reach_error_m:
                self._fall("out_of_reach", f"{leg} cannot reach its contact point ({e * 1000:.1f} mm short)", (leg,))
                return
        if self.supported:
            return
        tilt = math.acos(max(-1.0, min(1.0, float(self.rot[2, 2]))))
        if tilt > s.max_tilt_rad:
            self._fall("tipping", f"the body tilted {math.degrees(tilt):.0f} degrees", tuple(self.contacts))
            return
        key = tuple(sorted(self.contacts))
        self._stable_age += 1
        if key != self._stable_key or self._stable_age >= s.stability_every_steps:
            self._stable_lam = self.stability()          # fresh, at the solution
            self._stable_key, self._stable_age = key, 0
        elif self.iterations > 1:                        # the pose moved: this step's stiffness
            jac = self._jac_cache.get((tuple(self._stance_names()), (), True))
            if jac is not None:
                self._stable_lam = self._min_stiffness(jac)
        lam = self._stable_lam
        if lam < s.stability_margin:
            self._fall("tipping", f"the stance is unstable (smallest stiffness {lam:.3g} N/m): the body "
                       "would tip over", tuple(self._stance_names()))

    def _check_jump(self, com0: np.ndarray, rot0: np.ndarray, supports: tuple[str, ...]) -> None:
        """A quasi-static body moves little per step; one that turns or drops far in one step lost
        its support and went over (a real robot would be falling; a toe that catches it is luck)."""
        s = self.settings
        turn = math.acos(max(-1.0, min(1.0, (float(np.trace(self.rot @ rot0.T)) - 1.0) / 2.0)))
        shift = float(np.linalg.norm(self.com - com0))
        if turn > s.max_step_rotation_rad or shift > s.max_step_translation_m:
            self._fall("tipping", f"the body turned {math.degrees(turn):.1f} degrees and moved {shift * 1000:.0f} mm "
                       f"in one step (limits {math.degrees(s.max_step_rotation_rad):.0f} degrees, "
                       f"{s.max_step_translation_m * 1000:.0f} mm): it lost its support", supports)

    def stability(self) -> float:
        """Smallest eigenvalue of the body's stiffness [N/m] (rotations scaled by the nominal
        height), with the contacts held; below 0 the stance is unstable (it tips)."""
        with self.emulator.lock:          # the realtime clock may be stepping the body
            idx = self._stance_idx()
            if not len(idx):
                return -math.inf
            return self._stability(idx)

    def _stability(self, idx: np.ndarray) -> float:
        ev = self._evaluate(self.com, self.rot, idx)
        jac = self._jacobian(ev, idx, self._stance_names(), {}, True)
        self._jac_cache[(tuple(self._stance_names()), (), True)] = jac
        return self._min_stiffness(jac)

    def _min_stiffness(self, jac: np.ndarray) -> float:
        scale = np.array([1.0, 1.0, 1.0, self.length, self.length, self.length])
        ks = -jac / np.outer(scale, scale)
        return float(np.linalg.eigvalsh(0.5 * (ks + ks.T))[0])

    # -- feeding the emulator ------------------------------------------------------------------
    def _apply(self) -> None:
        for li, leg in enumerate(self.leg_names):
            if leg not in self.contacts:
                continue
            for k in range(self.n):
                j = li * self.n + k
                self._shafts[j].clamp(self.q[li, k], -self._last_tau[li, k])

    def _make_state(self) -> BodyState:
        toes = self._toes_world()
        q, tau, forces, modes, surf, slip = {}, {}, {}, {}, {}, {}
        for li, leg in enumerate(self.leg_names):
            c = self.contacts.get(leg)
            for k in range(self.n):
                j = li * self.n + k
                q[self.joint_names[j]] = float(self.q[li, k])
                if c is not None:
                    tau[self.joint_names[j]] = float(self._last_tau[li, k])
                else:
                    tau[self.joint_names[j]] = float(sum(s.params.direction * s.torque_nm for s in self._shafts[j].servos))
            forces[leg] = self._last_forces.get(leg, np.zeros(3)).copy() if c is not None else np.zeros(3)
            modes[leg] = "swing" if c is None else ("slip" if c.slipping else "stick")
            surf[leg] = None if c is None else c.surface.name
            slip[leg] = 0.0 if c is None else c.slip_m
            if c is not None:
                toes[li] = c.anchor
        return BodyState(self.emulator.sim_time_s, self.com.copy(), _rpy_of(self.rot), q, tau,
                         {leg: toes[li].copy() for li, leg in enumerate(self.leg_names)}, forces, modes, surf,
                         slip, self.supported, self.iterations, self.fall,
                         {leg: t.copy() for leg, t in self._last_tc.items() if leg in self.contacts})
