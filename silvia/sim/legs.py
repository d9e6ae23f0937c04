"""Forward kinematics, Jacobians and inverse kinematics of all legs at once, in numpy only.

The same chain as :mod:`silvia.kinematics` (T(mount) · Π [T(xyz, rpy) · Rot(axis, q)], toe =
T · toe point; a test checks the two agree), batched over poses and legs so that one call serves
every stance leg of every pose the body solver evaluates. No CasADi: this is on the per-step path.
"""

from __future__ import annotations

import numpy as np

from silvia.robot import Robot

__all__ = ["LegChains", "cross"]


def _rpy(r: float, p: float, y: float) -> np.ndarray:
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b over the last axis (np.cross is slow for small batches)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def _skew(a: np.ndarray) -> np.ndarray:
    x, y, z = a
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


class LegChains:
    """Every leg of a robot as stacked arrays (all legs must have the same number of joints).

    Shapes: ``q`` (..., L, n) with L legs in robot order; toe positions (..., L, 3) and Jacobians
    (..., L, 3, n) in the body frame.
    """

    def __init__(self, robot: Robot):
        counts = {len(leg.joints) for leg in robot.legs}
        if len(counts) != 1:
            raise ValueError(f"the body simulation needs legs with equal joint counts, got {sorted(counts)}")
        self.robot = robot
        self.leg_names = robot.leg_names
        self.n = counts.pop()
        self.mount_t = np.array([leg.mount_xyz for leg in robot.legs], dtype=float)          # (L, 3)
        self.mount_r = np.array([_rpy(*leg.mount_rpy) for leg in robot.legs])                 # (L, 3, 3)
        self.xyz = np.array([[j.xyz for j in leg.joints] for leg in robot.legs], dtype=float)  # (L, n, 3)
        self.fixed_r = np.array([[_rpy(*j.rpy) for j in leg.joints] for leg in robot.legs])   # (L, n, 3, 3)
        self.axis = np.array([[j.axis for j in leg.joints] for leg in robot.legs], dtype=float)
        k = np.array([[_skew(a) for a in legax] for legax in self.axis])                      # (L, n, 3, 3)
        self._k1 = k
        self._k2 = k @ k
        self.toe = np.array([leg.toe for leg in robot.legs], dtype=float)                     # (L, 3)
        self._eye = np.eye(3)
        self._fixed_identity = [bool(np.allclose(self.fixed_r[:, k], np.eye(3), atol=0.0)) for k in range(self.n)]
        self.com_b = np.asarray(robot.com, dtype=float)

    def fk_jac(self, q: np.ndarray, legs: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(toe (..., L', 3), Jacobian (..., L', 3, n)) in the body frame for the legs ``legs``
        (indices, default all) at joint angles ``q`` (..., L', n)."""
        toe, jac, _, _ = self.fk_frames(q, legs)
        return toe, jac

    def fk_frames(self, q: np.ndarray, legs: np.ndarray | None = None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`fk_jac` plus the last link's rotation (..., L', 3, 3) and the joint axes as the
        columns of its angular Jacobian (..., L', 3, n), body frame (a bar toe turns with them)."""
        idx = slice(None) if legs is None else legs
        q = np.asarray(q, dtype=float)
        sq, cq = np.sin(q)[..., None, None], 1.0 - np.cos(q)[..., None, None]
        rot = np.broadcast_to(self.mount_r[idx], q.shape[:-1] + (3, 3))
        pos = np.broadcast_to(self.mount_t[idx], q.shape[:-1] + (3,))
        k1, k2, xyz, fr, ax = self._k1[idx], self._k2[idx], self.xyz[idx], self.fixed_r[idx], self.axis[idx]
        origins, axes = [], []
        for k in range(self.n):
            pos = pos + (rot @ xyz[:, k, :, None])[..., 0]
            if not self._fixed_identity[k]:
                rot = rot @ fr[:, k]
            axes.append((rot @ ax[:, k, :, None])[..., 0])
            origins.append(pos)
            rot = rot @ (self._eye + sq[..., k, :, :] * k1[:, k] + cq[..., k, :, :] * k2[:, k])
        toe = pos + (rot @ self.toe[idx][..., None])[..., 0]
        a = np.stack(axes, axis=-2)                              # (..., L', n, 3)
        d = toe[..., None, :] - np.stack(origins, axis=-2)
        jac = np.swapaxes(cross(a, d), -1, -2)
        return toe, jac, rot, np.swapaxes(a, -1, -2)

    def ik(self, target: np.ndarray, seed: np.ndarray, legs: np.ndarray | None = None, *,
           tol: float = 1e-10, max_iter: int = 20, damping: float = 1e-4
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Joint angles putting each toe at ``target`` (..., L', 3) [m, body frame], by damped
        Newton from ``seed`` (..., L', n). Returns (q, toe, Jacobian, error [m] per leg); joint
        limits are not imposed (the body is physics, the limits are the planner's)."""
        q = np.array(seed, dtype=float)
        lam2 = damping * damping
        eye = np.eye(3)
        for _ in range(max_iter):
            toe, jac = self.fk_jac(q, legs)
            e = target - toe
            err = np.linalg.norm(e, axis=-1)
            if np.all(err < tol):
                return q, toe, jac, err
            jjt = jac @ np.swapaxes(jac, -1, -2) + lam2 * eye
            y = np.linalg.solve(jjt, e[..., None])
            q = q + (np.swapaxes(jac, -1, -2) @ y)[..., 0]
        toe, jac = self.fk_jac(q, legs)
        return q, toe, jac, np.linalg.norm(target - toe, axis=-1)
