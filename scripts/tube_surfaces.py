"""Print the ``surfaces:`` block of a tube-to-platform scenario (silvia-scenario/1).

The tube wall is a ring of N flat facets (a regular N-gon of inner apothem R, each facet its own
bounded surface with its inward normal); the platform around the rim is four rectangles in the plane z = 0
(left, right, front, back of the hole, from the rim's outer edge to ``outer``). Every
patch is convex, as the Surface model requires. Used to write silvia/scenarios/tube-to-platform.yaml:

    PYTHONPATH=. python scripts/tube_surfaces.py --radius 0.50 --sides 12 --rim 0.03 --outer 1.0 --depth 0.6 --chamfer 0.005
"""

from __future__ import annotations

import argparse
import math

__all__ = ["tube_surfaces"]


def _v(x: float, y: float, z: float) -> str:
    return f"[{x:.6f}, {y:.6f}, {z:.4f}]"


def tube_surfaces(radius: float, sides: int, rim: float, outer: float, depth: float, mu_wall: float,
                  mu_platform: float, chamfer: float = 0.005) -> list[str]:
    """YAML lines (flow style), walls first. Facet k is centred at angle 360°·k/sides (0 = +x).

    The facets stop ``chamfer`` below the rim (a rounded rim edge): a toe standing on the platform,
    in the plane z = 0 behind the facets' planes, then lies outside every facet's polygon, so
    neither the planner nor the body simulation can take it for a toe pressed into the tube wall.
    """
    if sides % 4:
        raise ValueError("sides must be a multiple of 4 (a facet on each axis bounds the hole's extent)")
    half = math.pi / sides
    lines = []
    for k in range(sides):
        a = 2 * math.pi * k / sides
        c, s = math.cos(a), math.sin(a)
        corner = radius / math.cos(half)
        v = [(corner * math.cos(a + e), corner * math.sin(a + e)) for e in (-half, half)]
        top = -chamfer
        bounds = [_v(v[0][0], v[0][1], -depth), _v(v[1][0], v[1][1], -depth), _v(v[1][0], v[1][1], top),
                  _v(v[0][0], v[0][1], top)]
        lines.append(f"  - {{name: wall_{k:02d}, origin: {_v(radius * c, radius * s, 0.0)}, "
                     f"normal: [{round(-c, 6) + 0.0:.6f}, {round(-s, 6) + 0.0:.6f}, 0.0], mu: {mu_wall},\n"
                     f"     bounds: [{', '.join(bounds)}]}}")
    # the platform: four rectangles around the hole (left, right, front, back). The hole lies within
    # |x|, |y| <= radius + rim (its facets at 0°, 90°, 180°, 270° are the outermost along the axes,
    # which needs sides divisible by 4), so none covers it; the corners next to the rim, between
    # the rectangles' inner edges, are left out (a toe may not stand there: conservative)
    e = radius + rim
    rects = {"platform_left": ((-outer, e), (outer, outer)), "platform_right": ((-outer, -outer), (outer, -e)),
             "platform_front": ((e, -e), (outer, e)), "platform_back": ((-outer, -e), (-e, e))}
    for name, ((x0, y0), (x1, y1)) in rects.items():
        pts = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
        lines.append(f"  - {{name: {name}, origin: [0.0, 0.0, 0.0], normal: [0.0, 0.0, 1.0], mu: {mu_platform},\n"
                     f"     bounds: [{', '.join(_v(x, y, 0.0) for x, y in pts)}]}}")
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--radius", type=float, default=0.50, help="tube inner apothem [m]")
    ap.add_argument("--sides", type=int, default=12)
    ap.add_argument("--rim", type=float, default=0.03, help="wall thickness at the rim [m]")
    ap.add_argument("--outer", type=float, default=1.0, help="platform outer apothem [m]")
    ap.add_argument("--depth", type=float, default=0.6, help="facet height below the rim [m]")
    ap.add_argument("--chamfer", type=float, default=0.005, help="facets stop this far below the rim [m]")
    ap.add_argument("--mu-wall", type=float, default=1.0)
    ap.add_argument("--mu-platform", type=float, default=0.6)
    a = ap.parse_args()
    print("surfaces:")
    print("\n".join(tube_surfaces(a.radius, a.sides, a.rim, a.outer, a.depth, a.mu_wall, a.mu_platform, a.chamfer)))


if __name__ == "__main__":
    main()
