#!/usr/bin/env python3
"""The stance toes' friction use while a placed toe waits for the next round (lockstep emulation).

Runs a plan as ``silvia run PLAN --emulate --lockstep --yes`` does, in-process, and records the body
state every tick with the trajectory phase that produced it. For each round, the window is from the
end of its ``place`` phase to the start of the next round's ``transfer`` (after the last round: to
the ``spread``): the state the robot holds while the operator confirms the next round. Prints per
round and loaded leg the worst |f_t| / (mu f_n) over the window (loaded: pressed on by at least the
sim's release_force_n, 1 N), the plan's own use in that round, and the placed toes' normal force.

    PYTHONPATH=. .venv/bin/python scripts/sim_press.py PLAN.yaml [SCENARIO[:"SEQUENCE"] ...]

A scenario name instead of a file plans it first (``silvia plan SCENARIO [--sequence ...]``).
The plan's limit is 1/S_mu of mu (0.91 at S_mu = 1.1).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from silvia.cli import main as cli_main  # noqa: E402
from silvia.commands.run_cmd import ScriptedOperator, execute_transition, open_emulated_session, prepare  # noqa: E402
from silvia.execution.eventlog import EventLog  # noqa: E402
from silvia.execution.executor import Executor  # noqa: E402
from silvia.plan import load_plan  # noqa: E402

SWING = ("transfer", "lift", "carry", "place")


class _Tap:
    """A trajectory that remembers the phase of the last sample sent."""

    def __init__(self, inner, last: list) -> None:
        self.inner, self.last = inner, last
        self.duration_s, self.phases = inner.duration_s, inner.phases

    def sample(self, t: float):
        s = self.inner.sample(t)
        self.last[:] = [s.phase, s.phase_progress]
        return s

    def reverse(self, until_t: float):
        return _Tap(self.inner.reverse(until_t), self.last)

    def resume(self, from_t: float):
        return _Tap(self.inner.resume(from_t), self.last)


def _use(plan, st, leg: str) -> float | None:
    name = st.surfaces.get(leg)
    if st.modes.get(leg) == "swing" or name is None:
        return None
    srf = plan.surface(name)
    f = np.asarray(st.forces[leg], dtype=float)
    n = np.asarray(srf.normal, dtype=float)
    fn = float(f @ n)
    if fn < 1.0:
        return None
    return float(np.linalg.norm(f - fn * n)) / (srf.mu * fn)


def _planned_use(plan, j: int, leg: str) -> float | None:
    lr = plan.rounds[j].legs[leg]
    if lr.state != "stance" or lr.surface is None:
        return None
    srf = plan.surface(lr.surface)
    n = np.asarray(srf.normal, dtype=float)
    fn = float(lr.f @ n)
    return None if fn < 1e-6 else float(np.linalg.norm(lr.f - fn * n)) / (srf.mu * fn)


def measure(plan, workdir: Path) -> tuple[int, list[tuple[str, str, float, object]]]:
    """Run ``plan``; returns (exit code, [(motion label, phase, phase progress, body state)] per tick)."""
    prep = prepare(plan)
    last: list = ["", 0.0]
    prep.trajectories = [_Tap(t, last) for t in prep.trajectories]
    prep.spread = _Tap(prep.spread, last) if prep.spread is not None else None
    session = open_emulated_session(plan, prep.servo_map, lockstep=True)
    ticks: list = []
    log = EventLog(workdir / "run.jsonl")
    try:
        ex: Executor

        def on_tick(k, t):
            if k > 0:
                ticks.append((ex.current_label, last[0], last[1], session.body_state()))

        def on_end(out):
            ticks.append((out.label, last[0], last[1], session.body_state()))

        ex = Executor(session.joint_bus, prep.config, session.clock,
                      torque_limit_nm=plan.parameters.tau_max / plan.parameters.s_tau, log=log, rate_hz=prep.rate_hz,
                      telemetry_every=prep.telemetry_every, on_tick=on_tick, on_motion_end=on_end)
        result = execute_transition(prep, session, ex, ScriptedOperator())
    finally:
        log.close()
        session.close()
    return result.exit_code, ticks


def report(spec: str, plan, rc: int, ticks) -> None:
    legs = plan.robot.leg_names
    print(f"\n== {spec} ({plan.sequence}, S_mu {plan.parameters.s_mu:g}: limit {1 / plan.parameters.s_mu:.2f} of mu): "
          f"exit {rc}")
    print("  round  leg  planned  swing  after place  ticks  placed f_n [N]")
    print("  (use of mu: the plan's; the worst in the sim during lift/carry/place; the worst from the place's end to\n"
          "   the next transfer; placed toes: their normal force at the round's end)")
    m = len(plan.rounds) - 1
    overall = 0.0
    for j in range(1, m + 1):
        label, nxt = f"round {j}", (f"round {j + 1}" if j < m else "spread")
        window, on, seen_place = [], False, False
        swing = [st for lab, ph, prog, st in ticks if lab == label and ph in ("lift", "carry", "place") and prog < 1.0]
        end = next((st for lab, ph, prog, st in reversed(ticks) if lab == label), None)
        for lab, ph, prog, st in ticks:
            if lab == label:
                if ph == "place":
                    seen_place, on = True, prog >= 1.0
                else:
                    on = seen_place          # a phase after the place (the press)
            elif lab == nxt:
                if ph in ("transfer", "spread"):
                    break
            elif on:
                continue
            if on and lab in (label, nxt):
                window.append(st)
        if not window:
            continue
        placed = [leg for leg in legs if plan.rounds[j].legs[leg].state == "swing"
                  and np.linalg.norm(plan.rounds[j].legs[leg].p - plan.rounds[j - 1].legs[leg].p) > 1e-4]
        for leg in legs:
            uses = [u for u in (_use(plan, st, leg) for st in window) if u is not None]
            if not uses:
                continue
            pu = _planned_use(plan, j, leg)
            during = [u for u in (_use(plan, st, leg) for st in swing) if u is not None]
            fn = ""
            if leg in placed:
                srf = plan.surface(end.surfaces[leg]) if end.surfaces.get(leg) else None
                fn = "" if srf is None else f"{float(np.asarray(end.forces[leg]) @ srf.normal):.2f}"
            else:
                overall = max(overall, max(uses))
            print(f"  {j:5d}  {leg:3s}  {'-' if pu is None else format(pu, '.3f'):>7}  "
                  f"{format(max(during), '.3f') if during else '-':>6}  {max(uses):10.3f}  {len(window):5d}  {fn:>9}")
    print(f"  worst stance-toe use over all rounds: {overall:.3f} of mu")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("plans", nargs="+")
    args = ap.parse_args()
    for spec in args.plans:
        path = Path(spec)
        tmp = Path(tempfile.mkdtemp())
        if not path.exists():
            name, _, seq = spec.partition(":")
            path = tmp / f"{name}.yaml"
            extra = ["--sequence", seq] if seq else []
            assert cli_main(["plan", name, *extra, "-o", str(path), "--quiet"]) == 0
        plan = load_plan(path)
        rc, ticks = measure(plan, tmp)
        report(spec, plan, rc, ticks)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
