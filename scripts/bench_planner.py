#!/usr/bin/env python3
"""Planner benchmark: this tree against a baseline commit, measured in the same run.

Cases (each timed sample is one call; the table shows medians):
- ``nominal``: the parallel-wall plan as `silvia plan` runs it (every start, parallel processes,
  solver built once beforehand), with the scenario's default settings of each tree;
- ``nominal-ms3``: the same with ``--min-support 3`` (the old path's way to a safe plan);
- ``fixed``: one fixed-sequence solve (the 3-3 tripod, contacts imposed);
- ``rounds-auto``: `silvia plan parallel-wall --rounds auto` (planner.rounds.search_rounds: every M
  from 1 until one has a safe, verified plan, with the selection; the solver is built per M, timed);
- ``scenario:NAME``: the bundled scenario NAME as `silvia plan NAME` searches it (its own settings,
  every start, solver built once beforehand), e.g. ``scenario:wall-to-ground``, ``scenario:ground-walk``,
  ``scenario:tube-to-platform`` (a baseline without the scenario reports an error row);
- ``start-M`` for M = 2, 4 and --max-rounds (or any M named in --cases): one free start,
  in-process; sample r uses start r mod 5 (start 0 interpolates, starts 1..4 guess different
  sequence types), so the median spans starts.

Every ``nominal`` sample pays for the starts' ranked and screened guesses (they are memoised on the
problem; the bench drops them before each sample), as a fresh `silvia plan` does; the solvers are
built once. In ``start-M`` the guesses of all starts are computed with the solvers, before the
samples (the 16 starts of a plan share them; ``nominal`` shows what they cost a plan).
The table has the issue's targets (wall seconds, idle machine) beside the medians.

The baseline (default: the commit before the speed work) is exported with ``git archive`` into a
temporary folder; this tree and the baseline each run in a worker process of their own, and the
workers take turns sample by sample, so a load change on this shared machine hits both alike.
Read the ratio, not the absolute times, and note the load average printed with the table. CPU
seconds (this process and its reaped children) are printed too: they inflate far less than wall
time when other jobs share the cores.

Usage: python scripts/bench_planner.py [--repeats 5] [--max-rounds 8] [--baseline REV | --no-baseline]
       (--baseline fb66722: main after the safety half of issue 7, before the screened guesses)
       [--cases nominal,fixed,start-2,...]
       (``--cases scenarios`` stands for ``scenario:NAME`` of every bundled scenario, with
       --no-baseline: the table issue 10 asks for, each scenario planned as `silvia plan NAME` does)
Steps cases (issue 10, not in the default set; run with --no-baseline, older trees lack the
scenarios): steps-3122, steps-equal-333, incline-333 (one imposed stepping-sequence solve), steps-plan and
incline-plan (the free multi-start plan of parallel-wall-steps, M = 4, and parallel-wall-incline),
steps-equal-plan (the free plan of parallel-wall-steps-equal-friction, M = 3).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
BASELINE = "f6d6f08"  # main before the speed work of issue 7 (fb66722: main after its first part)
TARGETS = {"nominal": 1.0, "fixed": 0.030, "start-2": 0.1, "start-8": 1.0}  # issue 7, wall seconds
TRIPOD = [["LF", "LR", "RM"], ["LM", "RF", "RR"]]


# -- worker: runs inside one tree (its PYTHONPATH), answers one sample per request ----------------
class Worker:
    def __init__(self) -> None:
        from silvia.scenario import load_scenario

        self.sc = load_scenario("parallel-wall")
        self.problems: dict[Any, Any] = {}

    def problem(self, key: Any, sc: Any) -> tuple[Any, float]:
        from planner.problem import build_problem

        if key not in self.problems:
            t0, c0 = time.perf_counter(), _cpu()
            pr = build_problem(sc)
            (pr.prepare if hasattr(pr, "prepare") else pr.solver)()  # every solver kind, outside the samples
            try:  # the starts' ranked (and screened) guesses, shared by the starts of a plan
                from planner.guess import start_move_rounds
            except ImportError:  # an old tree without them
                pass
            else:
                for k in range(1, sc.planner.starts):
                    start_move_rounds(pr, sc.planner, k)
            self.problems[key] = (pr, time.perf_counter() - t0)
        return self.problems[key]

    def sample(self, case: str, r: int) -> dict[str, Any]:
        from planner.fixed import solve_fixed_sequence
        from planner.solve import plan_transition, solve_start

        if case in ("nominal", "nominal-ms3"):
            sc = self.sc if case == "nominal" else self.sc.with_settings(min_support_legs=3)
            pr, build = self.problem(case, sc)
            _forget_guesses(pr)
            t0, c0 = time.perf_counter(), _cpu()
            res = plan_transition(sc, problem=pr, diagnose=False)
            dt, cpu = time.perf_counter() - t0, _cpu() - c0
            ok = sum(s.success for s in res.starts)
            names = sorted({c.sequence.name for c in res.candidates})
            return {"t": dt, "cpu": cpu, "build": build, "iters": sum(s.iterations for s in res.starts),
                    "info": f"{ok}/{len(res.starts)} conv, {len(res.candidates)} distinct ({' '.join(names)}), "
                            f"best {res.best.sequence.name if res.best else '-'}"}
        if case.startswith("scenario:"):
            from silvia.scenario import load_scenario

            sc = load_scenario(case.split(":", 1)[1])
            pr, build = self.problem(case, sc)
            _forget_guesses(pr)
            t0, c0 = time.perf_counter(), _cpu()
            res = plan_transition(sc, problem=pr, diagnose=False)
            ok = sum(s.success for s in res.starts)
            return {"t": time.perf_counter() - t0, "cpu": _cpu() - c0, "build": build,
                    "iters": sum(s.iterations for s in res.starts),
                    "info": f"{ok}/{len(res.starts)} conv, best {res.best.sequence.name if res.best else '-'}"}
        if case == "fixed":
            pr, build = self.problem("nominal", self.sc)
            t0, c0 = time.perf_counter(), _cpu()
            res = solve_fixed_sequence(pr, self.sc.planner, TRIPOD)
            return {"t": time.perf_counter() - t0, "cpu": _cpu() - c0, "build": build, "iters": res.iterations,
                    "info": "ok" if res.success else res.status}
        if case == "rounds-auto":
            from planner.rounds import search_rounds

            t0, c0 = time.perf_counter(), _cpu()
            s = search_rounds(self.sc, workers=None)
            return {"t": time.perf_counter() - t0, "cpu": _cpu() - c0, "build": 0.0,
                    "iters": sum(x.iterations for x in s.tried),
                    "info": f"M = {s.chosen}: " + ", ".join(f"{x.rounds} {x.outcome}" for x in s.tried)}
        if case in STEPS_CASES:  # the bundled steps/incline scenarios (issue 10): absent from older trees
            return _steps_sample(self, case)
        if case.startswith("start-"):
            m = int(case.split("-")[1])
            sc = self.sc.with_settings(rounds=m)
            pr, build = self.problem(("rounds", m), sc)
            k = r % 5
            t0, c0 = time.perf_counter(), _cpu()
            res = solve_start(pr, sc.planner, k)
            return {"t": time.perf_counter() - t0, "cpu": _cpu() - c0, "build": build, "iters": res.iterations,
                    "info": f"start {k}: {'ok' if res.success else res.status}", "ok": bool(res.success)}
        raise ValueError(case)


STEPS_CASES = {  # case: (scenario, rounds, imposed sequence or None for the free multi-start plan)
    "steps-3122": ("parallel-wall-steps", 4, [["LF", "LR", "RM"], ["LM"], ["RF", "RR"], ["LF", "LR"]]),
    "steps-equal-333": ("parallel-wall-steps-equal-friction", 3, [["LF", "LR", "RM"], ["LM", "RF", "RR"], ["LF", "LR", "RM"]]),
    "steps-plan": ("parallel-wall-steps", 4, None),
    "steps-equal-plan": ("parallel-wall-steps-equal-friction", 3, None),
    "incline-plan": ("parallel-wall-incline", 3, None),
    "incline-333": ("parallel-wall-incline", 3, [["LF", "LR", "RM"], ["LM", "RF", "RR"], ["LF", "LR", "RM"]]),
}


def _steps_sample(w: "Worker", case: str) -> dict[str, Any]:
    """One imposed stepping-sequence solve (planner.stepped), or one free plan, of a steps case."""
    from planner.solve import plan_transition
    from planner.stepped import solve_stepping_sequence
    from silvia.scenario import load_scenario

    name, rounds, seq = STEPS_CASES[case]
    sc = load_scenario(name).with_settings(rounds=rounds)
    pr, build = w.problem(case, sc)
    t0, c0 = time.perf_counter(), _cpu()
    if seq is not None:
        res = solve_stepping_sequence(pr, sc.planner, seq)
        return {"t": time.perf_counter() - t0, "cpu": _cpu() - c0, "build": build, "iters": res.iterations,
                "info": "ok" if res.success else res.status}
    _forget_guesses(pr)  # the stepping-stone sequences are ranked anew, as in a fresh `silvia plan`
    out = plan_transition(sc, problem=pr, diagnose=False)
    ok = sum(s.success for s in out.starts)
    return {"t": time.perf_counter() - t0, "cpu": _cpu() - c0, "build": build, "iters": sum(s.iterations for s in out.starts),
            "info": f"{ok}/{len(out.starts)} conv, best {out.best.sequence.name if out.best else '-'}"}


def _forget_guesses(problem: Any) -> None:
    """Drop the ranked (and screened) guesses a problem memoises, so that every timed sample pays
    for them as a fresh `silvia plan` does (the solvers stay built)."""
    memo = getattr(problem, "memo", None)
    if isinstance(memo, dict):
        for key in [k for k in memo if k != "screen_constants"]:
            del memo[key]


def _cpu() -> float:
    """CPU seconds of this process and of its reaped children (the parallel starts)."""
    a, b = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return a.ru_utime + a.ru_stime + b.ru_utime + b.ru_stime


def worker_main() -> int:
    w = Worker()
    print(json.dumps({"ready": True}), flush=True)
    for line in sys.stdin:
        case, r = line.split()
        try:
            out = w.sample(case, int(r))
        except Exception as exc:  # report, keep serving: one broken case must not lose the table
            out = {"t": float("nan"), "cpu": float("nan"), "iters": 0, "info": f"error: {type(exc).__name__}: {exc}"}
        print(json.dumps(out), flush=True)
    return 0


# -- driver ---------------------------------------------------------------------------------------
class Remote:
    def __init__(self, name: str, tree: Path):
        env = dict(os.environ, PYTHONPATH=str(tree))
        self.name = name
        self.proc = subprocess.Popen([sys.executable, str(Path(__file__).resolve()), "--worker"], cwd=str(tree),
                                     env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        json.loads(self.proc.stdout.readline())

    def ask(self, case: str, r: int) -> dict[str, Any]:
        self.proc.stdin.write(f"{case} {r}\n")
        self.proc.stdin.flush()
        return json.loads(self.proc.stdout.readline())

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait(timeout=60)


def export_tree(rev: str, dest: Path) -> Path:
    tar = dest / "baseline.tar"
    subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", "-o", str(tar), rev], check=True)
    with tarfile.open(tar) as tf:
        tf.extractall(dest / "tree")
    return dest / "tree"


def expand_case_groups(cases: list[str]) -> list[str]:
    """``scenarios`` becomes ``scenario:NAME`` for every bundled scenario of this tree."""
    from silvia.scenario import bundled_scenarios

    out: list[str] = []
    for case in cases:
        if case == "scenarios":
            out.extend(f"scenario:{name}" for name in bundled_scenarios())
        else:
            out.append(case)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--max-rounds", type=int, default=8)
    ap.add_argument("--baseline", default=BASELINE, help=f"git revision of the old path (default {BASELINE})")
    ap.add_argument("--no-baseline", action="store_true", help="measure this tree only")
    ap.add_argument("--cases", default=None, help="comma-separated subset (default: nominal, fixed, start-2..max)")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        return worker_main()
    cases = (args.cases.split(",") if args.cases else
             ["nominal", "fixed"] + [f"start-{m}" for m in sorted({2, min(4, args.max_rounds), args.max_rounds})])
    cases = expand_case_groups(cases)
    with tempfile.TemporaryDirectory() as tmp:
        remotes = [Remote("new", ROOT)]
        if not args.no_baseline:
            remotes.insert(0, Remote(f"old ({args.baseline})", export_tree(args.baseline, Path(tmp))))
        load0 = os.getloadavg()
        rows = []
        for case in cases:
            samples: dict[str, list[dict[str, Any]]] = {rm.name: [] for rm in remotes}
            for r in range(args.repeats):
                for rm in remotes:  # take turns: both trees see the same load
                    samples[rm.name].append(rm.ask(case, r))
            rows.append((case, samples))
            line = [f"{case:<12}"]
            for rm in remotes:
                s = samples[rm.name]
                line.append(f"{rm.name}: {statistics.median(x['t'] for x in s):.3f} s")
            print("  ".join(line), flush=True)
        load1 = os.getloadavg()
        for rm in remotes:
            rm.close()

    print(f"\nload average (1 min) at start {load0[0]:.2f}, at end {load1[0]:.2f}; {os.cpu_count()} cores; "
          f"medians of {args.repeats}")
    names = [rm.name for rm in remotes]
    hdr = "| case | " + " | ".join(f"{n}: wall s, cpu s (iters)" for n in names) + " | target wall s |"
    hdr += " ratio old/new, wall | cpu |" if len(names) == 2 else ""
    print(hdr)
    print("|" + "---|" * (hdr.count("|") - 1))
    base = {}
    for case, samples in rows:
        cells, meds, cpus = [], [], []
        for n in names:
            s = samples[n]
            med = statistics.median(x["t"] for x in s)
            cpu = statistics.median(x["cpu"] for x in s)
            meds.append(med)
            cpus.append(cpu)
            it = statistics.median(x["iters"] for x in s)
            fails = [x["info"] for x in s if "error" in x["info"] or x.get("ok") is False]
            cells.append(f"{med:.3f}, {cpu:.3f} ({it:.0f})" + (f" [{len(fails)} not ok]" if fails else ""))
        if case.startswith("start-"):
            base.setdefault("m2", meds)
            base.setdefault("m2cpu", cpus)
        target = f" {TARGETS[case]:g} |" if case in TARGETS else " - |"
        ratio = f" {meds[0] / meds[1]:.1f}x | {cpus[0] / cpus[1]:.1f}x |" if len(meds) == 2 else ""
        print(f"| {case} | " + " | ".join(cells) + " |" + target + ratio)
    print("\nper-sample detail (first tree, then second):")
    for case, samples in rows:
        for n in names:
            print(f"  {case:<12} {n:<16} " + "; ".join(f"{x['t']:.3f}s/{x['cpu']:.3f}cpu {x['info']}" for x in samples[n]))
    if "m2" in base:
        print("\ngrowth with M (one start, t(M)/t(M=2) wall and cpu; linear would be M/2):")
        for case, samples in rows:
            if case.startswith("start-"):
                m = int(case.split("-")[1])
                g = [statistics.median(x["t"] for x in samples[n]) / base["m2"][k] for k, n in enumerate(names)]
                c = [statistics.median(x["cpu"] for x in samples[n]) / base["m2cpu"][k] for k, n in enumerate(names)]
                print(f"  M = {m}: " + ", ".join(f"{n} {v:.2f} / {w:.2f}" for n, v, w in zip(names, g, c))
                      + f"  (M/2 = {m / 2:.1f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
