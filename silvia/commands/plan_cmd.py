"""``silvia plan``: solve the transition NLP for a scenario and write a plan file."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from silvia.errors import ConfigError

from silvia.exit_codes import EXIT_OK
from silvia.exit_codes import EXIT_NEGATIVE as EXIT_INFEASIBLE


def _positive(name: str):  # type: ignore[no-untyped-def]
    def parse(text: str) -> float:
        try:
            x = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None
        if not math.isfinite(x) or x <= 0:
            raise argparse.ArgumentTypeError(f"{name} must be a finite number > 0, got {text!r}")
        return x
    return parse


def _count(name: str, lo: int, hi: int):  # type: ignore[no-untyped-def]
    def parse(text: str) -> int:
        try:
            x = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a whole number, got {text!r}") from None
        if not lo <= x <= hi:
            raise argparse.ArgumentTypeError(f"{name} must be between {lo} and {hi}, got {x}")
        return x
    return parse


def add_command(sub: Any) -> None:
    p = sub.add_parser("plan", help="plan a ground-to-wall transition",
                       description="Solve the complementarity transition planner for a scenario. "
                       "Exit 0 solved, 1 infeasible (no plan written), 2 bad input.")
    p.add_argument("scenario", help="a bundled scenario name (e.g. parallel-wall) or a scenario YAML path")
    p.add_argument("--s-mu", type=_positive("--s-mu"), help="friction safety factor S_mu (> 0)")
    p.add_argument("--s-tau", type=_positive("--s-tau"), help="torque safety factor S_tau (> 0)")
    p.add_argument("--rounds", type=_count("--rounds", 1, 20), help="number of rounds M")
    p.add_argument("--no-switchability", action="store_true", help="allow a leg to stay loaded in consecutive rounds")
    p.add_argument("--torque-model", choices=["full", "bound"], help="full: |J(q)^T f| <= tau_max/S_tau; bound: the paper's force bound")
    p.add_argument("--reach-model", choices=["full", "sphere"], help="full: exact kinematics and joint limits; sphere: the paper's reach sphere")
    p.add_argument("--max-jt", type=_positive("--max-jt"), help="max||J^T||_inf [m] for the bound model (overrides the robot's constant)")
    p.add_argument("--min-support", type=_count("--min-support", 0, 6), dest="min_support",
                   help="every round keeps at least K loaded legs (0 = off, the paper's formulation)")
    p.add_argument("--sequence", metavar="'LF LR RM / LM RF RR'",
                   help="impose this contact sequence (legs moving in each round, rounds split by '/'): "
                        "no search, one smooth solve; the number of rounds follows from it")
    p.add_argument("--starts", type=_count("--starts", 1, 256), help="number of initial guesses")
    p.add_argument("--seed", type=_count("--seed", 0, 2**31 - 1), help="seed of the initial guesses")
    p.add_argument("--workers", type=_count("--workers", 1, 64), help="parallel processes (default: CPU count)")
    p.add_argument("-o", "--output", type=Path, help="write the best plan here (YAML, written atomically)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the summary")
    p.set_defaults(func=run)


def _apply_overrides(scenario: Any, args: argparse.Namespace) -> Any:
    changes: dict[str, Any] = {}
    for key, attr in (("s_mu", "s_mu"), ("s_tau", "s_tau"), ("rounds", "rounds"), ("torque_model", "torque_model"),
                      ("reach_model", "reach_model"), ("max_jt", "max_jt_inf"), ("starts", "starts"), ("seed", "seed"),
                      ("min_support", "min_support_legs")):
        val = getattr(args, key)
        if val is not None:
            changes[attr] = val
    if args.no_switchability:
        changes["switchability"] = False
    return scenario.with_settings(**changes) if changes else scenario


def _summary(result: Any, scenario: Any, out: Path | None) -> str:
    s = result.settings
    lines = [
        f"{scenario.name}: {result.status} in {result.solve_time_s:.2f} s "
        f"({s.starts} start{'s' if s.starts > 1 else ''}, {sum(r.success for r in result.starts)} converged; "
        f"build {result.build_time_s:.2f} s)",
        f"  S_mu {s.s_mu:g}, S_tau {s.s_tau:g}, M = {s.rounds}, switchability {'on' if s.switchability else 'off'}, "
        f"torque model {s.torque_model}, reach model {s.reach_model}",
    ]
    if result.status != "solved":
        lines.append(f"  infeasible: {result.diagnosis.message if result.diagnosis else 'no start converged'}")
        statuses = sorted({r.status for r in result.starts})
        lines.append(f"  IPOPT said: {', '.join(statuses)}")
        lines.append("  no plan written")
        return "\n".join(lines)
    best = result.best
    lines.append(f"best: {best.sequence.name}  (cost {best.cost:.5f}, start {best.start}, {best.iterations} iterations)")
    names = list(scenario.robot.leg_names)
    for j, lifted in enumerate(best.sequence.lifted, start=1):
        loaded = best.sequence.loaded[j]
        where = sorted({best.sequence.surfaces[j][names.index(leg)] for leg in loaded})
        flag = "   <- two-support round: tipping risk with point toes" if len(loaded) <= 2 else ""
        lines.append(f"  round {j}: lift {' '.join(lifted) or '-':<16} support {' '.join(loaded)} ({', '.join(where)}){flag}")
    lines.append(f"  max friction use {best.max_friction_use:.2f} of mu/S_mu, max torque use {best.max_torque_use:.2f} "
                 f"of tau_max/S_tau")
    if len(result.candidates) > 1:
        lines.append("alternatives (distinct local minima, best first):")
        for c in result.candidates[1:]:
            lifted = " | ".join(" ".join(x) or "-" for x in c.sequence.lifted)
            tip = "  (two-support round)" if c.sequence.tipping_rounds() else ""
            lines.append(f"  {c.sequence.name:<8} cost {c.cost:.5f}  lifts {lifted}{tip}")
    if out is not None:
        lines.append(f"plan written to {out}")
    return "\n".join(lines)


def _json(result: Any, out: Path | None) -> dict[str, Any]:
    best = result.best
    d: dict[str, Any] = {
        "status": result.status,
        "solve_time_s": result.solve_time_s,
        "build_time_s": result.build_time_s,
        "starts": len(result.starts),
        "converged_starts": sum(r.success for r in result.starts),
        "iterations": [r.iterations for r in result.starts],
    }
    if best is None:
        diag = result.diagnosis
        d.update(sequence=None, lifted=None, cost=None, alternatives=[], max_friction_use=None, max_torque_use=None,
                 infeasible_because=diag.blocking if diag else [], reason=diag.message if diag else "no start converged")
        return d
    d.update(
        sequence=best.sequence.name,
        lifted=[list(x) for x in best.sequence.lifted],
        loaded=[list(x) for x in best.sequence.loaded],
        cost=best.cost,
        max_friction_use=best.max_friction_use,
        max_torque_use=best.max_torque_use,
        tipping_rounds=best.sequence.tipping_rounds(),
        alternatives=[{"sequence": c.sequence.name, "lifted": [list(x) for x in c.sequence.lifted], "cost": c.cost,
                       "max_friction_use": c.max_friction_use, "max_torque_use": c.max_torque_use,
                       "tipping_rounds": c.sequence.tipping_rounds()} for c in result.candidates[1:]],
        plan_file=str(out) if out else None,
    )
    return d


def run(args: argparse.Namespace) -> int:
    from planner.export import plan_from_candidate
    from planner.solve import plan_transition
    from silvia.plan import write_plan
    from silvia.scenario import load_scenario

    out: Path | None = args.output
    if out is not None:  # fail before a long solve, not after it
        folder = out.parent if str(out.parent) else Path(".")
        if not folder.is_dir():
            raise ConfigError(f"output folder {folder} does not exist; create it or choose another -o path")
        if out.is_dir():
            raise ConfigError(f"-o {out} is a folder; give a file name such as {out / 'plan.yaml'}")
    scenario = _apply_overrides(load_scenario(args.scenario), args)
    if args.sequence is not None:
        from planner.fixed import parse_sequence, plan_sequence

        try:
            lifted = parse_sequence(args.sequence, scenario.robot.leg_names)
            if args.rounds is not None and args.rounds != len(lifted):
                raise ValueError(f"--rounds {args.rounds} disagrees with the {len(lifted)} rounds of --sequence; "
                                 "drop --rounds")
            if scenario.planner.switchability and len(lifted) >= 3:
                raise ValueError("a fixed-sequence solve does not enforce switchability when M >= 3; "
                                 "add --no-switchability")
        except ValueError as e:
            raise ConfigError(f"--sequence: {e}") from None
        scenario = scenario.with_settings(rounds=len(lifted))
        result = plan_sequence(scenario, lifted)
    else:
        result = plan_transition(scenario, workers=args.workers)
    rejected = _keep_verified(scenario, result)
    written = None
    if result.status == "solved" and out is not None:
        written = write_plan(plan_from_candidate(scenario, result, result.best), out)
    if args.json:
        d = _json(result, written)
        d["rejected_by_verify"] = [{"sequence": name, "violations": v} for name, v in rejected]
        print(json.dumps(d))
    else:
        text = _summary(result, scenario, written)
        for name, violations in rejected:
            text += (f"\nrejected {name}: it fails exact verification ({len(violations)} violations, first: "
                     f"{violations[0]})")
        print(text)
    sys.stdout.flush()
    return EXIT_OK if result.status == "solved" else EXIT_INFEASIBLE


def _keep_verified(scenario: Any, result: Any) -> list[tuple[str, list[str]]]:
    """Drop candidates that fail :func:`silvia.verify.verify_plan`, so that every plan `silvia plan`
    reports or writes passes `silvia verify`. That happens when the model is not conservative, for
    example the bound model with a --max-jt below the geometry's max||J^T||_inf."""
    from planner.export import plan_from_candidate
    from silvia.verify import verify_plan

    kept, rejected = [], []
    for cand in result.candidates:
        violations = verify_plan(plan_from_candidate(scenario, result, cand))
        if violations:
            rejected.append((cand.sequence.name, [str(v) for v in violations]))
        else:
            kept.append(cand)
    result.candidates = kept
    if not kept and result.status == "solved":
        result.status = "infeasible"
        from planner.diagnose import Diagnosis

        result.diagnosis = Diagnosis([], {}, False, "the planner's solutions all fail exact verification "
                                     "(see 'rejected' below); the planning model is not conservative here")
    return rejected
