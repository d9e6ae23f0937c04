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
whose force leaves the friction cone slides along its surface, in the direction the leg pushes it,
until the force is back on the cone (Δa = T (TᵀKT)^-1 Tᵀ(f_t* - f_t)); a swing toe that reaches a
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
from dataclasses import dataclass, field

import numpy as np

from drivers.emulator import BusEmulator
from silvia.robot import Robot
from silvia.scenario import Surface
from silvia.sim.config import SimSettings, load_sim_settings
from silvia.sim.legs import LegChains, cross
from silvia.sim.springs import JointSprings

__all__ = ["BodyState", "Contact", "FallReport", "RobotBody", "RobotFell"]

logger = logging.getLogger(__name__)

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


def _skew(v: np.ndarray) -> np.ndarray:
    """[v]× for (..., 3) -> (..., 3, 3)."""
    z = np.zeros(v.shape[:-1])
    return np.stack([np.stack([z, -v[..., 2], v[..., 1]], -1),
                     np.stack([v[..., 2], z, -v[..., 0]], -1),
                     np.stack([-v[..., 1], v[..., 0], z], -1)], -2)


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
    stiff: np.ndarray = field(default_factory=lambda: np.zeros((0, 3, 3)))  # (S, 3, 3)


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
        self.settings = settings or load_sim_settings()
        self.body_fixed = body_fixed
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
        self.contacts: dict[str, Contact] = {}
        for leg, (p, sname) in contacts.items():
            if leg not in self.leg_names:
                raise ValueError(f"unknown leg {leg!r}; legs are {list(self.leg_names)}")
            if sname not in self.surfaces:
                raise ValueError(f"leg {leg}: unknown surface {sname!r}; surfaces are {sorted(self.surfaces)}")
            s = self.surfaces[sname]
            p = np.asarray(p, dtype=float)
            self.contacts[leg] = Contact(leg, s, p - float(s.distance(p)) * np.asarray(s.normal))
        self.supported = True
        self._stable_key: tuple[str, ...] | None = None
        self._stable_lam = math.inf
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
        if self.supported and not self.body_fixed:
            idx = self._stance_idx()
            joints = (idx[:, None] * self.n + np.arange(self.n)).ravel()
            if len(joints) and bool(np.all(self.springs.active[joints])):
                self.supported = False
                logger.info("robot body: torque on at every stance joint, the robot stands on its legs")
        saved = (self.com.copy(), self.rot.copy(), self.q.copy(),
                 {k: Contact(c.leg, c.surface, c.anchor.copy(), c.slipping, c.slip_m) for k, c in self.contacts.items()})
        for c in self.contacts.values():
            c.slipping = False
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
        if self.fall is not None:
            self.com, self.rot, self.q, self.contacts = saved
            return
        self._apply()

    # -- the equilibrium -------------------------------------------------------------------
    def _evaluate(self, com: np.ndarray, rot: np.ndarray, idx: np.ndarray, anchors: np.ndarray | None = None,
                  seed: np.ndarray | None = None) -> _Eval:
        s = self.settings
        names = [self.leg_names[i] for i in idx]
        if anchors is None:
            anchors = np.array([self.contacts[leg].anchor for leg in names]).reshape(-1, 3)
        if seed is None:
            seed = self.q[idx]
        if len(idx) == 0:
            z = np.zeros((0, 3))
            return _Eval(np.zeros((0, self.n)), np.zeros(0), np.zeros((0, 3, self.n)), np.zeros((0, self.n)),
                         np.zeros((0, self.n)), z, z, np.array([0.0, 0.0, -self.mg, 0.0, 0.0, 0.0]))
        target = (anchors - com) @ rot + self.chains.com_b
        q, _, jac, err = self.chains.ik(target, seed, idx, tol=s.ik_tolerance_m)
        joints = idx[:, None] * self.n + np.arange(self.n)
        tau, k = self.springs.torque(joints, q)
        jw = rot @ jac
        f = -np.linalg.solve(np.swapaxes(jw, -1, -2), tau[..., None])[..., 0]
        r = anchors - com
        wrench = np.concatenate([f.sum(axis=0) + np.array([0.0, 0.0, -self.mg]), cross(r, f).sum(axis=0)])
        return _Eval(q, err, jw, tau, k, f, r, wrench)

    def _stiffness(self, ev: _Eval) -> np.ndarray:
        jinv = np.linalg.inv(ev.jw)
        return np.swapaxes(jinv, -1, -2) @ (ev.k[..., :, None] * jinv)

    def _solve(self, *, move_body: bool, update_contacts: bool) -> bool:
        s = self.settings
        it = 0
        ev = None
        while it < s.max_iterations:
            it += 1
            idx = self._stance_idx()
            names = [self.leg_names[i] for i in idx]
            ev = self._evaluate(self.com, self.rot, idx)
            ev.stiff = self._stiffness(ev) if len(idx) else np.zeros((0, 3, 3))
            force_ok = np.linalg.norm(ev.wrench[:3]) <= s.force_tolerance_n
            moment_ok = np.linalg.norm(ev.wrench[3:]) <= s.moment_tolerance_nm
            settled = (force_ok and moment_ok) or not move_body
            if settled and update_contacts and len(idx):
                # the active set changes only at an equilibrium: forces mid-iteration mean nothing
                normals = np.array([self.contacts[n].surface.normal for n in names])
                fn = np.einsum("ij,ij->i", ev.f, normals)
                worst = int(np.argmin(fn))
                if fn[worst] < -s.release_force_n:
                    self._release(names[worst])
                    if not self.contacts and not self.supported:
                        self._fall("support_lost", "every toe has left its surface")
                        return False
                    continue
                if self._slide(names, ev, fn, normals) > 1e-12:
                    continue
            if settled:
                break
            if not len(idx):
                self._fall("support_lost", "no toe touches a surface")
                return False
            h = self._gn_hessian(ev, names)
            dx = self._newton_step(h, ev.wrench)
            self.com = self.com + dx[:3]
            self.rot = _exp(dx[3:]) @ self.rot
            self.q[idx] = ev.q
        else:
            self.iterations = it
            if ev is not None and move_body:
                self._no_equilibrium(ev)
                return False
        self.iterations = it
        if ev is not None:
            self._accept(ev)
        return True

    def _slide(self, names: list[str], ev: _Eval, fn: np.ndarray, normals: np.ndarray) -> float:
        s = self.settings
        moved = 0.0
        for i, leg in enumerate(names):
            c = self.contacts[leg]
            f = ev.f[i]
            ft = f - fn[i] * normals[i]
            ftn = float(np.linalg.norm(ft))
            cap = c.surface.mu * max(float(fn[i]), 0.0)
            if ftn <= cap * (1.0 + s.friction_tolerance) or ftn < 1e-12:
                continue
            t = np.column_stack(c.surface.tangents)                 # (3, 2)
            want = ft * (cap / ftn)
            ktt = t.T @ ev.stiff[i] @ t
            rhs = t.T @ (want - ft)
            try:
                da = np.linalg.solve(ktt, rhs)
            except np.linalg.LinAlgError:
                da = np.linalg.lstsq(ktt, rhs, rcond=None)[0]
            step = float(np.linalg.norm(da))
            if step > s.max_slide_per_iteration_m:
                da *= s.max_slide_per_iteration_m / step
                step = s.max_slide_per_iteration_m
            c.anchor = c.anchor + t @ da
            c.slip_m += step
            c.slipping = True
            moved = max(moved, step)
        return moved

    def _gn_hessian(self, ev: _Eval, names: list[str]) -> np.ndarray:
        h = np.zeros((6, 6))
        for i, leg in enumerate(names):
            k = ev.stiff[i]
            c = self.contacts[leg]
            if c.slipping:      # sliding: only the normal direction holds (Schur complement)
                n = np.asarray(c.surface.normal)
                t = np.column_stack(c.surface.tangents)
                ktt = t.T @ k @ t
                knt = n @ k @ t
                kn = float(n @ k @ n - knt @ np.linalg.pinv(ktt) @ knt)
                k = max(kn, 0.0) * np.outer(n, n)
            a = np.hstack([np.eye(3), -_skew(ev.r[i])])
            h += a.T @ k @ a
        return h

    def _newton_step(self, h: np.ndarray, wrench: np.ndarray) -> np.ndarray:
        s = self.settings
        scale = np.array([1.0, 1.0, 1.0, self.length, self.length, self.length])
        hs = h / np.outer(scale, scale)
        ws = wrench / scale
        lam = 1e-9 * max(float(np.trace(hs)), 1.0)
        dxs = np.linalg.solve(hs + lam * np.eye(6), ws)
        dx = dxs / scale
        ratio = max(np.linalg.norm(dx[:3]) / s.max_step_m, np.linalg.norm(dx[3:]) / s.max_step_rad, 1.0)
        return dx / ratio

    def _no_equilibrium(self, ev: _Eval) -> None:
        names = self._stance_names()
        h = self._gn_hessian(ev, names)
        scale = np.array([1.0, 1.0, 1.0, self.length, self.length, self.length])
        lam_min = float(np.linalg.eigvalsh(h / np.outer(scale, scale))[0])
        if lam_min <= self.settings.stability_margin * max(1.0, float(np.trace(h[:3, :3]))) * 1e-3:
            self._fall("tipping", f"the loaded toes ({', '.join(names)}) let the body turn freely: no support "
                       "against tipping", tuple(names))
        else:
            self._fall("no_equilibrium", f"no static equilibrium within {self.settings.max_iterations} "
                       f"iterations (net force {np.linalg.norm(ev.wrench[:3]):.3g} N, moment "
                       f"{np.linalg.norm(ev.wrench[3:]):.3g} N·m)", tuple(names))

    def _accept(self, ev: _Eval) -> None:
        idx = self._stance_idx()
        names = [self.leg_names[i] for i in idx]
        self.q[idx] = ev.q
        self._last_forces = {leg: ev.f[i].copy() for i, leg in enumerate(names)}
        self._last_err = {leg: float(ev.err[i]) for i, leg in enumerate(names)}
        self._last_tau[idx] = ev.tau
        joints = idx[:, None] * self.n + np.arange(self.n)
        self.springs.settle(joints, ev.q)

    def _release(self, leg: str) -> None:
        logger.info("robot body: %s lets go of %s", leg, self.contacts[leg].surface.name)
        del self.contacts[leg]
        li = self.leg_names.index(leg)
        self._last_tau[li] = 0.0
        self._last_forces.pop(leg, None)
        for k in range(self.n):
            self._shafts[li * self.n + k].release()

    def _land_swing_toes(self) -> bool:
        """Swing toes that reached a surface become contacts; True if any did."""
        landed = False
        toes = self._toes_world()
        for li, leg in enumerate(self.leg_names):
            if leg in self.contacts:
                continue
            p = toes[li]
            for surf in self.surfaces.values():
                d = float(surf.distance(p))
                if d <= 0.0:
                    foot = p - d * np.asarray(surf.normal)
                    if surf.contains(foot):
                        self.contacts[leg] = Contact(leg, surf, foot)
                        logger.info("robot body: %s lands on %s", leg, surf.name)
                        landed = True
                        break
        return landed

    def _toes_world(self) -> np.ndarray:
        toe_b, _ = self.chains.fk_jac(self.q)
        return self.com + (toe_b - self.chains.com_b) @ self.rot.T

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
        if self.iterations > 1 or key != self._stable_key:   # the pose moved or the supports changed
            self._stable_lam = self.stability()
            self._stable_key = key
        lam = self._stable_lam
        if lam < s.stability_margin:
            self._fall("tipping", f"the stance is unstable (smallest stiffness {lam:.3g} N/m): the body "
                       "would tip over", tuple(self._stance_names()))

    def stability(self, eps: float = 1e-6) -> float:
        """Smallest eigenvalue of the body's stiffness [N/m] (rotations scaled by the nominal
        height), by finite differences of the net wrench with the contacts held; < 0: unstable."""
        idx = self._stance_idx()
        if not len(idx):
            return -math.inf
        base = self._evaluate(self.com, self.rot, idx).wrench
        d = np.zeros((6, 6))
        for k in range(6):
            dx = np.zeros(6)
            dx[k] = eps
            w = self._evaluate(self.com + dx[:3], _exp(dx[3:]) @ self.rot, idx).wrench
            d[:, k] = (w - base) / eps
        scale = np.array([1.0, 1.0, 1.0, self.length, self.length, self.length])
        stiff = -d / np.outer(scale, scale)
        return float(np.linalg.eigvalsh(0.5 * (stiff + stiff.T))[0])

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
                         slip, self.supported, self.iterations, self.fall)
