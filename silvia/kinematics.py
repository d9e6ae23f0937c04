"""Forward kinematics, leg Jacobians and inverse kinematics for point-toe serial legs.

One description of the chain serves numpy (batched over leading axes; what the verifier and the
executor's per-tick path use) and CasADi symbols (for the planner), so the planner and the verifier
cannot disagree about the robot's geometry. CasADi is imported only when a CasADi symbol is passed:
importing this module, and every numpy call, stays numpy only.

Inverse kinematics: a yaw-pitch-pitch chain (SiLVIA's legs) is solved in closed form (up to four
branches, the one within the joint limits nearest the seed is returned); any other chain falls back
to a vectorised damped-least-squares solve from several seeds.

Conventions (the robot YAML's): T(xyz, rpy) is translation xyz and rotation Rz(y)·Ry(p)·Rx(r);
a leg is T = T(mount) · Π_k [T(xyz_k, rpy_k) · Rot(axis_k, q_k)], toe = T · toe_point.
World pose of the body: p_world = com_world + R(rpy) · (p_body - com_b).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from silvia.errors import KinematicsError
from silvia.robot import Leg, Robot

__all__ = [
    "LegKinematics",
    "RobotKinematics",
    "rpy_to_matrix",
    "toe_world",
]

log = logging.getLogger(__name__)


def _is_casadi(x: Any) -> bool:
    """True for CasADi SX/MX/DM, decided without importing CasADi."""
    return type(x).__module__.split(".")[0] == "casadi"


def _rpy_np(r: Any, p: Any, y: Any) -> np.ndarray:
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    out = np.empty(np.shape(r) + (3, 3))
    out[..., 0, 0] = cy * cp
    out[..., 0, 1] = cy * sp * sr - sy * cr
    out[..., 0, 2] = cy * sp * cr + sy * sr
    out[..., 1, 0] = sy * cp
    out[..., 1, 1] = sy * sp * sr + cy * cr
    out[..., 1, 2] = sy * sp * cr - cy * sr
    out[..., 2, 0] = -sp
    out[..., 2, 1] = cp * sr
    out[..., 2, 2] = cp * cr
    return out


def _rpy_ca(r: Any, p: Any, y: Any) -> Any:
    import casadi as ca

    cr, sr, cp, sp, cy, sy = ca.cos(r), ca.sin(r), ca.cos(p), ca.sin(p), ca.cos(y), ca.sin(y)
    return ca.vertcat(
        ca.horzcat(cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
        ca.horzcat(sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
        ca.horzcat(-sp, cp * sr, cp * cr),
    )


def rpy_to_matrix(rpy: Any) -> Any:
    """R = Rz(yaw)·Ry(pitch)·Rx(roll); numpy (..., 3) -> (..., 3, 3), or a CasADi 3-vector -> 3x3."""
    if _is_casadi(rpy):
        return _rpy_ca(rpy[0], rpy[1], rpy[2])
    rpy = np.asarray(rpy, dtype=float)
    return _rpy_np(rpy[..., 0], rpy[..., 1], rpy[..., 2])


def _skew(a: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product over the last axis (np.cross is slow for small arrays)."""
    return np.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
                     a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], axis=-1)


@dataclass(frozen=True)
class _Joint:
    xyz: np.ndarray  # (3,) offset in the parent frame
    rfix: np.ndarray  # (3, 3) fixed rotation
    axis: np.ndarray  # (3,) unit axis in the joint frame
    skew: np.ndarray  # [axis]x
    outer: np.ndarray  # axis axis^T


