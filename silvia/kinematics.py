"""Forward kinematics, leg Jacobians and inverse kinematics for point-toe serial legs.

One implementation of the chain serves both numpy (batched over leading axes) and CasADi symbols
(for the planner), so the planner and the verifier cannot disagree about the robot's geometry.

Conventions (the robot YAML's): T(xyz, rpy) is translation xyz and rotation Rz(y)·Ry(p)·Rx(r);
a leg is T = T(mount) · Π_k [T(xyz_k, rpy_k) · Rot(axis_k, q_k)], toe = T · toe_point.
World pose of the body: p_world = com_world + R(rpy) · (p_body - com_b).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np

from silvia.errors import KinematicsError
from silvia.robot import Leg, Robot

__all__ = [
    "LegKinematics",
    "RobotKinematics",
    "rpy_to_matrix",
    "toe_world",
]


class _NumpyOps:
    """Batched numpy: scalars have shape (...), vectors (..., 3), matrices (..., 3, 3)."""

    cos = staticmethod(np.cos)
    sin = staticmethod(np.sin)

    @staticmethod
    def mat3(rows: Sequence[Sequence[Any]]) -> np.ndarray:
        shape = np.broadcast(*[np.asarray(x) for r in rows for x in r]).shape
        return np.stack([np.stack([np.broadcast_to(x, shape) for x in r], axis=-1) for r in rows], axis=-2)

    @staticmethod
    def matmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return a @ b

    @staticmethod
    def matvec(a: np.ndarray, v: np.ndarray) -> np.ndarray:
        return np.einsum("...ij,...j->...i", a, v)

    @staticmethod
    def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return np.cross(a, b)

    @staticmethod
    def const_vec(x: Sequence[float]) -> np.ndarray:
        return np.asarray(x, dtype=float)

    @staticmethod
    def columns(cols: Sequence[np.ndarray]) -> np.ndarray:
        return np.stack(cols, axis=-1)

    @staticmethod
    def entry(q: np.ndarray, k: int) -> np.ndarray:
        return q[..., k]


class _CasadiOps:
    """CasADi SX/MX: vectors are 3x1, matrices 3x3."""

    cos = staticmethod(ca.cos)
    sin = staticmethod(ca.sin)

    @staticmethod
    def mat3(rows: Sequence[Sequence[Any]]) -> Any:
        return ca.vertcat(*[ca.horzcat(*r) for r in rows])

    @staticmethod
    def matmul(a: Any, b: Any) -> Any:
        return ca.mtimes(a, b)

    @staticmethod
    def matvec(a: Any, v: Any) -> Any:
        return ca.mtimes(a, v)

    @staticmethod
    def cross(a: Any, b: Any) -> Any:
        return ca.cross(a, b)

    @staticmethod
    def const_vec(x: Sequence[float]) -> Any:
        return ca.DM(list(x))

    @staticmethod
    def columns(cols: Sequence[Any]) -> Any:
        return ca.horzcat(*cols)

    @staticmethod
    def entry(q: Any, k: int) -> Any:
        return q[k]


def _ops_for(x: Any) -> type[_NumpyOps] | type[_CasadiOps]:
    return _CasadiOps if isinstance(x, (ca.SX, ca.MX, ca.DM)) else _NumpyOps


def _rpy_matrix(ops: Any, r: Any, p: Any, y: Any) -> Any:
    cr, sr, cp, sp, cy, sy = ops.cos(r), ops.sin(r), ops.cos(p), ops.sin(p), ops.cos(y), ops.sin(y)
    return ops.mat3([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def _axis_matrix(ops: Any, axis: Sequence[float], q: Any) -> Any:
    """Rodrigues: R = I cos q + sin q [a]x + (1 - cos q) a a^T."""
    x, y, z = axis
    c, s = ops.cos(q), ops.sin(q)
    v = 1 - c
    return ops.mat3([
        [c + x * x * v, x * y * v - z * s, x * z * v + y * s],
        [y * x * v + z * s, c + y * y * v, y * z * v - x * s],
        [z * x * v - y * s, z * y * v + x * s, c + z * z * v],
    ])


def rpy_to_matrix(rpy: Any) -> Any:
    """R = Rz(yaw)·Ry(pitch)·Rx(roll); numpy (..., 3) -> (..., 3, 3), or a CasADi 3-vector -> 3x3."""
    ops = _ops_for(rpy)
    if ops is _NumpyOps:
        rpy = np.asarray(rpy, dtype=float)
    return _rpy_matrix(ops, ops.entry(rpy, 0), ops.entry(rpy, 1), ops.entry(rpy, 2))


def _const_matrix(xyz_rpy: tuple[Sequence[float], Sequence[float]]) -> tuple[np.ndarray, np.ndarray]:
    xyz, rpy = xyz_rpy
    return np.asarray(xyz, dtype=float), np.asarray(_rpy_matrix(_NumpyOps, *[np.asarray(a) for a in rpy]))


class LegKinematics:
    """FK, Jacobian and IK of one leg, in the body frame.

    ``q`` is shape (..., n) for numpy (batched) or an n-vector CasADi symbol.
    """

    def __init__(self, leg: Leg):
        self.leg = leg
        self.n = len(leg.joints)
        self.lower = leg.lower
        self.upper = leg.upper
        self._mount = _const_matrix((leg.mount_xyz, leg.mount_rpy))
        self._fixed = [_const_matrix((j.xyz, j.rpy)) for j in leg.joints]
        q = ca.SX.sym("q", self.n)
        p, jac = self._chain(q)
        self._fk_fun = ca.Function(f"fk_{leg.name}", [q], [p])
        self._jac_fun = ca.Function(f"jac_{leg.name}", [q], [jac])

    # -- the chain, written once ----------------------------------------------------------------
    def _chain(self, q: Any) -> tuple[Any, Any]:
        """Return (toe position, Jacobian d toe / d q) in the body frame."""
        ops = _ops_for(q)
        t, rmat = self._mount
        pos: Any = ops.const_vec(t)
        rot: Any = ops.mat3([[float(rmat[i, k]) for k in range(3)] for i in range(3)])
        origins, axes = [], []
        for k, (joint, (xyz, rfix)) in enumerate(zip(self.leg.joints, self._fixed)):
            pos = pos + ops.matvec(rot, ops.const_vec(xyz))
            rot = ops.matmul(rot, ops.mat3([[float(rfix[i, m]) for m in range(3)] for i in range(3)]))
            axis_body = ops.matvec(rot, ops.const_vec(joint.axis))
            origins.append(pos)
            axes.append(axis_body)
            rot = ops.matmul(rot, _axis_matrix(ops, joint.axis, ops.entry(q, k)))
        toe = pos + ops.matvec(rot, ops.const_vec(self.leg.toe))
        cols = [ops.cross(a, toe - o) for a, o in zip(axes, origins)]
        return toe, ops.columns(cols)

    # -- numeric --------------------------------------------------------------------------------
    def fk(self, q: Any) -> Any:
        """Toe position in the body frame [m]; numpy (..., n) -> (..., 3), or CasADi symbolic."""
        if isinstance(q, (ca.SX, ca.MX)):
            return self._fk_fun(q)
        return self._chain(np.asarray(q, dtype=float))[0]

    def chain_points(self, q: Any) -> np.ndarray:
        """Mount origin, each joint origin and the toe, body frame [m]: (..., n + 2, 3), numpy.

        The same chain as :meth:`fk` (for drawing a leg as links); not for CasADi symbols.
        """
        q = np.asarray(q, dtype=float)
        t, rmat = self._mount
        pos = np.broadcast_to(t, q.shape[:-1] + (3,)).copy()
        rot = np.broadcast_to(rmat, q.shape[:-1] + (3, 3)).copy()
        points = [pos]
        for k, (joint, (xyz, rfix)) in enumerate(zip(self.leg.joints, self._fixed)):
            pos = pos + _NumpyOps.matvec(rot, xyz)
            rot = rot @ rfix
            points.append(pos)
            rot = rot @ _axis_matrix(_NumpyOps, joint.axis, q[..., k])
        points.append(pos + _NumpyOps.matvec(rot, np.asarray(self.leg.toe, dtype=float)))
        return np.stack(points, axis=-2)

    def jacobian(self, q: Any) -> Any:
        """d toe / d q in the body frame; numpy (..., n) -> (..., 3, n), or CasADi 3xn."""
        if isinstance(q, (ca.SX, ca.MX)):
            return self._jac_fun(q)
        return self._chain(np.asarray(q, dtype=float))[1]

    def within_limits(self, q: np.ndarray, tol: float = 1e-9) -> bool:
        q = np.asarray(q, dtype=float)
        return bool(np.all(q >= self.lower - tol) and np.all(q <= self.upper + tol))

    def ik(self, target_body: Sequence[float], seeds: Sequence[Sequence[float]] | None = None,
           tol: float = 1e-6, max_iter: int = 100) -> np.ndarray:
        """Joint angles [rad] within limits that put the toe at ``target_body`` [m, body frame].

        Damped least squares from several seeds, clamped to the joint limits. Raises
        :class:`KinematicsError` with the closest distance reached when no seed converges.
        """
        target = np.asarray(target_body, dtype=float)
        mid = 0.5 * (self.lower + self.upper)
        candidates = [np.asarray(s, dtype=float) for s in (seeds or [])]
        candidates += [np.clip(np.zeros(self.n), self.lower, self.upper), mid]
        rng = np.random.default_rng(0)
        candidates += [rng.uniform(self.lower, self.upper) for _ in range(6)]
        best_err, best_q = np.inf, None
        for q in candidates:
            q = np.clip(q, self.lower, self.upper)
            lam = 1e-3
            for _ in range(max_iter):
                p, jac = self._chain(q)
                e = target - p
                err = float(np.linalg.norm(e))
                if err < tol:
                    break
                step = np.linalg.solve(jac.T @ jac + lam * np.eye(self.n), jac.T @ e)
                q_new = np.clip(q + step, self.lower, self.upper)
                if np.linalg.norm(target - self._chain(q_new)[0]) < err:
                    q, lam = q_new, max(lam / 3, 1e-9)
                else:
                    lam *= 10
                    if lam > 1e6:
                        break
            err = float(np.linalg.norm(target - self._chain(q)[0]))
            if err < best_err:
                best_err, best_q = err, q
            if err < tol:
                return q
        raise KinematicsError(
            f"leg {self.leg.name}: target {np.round(target, 4).tolist()} m (body frame) is out of reach "
            f"within the joint limits; the closest toe position found is {best_err * 1000:.1f} mm away"
            + (f" at q = {np.round(best_q, 3).tolist()} rad" if best_q is not None else "")
        )


def toe_world(com_world: Any, rpy: Any, com_body: Sequence[float], toe_body: Any) -> Any:
    """World position of a body-frame point: com + R(rpy)·(p_body - com_b)."""
    ops = _ops_for(rpy)
    rot = rpy_to_matrix(rpy)
    return com_world + ops.matvec(rot, toe_body - ops.const_vec(com_body))


class RobotKinematics:
    """Kinematics of every leg of a robot (built once, reused)."""

    def __init__(self, robot: Robot):
        self.robot = robot
        self.legs = {leg.name: LegKinematics(leg) for leg in robot.legs}

    def __getitem__(self, leg_name: str) -> LegKinematics:
        return self.legs[leg_name]

    def ik_world(self, leg_name: str, com_world: Sequence[float], rpy: Sequence[float],
                 p_world: Sequence[float], seeds: Sequence[Sequence[float]] | None = None) -> np.ndarray:
        """Joint angles that put ``leg_name``'s toe at a world point, for a given body pose."""
        rot = rpy_to_matrix(np.asarray(rpy, dtype=float))
        p_body = rot.T @ (np.asarray(p_world, dtype=float) - np.asarray(com_world, dtype=float)) + np.asarray(self.robot.com)
        return self.legs[leg_name].ik(p_body, seeds=seeds)

    def fk_world(self, leg_name: str, com_world: Sequence[float], rpy: Sequence[float], q: Sequence[float]) -> np.ndarray:
        toe_b = self.legs[leg_name].fk(np.asarray(q, dtype=float))
        return toe_world(np.asarray(com_world, dtype=float), np.asarray(rpy, dtype=float), self.robot.com, toe_b)

    def jacobian_world(self, leg_name: str, rpy: Sequence[float], q: Sequence[float]) -> np.ndarray:
        """d toe_world / d q (body pose fixed): R(rpy) · J_body(q)."""
        return rpy_to_matrix(np.asarray(rpy, dtype=float)) @ self.legs[leg_name].jacobian(np.asarray(q, dtype=float))
