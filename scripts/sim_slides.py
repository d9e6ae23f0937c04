#!/usr/bin/env python3
"""Where and how far the body's toes slide while a plan executes (lockstep emulation).

Runs ``silvia run PLAN --emulate --lockstep --yes`` in-process with the body's solver watched:
after every solve of every physics step, each stance toe's slide in that solve and the normal
force it ended with. Prints per leg the slide made pressed on by >= release_force_n (what the
slip-fall limit counts), the slide made lighter (a toe being lifted, moving with its leg), the
largest one-step slide, the worst |f_t|/(mu f_n) of a loaded toe, and the solver's iterations.

    PYTHONPATH=. .venv/bin/python scripts/sim_slides.py PLAN.yaml [PLAN.yaml ...]

A scenario name instead of a file plans it first (``silvia plan SCENARIO [--sequence ...]``):
``wall-to-ground:"LF RM RR / LM LR RF"``.
"""

from __future__ import annotations

import argparse
import logging
import sys
import tempfile
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from silvia.cli import main as cli_main  # noqa: E402
from silvia.sim import body as body_mod  # noqa: E402


class _Count(logging.Handler):
    def __init__(self, stats: dict) -> None:
        super().__init__(logging.DEBUG)
        self.stats = stats

    def emit(self, record: logging.LogRecord) -> None:
        msg = record.getMessage()
        if "accepted near its equilibrium" in msg:
            self.stats["near"] += 1
        elif "slide entries" in msg:
            self.stats["capped"] += 1


def watch() -> dict:
    stats: dict = {"near": 0, "capped": 0, "loaded": defaultdict(float), "light": defaultdict(float), "step_max": defaultdict(float),
                   "ratio": defaultdict(float), "iters": [], "fall": None}
    orig = body_mod.RobotBody._solve

    def solve(self, **kw):
        before = {leg: c.anchor.copy() for leg, c in self.contacts.items()}
        ok = orig(self, **kw)
        self_forces = self._last_forces
        for leg, c in self.contacts.items():
            if leg not in before or leg not in self_forces:
                continue
            d = float(np.linalg.norm(c.anchor - before[leg]))
            n = np.asarray(c.surface.normal, dtype=float)
            f = self_forces[leg]
            fn = float(f @ n)
            ft = float(np.linalg.norm(f - fn * n))
            key = "loaded" if fn >= self.settings.release_force_n else "light"
            stats[key][leg] += d
            stats["step_max"][leg] = max(stats["step_max"][leg], d)
            if fn >= self.settings.release_force_n:
                stats["ratio"][leg] = max(stats["ratio"][leg], ft / (c.surface.mu * fn))
        stats["iters"].append(self.iterations)
        if self.fall is not None:
            stats["fall"] = str(self.fall)
        return ok

    body_mod.RobotBody._solve = solve
    return stats


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("plans", nargs="+")
    args = ap.parse_args()
    orig = body_mod.RobotBody._solve
    for spec in args.plans:
        path = Path(spec)
        if not path.exists():
            name, _, seq = spec.partition(":")
            path = Path(tempfile.mkdtemp()) / f"{name}.yaml"
            extra = ["--sequence", seq] if seq else []
            assert cli_main(["plan", name, *extra, "-o", str(path), "--quiet"]) == 0
        stats = watch()
        handler = _Count(stats)
        body_log = logging.getLogger("silvia.sim.body")
        body_log.addHandler(handler)
        body_log.setLevel(logging.DEBUG)
        rc = cli_main(["run", str(path), "--emulate", "--lockstep", "--yes"])
        body_mod.RobotBody._solve = orig
        body_log.removeHandler(handler)
        it = np.array(stats["iters"])
        print(f"\n== {spec}: exit {rc}; fall: {stats['fall']}; solves {len(it)}, iterations median "
              f"{np.median(it):.0f} p99 {np.percentile(it, 99):.0f} max {it.max()}; accepted near equilibrium "
              f"{stats['near']}, slide-entry cap reached {stats['capped']}")
        print("  leg  slid loaded [mm]  slid light [mm]  max one solve [mm]  max |f_t|/(mu f_n) loaded")
        for leg in sorted(set(stats["loaded"]) | set(stats["light"])):
            print(f"  {leg}   {stats['loaded'][leg] * 1e3:14.2f}  {stats['light'][leg] * 1e3:15.2f}  "
                  f"{stats['step_max'][leg] * 1e3:18.2f}  {stats['ratio'][leg]:10.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