@dataclass(frozen=True)
class _YawPitchPitch:
    """A yaw joint, then two parallel pitch joints, links along the leg's x axis (closed-form IK).

    In the frame of joint 0 (origin ``t0``, orientation ``r0`` in the body frame), the toe is
    Rz(s0 q0)·(a + L1 cos e1 + L2 cos(e1 + e2), 0, L1 sin e1 + L2 sin(e1 + e2)) with the
    elevations e1 = -s1 q1 and e2 = -s2 q2 (s = the sign of each axis)."""

    t0: np.ndarray
    r0: np.ndarray
    s0: float
    s1: float
    s2: float
    a: float
    l1: float
    l2: float

    @classmethod
    def detect(cls, leg: Leg, mount: tuple[np.ndarray, np.ndarray], joints: list[_Joint]) -> "_YawPitchPitch | None":
        if len(joints) != 3:
            return None
        j0, j1, j2 = joints
        toe = np.asarray(leg.toe, dtype=float)
        eye = np.eye(3)
        z, y = np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0])
        ok = (np.allclose(np.abs(j0.axis), z) and np.allclose(np.abs(j1.axis), y) and np.allclose(np.abs(j2.axis), y)
              and np.allclose(j1.rfix, eye) and np.allclose(j2.rfix, eye)
              and np.allclose(j1.xyz[1:], 0.0) and np.allclose(j2.xyz[1:], 0.0) and np.allclose(toe[1:], 0.0)
              and j2.xyz[0] > 0 and toe[0] > 0)
        if not ok:
            return None
        t, rm = mount
        return cls(t + rm @ j0.xyz, rm @ j0.rfix, float(j0.axis[2]), float(j1.axis[1]), float(j2.axis[1]),
                   float(j1.xyz[0]), float(j2.xyz[0]), float(toe[0]))

    def branches(self, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Targets (B, 3) body frame -> (q (B, 4, 3) for the four branches, reach residual (B, 4) [m],
        zero where the branch reaches the target exactly)."""
        v = (target - self.t0) @ self.r0  # in joint 0's frame: r0^T (target - t0)
        rho = np.hypot(v[:, 0], v[:, 1])
        yaw_fwd = np.arctan2(v[:, 1], v[:, 0])
        yaw_back = np.arctan2(-v[:, 1], -v[:, 0])
        qs, res = [], []
        for yaw, xp in ((yaw_fwd, rho), (yaw_back, -rho)):
            r, zz = xp - self.a, v[:, 2]
            dist = np.hypot(r, zz)
            d = (dist ** 2 - self.l1 ** 2 - self.l2 ** 2) / (2 * self.l1 * self.l2)
            # out of reach: the nearest the planar chain gets (stretched or folded) along the same ray
            resid = np.maximum(dist - (self.l1 + self.l2), 0.0) + np.maximum(abs(self.l1 - self.l2) - dist, 0.0)
            dc = np.clip(d, -1.0, 1.0)
            for sign in (1.0, -1.0):
                e2 = sign * np.arccos(dc)
                e1 = np.arctan2(zz, r) - np.arctan2(self.l2 * np.sin(e2), self.l1 + self.l2 * np.cos(e2))
                qs.append(np.stack([self.s0 * yaw, -self.s1 * e1, -self.s2 * e2], axis=-1))
                res.append(resid)
        return np.stack(qs, axis=1), np.stack(res, axis=1)


def _wrap_into(q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Shift angles by ±2π when that brings them inside [lower, upper]."""
    two_pi = 2 * np.pi
    for shift in (two_pi, -two_pi):
        moved = q + shift
        better = (moved >= lower) & (moved <= upper) & ~((q >= lower) & (q <= upper))
        q = np.where(better, moved, q)
    return q


class LegKinematics:
    """FK, Jacobian and IK of one leg, in the body frame.

    ``q`` is shape (..., n) for numpy (batched) or an n-vector CasADi symbol.
    """

    def __init__(self, leg: Leg):
        self.leg = leg
        self.n = len(leg.joints)
        self.lower = leg.lower
        self.upper = leg.upper
        self._mount = (np.asarray(leg.mount_xyz, dtype=float), _rpy_np(*leg.mount_rpy))
        self._joints = []
        for j in leg.joints:
            axis = np.asarray(j.axis, dtype=float)
            axis = axis / np.linalg.norm(axis)
            self._joints.append(_Joint(np.asarray(j.xyz, dtype=float), _rpy_np(*j.rpy), axis, _skew(axis),
                                       np.outer(axis, axis)))
        self._toe = np.asarray(leg.toe, dtype=float)
        self._closed = _YawPitchPitch.detect(leg, self._mount, self._joints)
        self._ca: tuple[Any, Any] | None = None  # CasADi fk/jacobian functions, built on first use

    @property
    def closed_form(self) -> bool:
        """True when IK is solved in closed form (a yaw-pitch-pitch chain)."""
        return self._closed is not None

    # -- numpy chain ------------------------------------------------------------------------------
    def _chain(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(toe (..., 3), Jacobian d toe / d q (..., 3, n)) in the body frame."""
        q = np.asarray(q, dtype=float)
        batch = q.shape[:-1]
        t, rm = self._mount
        pos = np.broadcast_to(t, batch + (3,))
        rot = np.broadcast_to(rm, batch + (3, 3))
        origins, axes = [], []
        eye = np.eye(3)
        for k, jt in enumerate(self._joints):
            pos = pos + rot @ jt.xyz
            rot = rot @ jt.rfix
            origins.append(pos)
            axes.append(rot @ jt.axis)
            c, s = np.cos(q[..., k])[..., None, None], np.sin(q[..., k])[..., None, None]
            rot = rot @ (c * eye + s * jt.skew + (1.0 - c) * jt.outer)
        toe = pos + rot @ self._toe
        jac = np.stack([_cross(a, toe - o) for a, o in zip(axes, origins)], axis=-1)
        return toe, jac

    # -- CasADi chain (planner only) --------------------------------------------------------------
    def _chain_casadi(self, q: Any) -> tuple[Any, Any]:
        import casadi as ca

        t, rm = self._mount
        pos: Any = ca.DM(t)
        rot: Any = ca.DM(rm)
        origins, axes = [], []
        for k, jt in enumerate(self._joints):
            pos = pos + ca.mtimes(rot, ca.DM(jt.xyz))
            rot = ca.mtimes(rot, ca.DM(jt.rfix))
            origins.append(pos)
            axes.append(ca.mtimes(rot, ca.DM(jt.axis)))
            c, s = ca.cos(q[k]), ca.sin(q[k])
            rot = ca.mtimes(rot, c * ca.DM(np.eye(3)) + s * ca.DM(jt.skew) + (1 - c) * ca.DM(jt.outer))
        toe = pos + ca.mtimes(rot, ca.DM(self._toe))
        return toe, ca.horzcat(*[ca.cross(a, toe - o) for a, o in zip(axes, origins)])

    def _casadi_functions(self) -> tuple[Any, Any]:
        if self._ca is None:
            import casadi as ca

            q = ca.SX.sym("q", self.n)
            p, jac = self._chain_casadi(q)
            self._ca = (ca.Function(f"fk_{self.leg.name}", [q], [p]), ca.Function(f"jac_{self.leg.name}", [q], [jac]))
        return self._ca

    # -- public -----------------------------------------------------------------------------------
    def fk(self, q: Any) -> Any:
        """Toe position in the body frame [m]; numpy (..., n) -> (..., 3), or CasADi symbolic."""
        if _is_casadi(q):
            return self._casadi_functions()[0](q)
        return self._chain(q)[0]

    def chain_points(self, q: Any) -> np.ndarray:
        """Mount origin, each joint origin and the toe, body frame [m]: (..., n + 2, 3), numpy.

        The same chain as :meth:`fk` (for drawing a leg as links); not for CasADi symbols.
        """
        q = np.asarray(q, dtype=float)
        t, rmat = self._mount
        batch = q.shape[:-1]
        pos = np.broadcast_to(t, batch + (3,))
        rot = np.broadcast_to(rmat, batch + (3, 3))
        points = [pos]
        eye = np.eye(3)
        for k, jt in enumerate(self._joints):
            pos = pos + rot @ jt.xyz
            rot = rot @ jt.rfix
            points.append(pos)
            c, s = np.cos(q[..., k])[..., None, None], np.sin(q[..., k])[..., None, None]
            rot = rot @ (c * eye + s * jt.skew + (1.0 - c) * jt.outer)
        points.append(pos + rot @ self._toe)
        return np.stack(points, axis=-2)

    def chain_points_casadi(self, q: Any) -> list[Any]:
        """Each joint origin and the toe in the body frame, as CasADi 3-vectors (planner only)."""
        import casadi as ca

        t, rm = self._mount
        pos: Any = ca.DM(t)
        rot: Any = ca.DM(rm)
        points = []
        for k, jt in enumerate(self._joints):
            pos = pos + ca.mtimes(rot, ca.DM(jt.xyz))
            rot = ca.mtimes(rot, ca.DM(jt.rfix))
            points.append(pos)
            c, s = ca.cos(q[k]), ca.sin(q[k])
            rot = ca.mtimes(rot, c * ca.DM(np.eye(3)) + s * ca.DM(jt.skew) + (1 - c) * ca.DM(jt.outer))
        return points + [pos + ca.mtimes(rot, ca.DM(self._toe))]

    def jacobian(self, q: Any) -> Any:
        """d toe / d q in the body frame; numpy (..., n) -> (..., 3, n), or CasADi 3xn."""
        if _is_casadi(q):
            return self._casadi_functions()[1](q)
        return self._chain(q)[1]

    def tip_frame(self, q: Any) -> tuple[Any, Any]:
        """(rotation of the last joint's frame (3, 3), angular Jacobian d omega / d q (3, n)), body
        frame; numpy (n,) or CasADi. For a contact torque t on the toe the joints hold J_w^T t (bar toes)."""
        if _is_casadi(q):
            import casadi as ca

            rot: Any = ca.DM(self._mount[1])
            axes = []
            for k, jt in enumerate(self._joints):
                rot = ca.mtimes(rot, ca.DM(jt.rfix))
                axes.append(ca.mtimes(rot, ca.DM(jt.axis)))
                c, s = ca.cos(q[k]), ca.sin(q[k])
                rot = ca.mtimes(rot, c * ca.DM(np.eye(3)) + s * ca.DM(jt.skew) + (1 - c) * ca.DM(jt.outer))
            return rot, ca.horzcat(*axes)
        q = np.asarray(q, dtype=float)
        rot = self._mount[1]
        axes = []
        for k, jt in enumerate(self._joints):
            rot = rot @ jt.rfix
            axes.append(rot @ jt.axis)
            c, s = np.cos(q[k]), np.sin(q[k])
            rot = rot @ (c * np.eye(3) + s * jt.skew + (1.0 - c) * jt.outer)
        return rot, np.stack(axes, axis=-1)

    def within_limits(self, q: np.ndarray, tol: float = 1e-9) -> bool:
        q = np.asarray(q, dtype=float)
        return bool(np.all(q >= self.lower - tol) and np.all(q <= self.upper + tol))

    def ik_batch(self, targets: np.ndarray, seed: np.ndarray | None = None, *,
                 tol: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
        """Joint angles for many body-frame targets (B, 3) at once -> (q (B, n), reached (B,) bool).

        Where a target cannot be reached within the joint limits, q is the closest the solver got
        (within limits) and ``reached`` is False. ``seed`` (n,) or (B, n) picks the branch nearest
        to it (default: the joint-limit-clipped zero posture)."""
        targets = np.atleast_2d(np.asarray(targets, dtype=float))
        B = targets.shape[0]
        ref = np.clip(np.zeros(self.n), self.lower, self.upper) if seed is None else np.asarray(seed, dtype=float)
        ref = np.broadcast_to(ref, (B, self.n))
        if self._closed is None:
            return self._numeric_batch(targets, [ref, np.clip(np.zeros(self.n), self.lower, self.upper)], tol=tol)
        qs, resid = self._closed.branches(targets)  # (B, 4, n), (B, 4)
        qs = _wrap_into(qs, self.lower, self.upper)
        inside = np.all((qs >= self.lower - 1e-9) & (qs <= self.upper + 1e-9), axis=-1)
        qc = np.clip(qs, self.lower, self.upper)
        err = np.linalg.norm(self._chain(qc)[0] - targets[:, None, :], axis=-1)  # (B, 4)
        good = inside & (err < tol)
        # prefer exact in-limit branches, nearest the seed; otherwise the branch whose clipped pose gets closest
        score = np.where(good, np.linalg.norm(qc - ref[:, None, :], axis=-1), np.inf)
        pick = np.where(good.any(axis=1), np.argmin(score, axis=1), np.argmin(err + resid, axis=1))
        rows = np.arange(B)
        return qc[rows, pick], good[rows, pick]

    def _numeric_batch(self, targets: np.ndarray, seeds: list[np.ndarray], *, tol: float,
                       max_iter: int = 100) -> tuple[np.ndarray, np.ndarray]:
        """Damped least squares, clamped to the joint limits, from every seed at once (B, K)."""
        B, n = targets.shape[0], self.n
        q = np.clip(np.stack([np.broadcast_to(s, (B, n)) for s in seeds], axis=1), self.lower, self.upper)  # (B, K, n)
        tgt = targets[:, None, :]
        lam = np.full(q.shape[:2], 1e-3)
        p, jac = self._chain(q)
        err = np.linalg.norm(tgt - p, axis=-1)
        eye = np.eye(n)
        for _ in range(max_iter):
            active = (err >= tol) & (lam <= 1e6)
            if not active.any():
                break
            jt = np.swapaxes(jac, -1, -2)
            step = np.linalg.solve(jt @ jac + lam[..., None, None] * eye, (jt @ (tgt - p)[..., None]))[..., 0]
            q_new = np.clip(q + step, self.lower, self.upper)
            p_new, jac_new = self._chain(q_new)
            err_new = np.linalg.norm(tgt - p_new, axis=-1)
            better = active & (err_new < err)
            q = np.where(better[..., None], q_new, q)
            p = np.where(better[..., None], p_new, p)
            jac = np.where(better[..., None, None], jac_new, jac)
            err = np.where(better, err_new, err)
            lam = np.where(better, np.maximum(lam / 3, 1e-9), np.where(active, lam * 10, lam))
        done = err < tol
        best = np.where(done.any(axis=1), np.argmax(done, axis=1), np.argmin(err, axis=1))  # first seed that converged
        rows = np.arange(B)
        return q[rows, best], done[rows, best]

    def ik_numeric(self, target_body: Sequence[float], seeds: Sequence[Sequence[float]] | None = None,
                   tol: float = 1e-6, max_iter: int = 100) -> tuple[np.ndarray, float]:
        """The numeric fallback for any chain: (q within limits, distance left to the target [m])."""
        target = np.asarray(target_body, dtype=float)
        cand = [np.asarray(s, dtype=float) for s in (seeds or [])]
        cand += [np.clip(np.zeros(self.n), self.lower, self.upper), 0.5 * (self.lower + self.upper)]
        rng = np.random.default_rng(0)
        cand += [rng.uniform(self.lower, self.upper) for _ in range(6)]
        q, _ = self._numeric_batch(target[None], cand, tol=tol, max_iter=max_iter)
        return q[0], float(np.linalg.norm(target - self._chain(q[0])[0]))

    def ik(self, target_body: Sequence[float], seeds: Sequence[Sequence[float]] | None = None,
           tol: float = 1e-6, max_iter: int = 100) -> np.ndarray:
        """Joint angles [rad] within limits that put the toe at ``target_body`` [m, body frame].

        Closed form for a yaw-pitch-pitch chain (the branch nearest the first seed), else damped
        least squares from several seeds. Raises :class:`KinematicsError` with the closest distance
        reached when the target is out of reach within the joint limits.
        """
        target = np.asarray(target_body, dtype=float)
        if self._closed is not None:
            seed = np.asarray(seeds[0], dtype=float) if seeds else None
            q, ok = self.ik_batch(target[None], seed, tol=tol)
            if ok[0]:
                return q[0]
        q, err = self.ik_numeric(target, seeds, tol=tol, max_iter=max_iter)
        if err < tol:
            return q
        raise KinematicsError(
            f"leg {self.leg.name}: target {np.round(target, 4).tolist()} m (body frame) is out of reach "
            f"within the joint limits; the closest toe position found is {err * 1000:.1f} mm away"
            f" at q = {np.round(q, 3).tolist()} rad"
        )


def toe_world(com_world: Any, rpy: Any, com_body: Sequence[float], toe_body: Any) -> Any:
    """World position of a body-frame point: com + R(rpy)·(p_body - com_b)."""
    rot = rpy_to_matrix(rpy)
    if _is_casadi(rpy) or _is_casadi(toe_body):
        import casadi as ca

        return com_world + ca.mtimes(rot, toe_body - ca.DM(list(com_body)))
    return com_world + np.einsum("...ij,...j->...i", rot, np.asarray(toe_body) - np.asarray(com_body, dtype=float))


class RobotKinematics:
    """Kinematics of every leg of a robot (built once, reused)."""

    def __init__(self, robot: Robot):
        self.robot = robot
        self.legs = {leg.name: LegKinematics(leg) for leg in robot.legs}

    def __getitem__(self, leg_name: str) -> LegKinematics:
        return self.legs[leg_name]

    def to_body(self, com_world: Any, rpy: Any, p_world: Any) -> np.ndarray:
        """Body-frame coordinates of world points; broadcasts over leading axes."""
        rot = rpy_to_matrix(np.asarray(rpy, dtype=float))
        d = np.asarray(p_world, dtype=float) - np.asarray(com_world, dtype=float)
        return np.einsum("...ji,...j->...i", rot, d) + np.asarray(self.robot.com)

    def ik_world(self, leg_name: str, com_world: Sequence[float], rpy: Sequence[float],
                 p_world: Sequence[float], seeds: Sequence[Sequence[float]] | None = None) -> np.ndarray:
        """Joint angles that put ``leg_name``'s toe at a world point, for a given body pose."""
        return self.legs[leg_name].ik(self.to_body(com_world, rpy, p_world), seeds=seeds)

    def fk_world(self, leg_name: str, com_world: Sequence[float], rpy: Sequence[float], q: Sequence[float]) -> np.ndarray:
        toe_b = self.legs[leg_name].fk(np.asarray(q, dtype=float))
        return toe_world(np.asarray(com_world, dtype=float), np.asarray(rpy, dtype=float), self.robot.com, toe_b)

    def jacobian_world(self, leg_name: str, rpy: Sequence[float], q: Sequence[float]) -> np.ndarray:
        """d toe_world / d q (body pose fixed): R(rpy) · J_body(q)."""
        return rpy_to_matrix(np.asarray(rpy, dtype=float)) @ self.legs[leg_name].jacobian(np.asarray(q, dtype=float))
