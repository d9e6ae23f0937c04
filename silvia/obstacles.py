"""Obstacle volumes: convex polytopes that no toe and no leg link may pass through.

A scenario lists them under ``obstacles:`` (a brick's volume, an incline's wedge); the plan file
carries them (as vertices) so that ``silvia verify`` rechecks them from the plan alone. Contact
with an obstacle's boundary is allowed (a toe on a brick's top touches its top face); entering its
interior is not. Contact regions are separate: a brick's top is also a bounded surface, listed
under ``surfaces:``, on which a toe may stand.

Geometry (exact, used by the verifier; the planner's smooth form is in ``planner/obstacles.py``):
a polytope is ``{x : A x <= b}`` with unit outward face normals (rows of A). The depth of a point
is ``min_k (b_k - a_k·x)``: positive inside (its distance to the nearest face), negative outside.
A segment's depth is the largest depth of its points (a concave piecewise-linear function of the
segment parameter, maximised exactly over its breakpoints).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Sequence

import numpy as np

from silvia.yamlio import Validator

__all__ = ["LINK_NAMES", "Obstacle", "leg_link_segments", "obstacle_dict", "obstacles_from"]

log = logging.getLogger(__name__)

LINK_NAMES = ("femur", "tibia")  # the leg links checked: hip-pitch joint -> knee, knee -> toe


@dataclass(frozen=True)
class Obstacle:
    """A convex volume, world frame. ``vertices`` (n, 3); faces derived from their convex hull."""

    name: str
    vertices: tuple[tuple[float, float, float], ...]

    @cached_property
    def halfspaces(self) -> tuple[np.ndarray, np.ndarray]:
        """(A, b): A (k, 3) unit outward face normals, b (k,); inside iff A x <= b (computed once:
        the executor's checks ask for it at every sampled phase)."""
        return _hull_halfspaces(np.asarray(self.vertices, dtype=float))

    def depth(self, p: Any) -> np.ndarray:
        """Penetration depth of point(s) p (..., 3) [m]: > 0 inside, <= 0 outside or on the boundary."""
        a, b = self.halfspaces
        return np.min(b - np.asarray(p, dtype=float) @ a.T, axis=-1)

    def separation(self, p: Any) -> np.ndarray:
        """max_k (a_k·p - b_k) per point: > 0 outside (a lower bound on the distance), -depth inside."""
        return -self.depth(p)

    def segment_depth(self, p0: Any, p1: Any) -> float:
        """Largest penetration depth of the points of the segment p0-p1 [m] (exact)."""
        a, b = self.halfspaces
        p0, p1 = np.asarray(p0, dtype=float), np.asarray(p1, dtype=float)
        c = b - a @ p0  # depth_k(t) = c_k + d_k t, t in [0, 1]
        d = -(a @ (p1 - p0))
        ts = [0.0, 1.0]
        for i in range(len(c)):
            for k in range(i + 1, len(c)):
                if abs(d[i] - d[k]) > 1e-15:
                    t = (c[k] - c[i]) / (d[i] - d[k])
                    if 0.0 < t < 1.0:
                        ts.append(float(t))
        return float(max(np.min(c + d * t) for t in ts))

    def segment_depths(self, p0: Any, p1: Any) -> np.ndarray:
        """:meth:`segment_depth` of many segments at once: p0, p1 (..., 3) -> (...,) [m] (exact).

        For checking sampled motions (a leg link at every sample of a trajectory) without a Python
        loop per segment: every pairwise breakpoint, clipped to [0, 1], is a candidate.
        """
        a, b = self.halfspaces
        p0, p1 = np.asarray(p0, dtype=float), np.asarray(p1, dtype=float)
        c = b - p0 @ a.T  # (..., k)
        d = -((p1 - p0) @ a.T)
        i, k = np.triu_indices(c.shape[-1], 1)
        den = d[..., i] - d[..., k]
        ok = np.abs(den) > 1e-15
        t = np.clip(np.where(ok, (c[..., k] - c[..., i]) / np.where(ok, den, 1.0), 0.0), 0.0, 1.0)
        ends = np.broadcast_to(np.array([0.0, 1.0]), t.shape[:-1] + (2,))
        ts = np.concatenate([ends, t], axis=-1)  # (..., m)
        return np.max(np.min(c[..., None, :] + d[..., None, :] * ts[..., :, None], axis=-1), axis=-1)

    def lower_bound_distance(self, p: Any) -> float:
        """A lower bound on the Euclidean distance of point p from the volume (0 inside)."""
        return float(max(self.separation(p), 0.0))


def _hull_halfspaces(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    from scipy.spatial import ConvexHull

    hull = ConvexHull(v)
    eq = hull.equations  # n·x + off <= 0 inside, n unit
    rows: list[np.ndarray] = []
    for e in eq:  # coplanar triangles of one face: keep one row per plane
        if not any(np.allclose(e, r, atol=1e-9) for r in rows):
            rows.append(e)
    arr = np.array(rows)
    return arr[:, :3], -arr[:, 3]


def obstacle_dict(o: Obstacle) -> dict[str, Any]:
    """The plan file's form of an obstacle: its name and vertices."""
    return {"name": o.name, "vertices": [[round(float(x), 9) for x in vert] for vert in o.vertices]}


def obstacles_from(v: Validator | None) -> tuple[Obstacle, ...]:
    """Validate a list of obstacles (scenario and plan files share this); ``None``: no obstacles.

    Each entry has a ``name`` and exactly one of ``box: {min: [x, y, z], max: [x, y, z]}`` (axis
    aligned), ``prism: {base: [[x, y, z], ...], height: h}`` (a convex polygon in a horizontal
    plane, extruded up by h) or ``vertices: [[x, y, z], ...]`` (their convex hull, >= 4 points not
    in one plane).
    """
    if v is None:
        return ()
    out: list[Obstacle] = []
    names: set[str] = set()
    for k in range(len(v.sequence())):
        o = v.child(k)
        o.reject_unknown(["name", "box", "prism", "vertices"])
        name = o.string("name")
        if name in names:
            raise o.error(f"obstacle name {name!r} is used twice", "name")
        given = [key for key in ("box", "prism", "vertices") if o.has(key)]
        if len(given) != 1:
            raise o.error("give exactly one of box: {min, max}, prism: {base, height} or vertices: [[x, y, z], ...]"
                          + (f" (got {given})" if given else ""))
        if given[0] == "box":
            bv = o.child("box")
            bv.reject_unknown(["min", "max"])
            lo, hi = np.array(bv.vector("min", 3)), np.array(bv.vector("max", 3))
            if np.any(hi - lo <= 1e-6):
                raise bv.error(f"max must exceed min on every axis (min {lo.tolist()}, max {hi.tolist()})", "max")
            verts = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        elif given[0] == "prism":
            pv = o.child("prism")
            pv.reject_unknown(["base", "height"])
            bv = pv.child("base")
            base = np.array([bv.child(i).as_vector(3) for i in range(len(bv.sequence(min_length=3)))])
            if np.ptp(base[:, 2]) > 1e-6:
                raise bv.error("the base polygon must lie in a horizontal plane (all z equal)")
            h = pv.number("height", positive=True)
            verts = np.vstack([base, base + [0.0, 0.0, h]])
        else:
            vv = o.child("vertices")
            verts = np.array([vv.child(i).as_vector(3) for i in range(len(vv.sequence(min_length=4)))])
        try:
            _hull_halfspaces(verts)
        except Exception as e:  # scipy's QhullError: flat or degenerate
            raise o.error(f"the vertices do not span a volume (they lie in one plane or line): {type(e).__name__}",
                          given[0]) from None
        names.add(name)
        out.append(Obstacle(name, tuple((float(x[0]), float(x[1]), float(x[2])) for x in verts)))
    return tuple(out)


def leg_link_segments(chain_world: np.ndarray, joint_names: Sequence[str]) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """The links checked against obstacles, from a leg's chain points in the world frame
    (mount, each joint origin, toe: (n + 2, 3), or batched (..., n + 2, 3) for sampled motions):
    femur (hip-pitch joint to knee) and tibia (knee to toe) of a yaw-pitch-pitch leg; for other
    chains every link after the first joint."""
    pts = np.asarray(chain_world)
    n_pts = pts.shape[-2]
    segs = []
    for k in range(2, n_pts - 1):
        a, b = pts[..., k, :], pts[..., k + 1, :]
        if np.all(np.linalg.norm(b - a, axis=-1) < 1e-9):
            continue
        names = list(joint_names) + ["toe"]
        label = LINK_NAMES[k - 2] if n_pts == 5 and k - 2 < len(LINK_NAMES) else f"{names[k - 1]}-{names[k]}"
        segs.append((label, a, b))
    return segs
