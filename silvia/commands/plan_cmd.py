"""``silvia plan``: solve the transition NLP for a scenario and write a plan file."""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
import time
from pathlib import Path
from typing import Any

from silvia.errors import ConfigError

from silvia.commands.args import count, nonnegative_float, positive_float
from silvia.exit_codes import EXIT_OK
from silvia.exit_codes import EXIT_NEGATIVE as EXIT_INFEASIBLE
from silvia.yamlio import cannot_write_into


def add_command(sub: Any) -> None:
    p = sub.add_parser("plan", help="plan a ground-to-wall transition",
                       description="Solve the complementarity transition planner for a scenario. Only plans that "
                       "pass exact verification and keep the robot's support margin in every round are recommended "
                       "and written. Exit 0 solved, 1 no (safe) plan (nothing written), 2 bad input.")
    p.add_argument("scenario", help="a bundled scenario name (e.g. parallel-wall) or a scenario YAML path")
    p.add_argument("--s-mu", type=positive_float("--s-mu"), help="friction safety factor S_mu (> 0)")
    p.add_argument("--s-tau", type=positive_float("--s-tau"), help="torque safety factor S_tau (> 0)")
    p.add_argument("--rounds", type=_rounds_arg, help="number of rounds M (1 to 20), or 'auto': the smallest M "
                   "with a safe, verified plan, tried from 1 up to --max-rounds")
    p.add_argument("--max-rounds", type=count("--max-rounds", 1, 20), dest="max_rounds",
                   help="upper limit of --rounds auto (default: the scenario's planner.max_rounds, else 6)")
    p.add_argument("--no-switchability", action="store_true", help="allow a leg to stay loaded in consecutive rounds")
    p.add_argument("--torque-model", choices=["full", "bound"], help="full: |J(q)^T f| <= tau_max/S_tau; bound: the paper's force bound")
    p.add_argument("--reach-model", choices=["full", "sphere"], help="full: exact kinematics and joint limits; sphere: the paper's reach sphere")
    p.add_argument("--max-jt", type=positive_float("--max-jt"), help="max||J^T||_inf [m] for the bound model (overrides the robot's constant)")
    p.add_argument("--min-support", type=count("--min-support", 0, 6), dest="min_support",
                   help="every round keeps at least K loaded legs (0 = off, the paper's formulation)")
    p.add_argument("--min-margin", type=nonnegative_float("--min-margin"), dest="min_margin",
                   help="least support margin of every round, as a fraction of m·g (default: the robot's "
                        "toe_contact.min_margin; 0 shows and may write every verified plan, flagged)")
    p.add_argument("--sequence", metavar="'LF LR RM / LM RF RR'",
                   help="impose this contact sequence (legs moving in each round, rounds split by '/'): "
                        "no search, one smooth solve; the number of rounds follows from it")
    p.add_argument("--starts", type=count("--starts", 1, 256), help="number of initial guesses")
    p.add_argument("--seed", type=count("--seed", 0, 2**31 - 1), help="seed of the initial guesses")
    p.add_argument("--workers", type=count("--workers", 1, 64), help="parallel processes (default: CPU count)")
    p.add_argument("-o", "--output", type=Path, help="write the recommended plan here (YAML, written atomically)")
    p.add_argument("--force", action="store_true", help="overwrite the -o file if it exists")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the summary")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=run)


def _rounds_arg(text: str) -> int | str:
    """--rounds: a whole number of rounds 1..20, or 'auto'."""
    return "auto" if text.strip().lower() == "auto" else count("--rounds", 1, 20)(text)


_OVERRIDES = (("s_mu", "s_mu"), ("s_tau", "s_tau"), ("torque_model", "torque_model"),
              ("reach_model", "reach_model"), ("max_jt", "max_jt_inf"), ("starts", "starts"), ("seed", "seed"),
              ("min_support", "min_support_legs"), ("min_margin", "min_margin"))


def _apply_overrides(scenario: Any, args: argparse.Namespace) -> Any:
    changes: dict[str, Any] = {}
    for key, attr in _OVERRIDES:
        val = getattr(args, key)
        if val is not None:
            changes[attr] = val
    if args.no_switchability:
        changes["switchability"] = False
    changes.update(_rounds_settings(scenario, args))
    return scenario.with_settings(**changes) if changes else scenario


def _rounds_settings(scenario: Any, args: argparse.Namespace) -> dict[str, Any]:
    """--rounds N | auto and --max-rounds, checked against each other and the scenario file."""
    auto = args.rounds == "auto" or (args.rounds is None and scenario.planner.rounds_auto and args.sequence is None)
    if args.max_rounds is not None and not auto:
        said = f"--rounds {args.rounds}" if args.rounds is not None else f"the scenario says rounds: {scenario.planner.rounds}"
        raise ConfigError(f"--max-rounds is the limit of --rounds auto, but {said}; add --rounds auto or drop --max-rounds")
    if auto and args.sequence is not None:
        raise ConfigError("--sequence fixes the number of rounds; it cannot be combined with rounds: auto "
                          "(give --rounds N, or drop --sequence)")
    if auto:
        limit = args.max_rounds if args.max_rounds is not None else scenario.planner.max_rounds
        return {"rounds_auto": True, "max_rounds": limit, "rounds": limit}
    if args.rounds is not None:
        return {"rounds": args.rounds, "rounds_auto": False}
    return {"rounds_auto": False} if scenario.planner.rounds_auto else {}


def _check_output(out: Path, args: argparse.Namespace, scenario: Any) -> None:
    """Everything about -o that can be wrong is found before the solve, not after it."""
    folder = out.parent if str(out.parent) else Path(".")
    if out.is_dir():
        raise ConfigError(f"-o {out} is a folder; give a file name such as {out / 'plan.yaml'}")
    if not folder.is_dir():
        raise ConfigError(f"output folder {folder} does not exist; create it or choose another -o path")
    if (e := cannot_write_into(folder)) is not None:
        raise ConfigError(f"cannot write into output folder {folder} ({e.strerror}); choose another -o path")
    for what, src in (("the input scenario", scenario.source), ("the robot description", scenario.robot.source)):
        if src and Path(src).is_file() and out.exists() and os.path.samefile(out, src):
            raise ConfigError(f"-o {out} is {what}; a plan never overwrites it (choose another file name)")
    if out.exists() and not args.force:
        raise ConfigError(f"-o {out} exists; add --force to overwrite it, or choose another file name")


class _ProgressLine:
    """Progress of a long solve on stderr: nothing during the first second, then starts done,
    converged and the best cost so far (one line rewritten on a terminal, else a line per second)."""

    def __init__(self, stream: Any = None, delay_s: float = 1.0):
        self.stream = stream if stream is not None else sys.stderr
        self.t0 = time.perf_counter()
        self.delay_s = delay_s
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.last = -1.0
        self.shown = False

    def __call__(self, p: Any) -> None:
        now = time.perf_counter() - self.t0
        final = p.done == p.total
        if now < self.delay_s or (not self.tty and not final and now - self.last < 1.0):
            return
        self.last = now
        best = f", best cost so far {p.best_cost:.5f}" if p.best_cost is not None else ""
        text = f"solving: {p.done}/{p.total} starts done, {p.converged} converged{best} ({now:.1f} s)"
        self.stream.write(("\r" + text + ("\n" if final else "")) if self.tty else text + "\n")
        self.stream.flush()
        self.shown = True

    def close(self) -> None:
        if self.shown and self.tty:
            self.stream.write("\n")
            self.stream.flush()
            self.shown = False


_DIRECTION_WORDS = {"+Fx": "a push along +x", "-Fx": "a push along -x", "+Fy": "a push along +y",
                    "-Fy": "a push along -y", "+Fz": "a lift (push up)", "-Fz": "a push down",
                    "+Mx": "a twist about +x", "-Mx": "a twist about -x", "+My": "a twist about +y",
                    "-My": "a twist about -y", "+Mz": "a twist about +z", "-Mz": "a twist about -z"}


def _lifted_text(lifted: Any) -> str:
    return " / ".join(" ".join(x) or "-" for x in lifted)


def _sequence_command(args: argparse.Namespace, lifted: Any, *, min_margin: float | None) -> str:
    """The command that plans and writes exactly this sequence with the user's other settings."""
    from planner.fixed import base_cycle

    moved = [leg for legs in base_cycle(lifted)[0] for leg in legs]
    if len(moved) != len(set(moved)):
        return ("(a leg moves in two rounds: --sequence imposes one move per leg, or a repeated cycle of such "
                "moves, so this plan is not writable alone)")
    parts = ["silvia", "plan", args.scenario, "--sequence", _lifted_text(lifted)]
    for key, flag in (("s_mu", "--s-mu"), ("s_tau", "--s-tau"), ("torque_model", "--torque-model"),
                      ("reach_model", "--reach-model"), ("max_jt", "--max-jt")):
        val = getattr(args, key)
        if val is not None:
            parts += [flag, f"{val:g}" if isinstance(val, float) else str(val)]
    if args.no_switchability:
        parts.append("--no-switchability")
    if min_margin is not None:
        parts += ["--min-margin", f"{min_margin:g}"]
    parts += ["-o", "PLAN.yaml"]
    return " ".join(shlex.quote(x) for x in parts)


def _round_lines(r: Any, names: list[str]) -> list[str]:
    cand, lines = r.candidate, []
    seq = cand.sequence
    for j in range(len(seq.loaded)):
        loaded = seq.loaded[j]
        where = sorted({seq.surfaces[j][names.index(leg)] for leg in loaded})
        what = "initial stance  " if j == 0 else f"lift {' '.join(seq.lifted[j - 1]) or '-':<11}"
        weak = r.weakest[j]
        why = f", weakest against {_DIRECTION_WORDS.get(weak, weak)}" if weak else ""
        lines.append(f"  round {j}: {what} support {' '.join(loaded):<18} ({', '.join(where)})  "
                     f"margin {r.margins[j]:.3f}{why}")
    return lines


def _summary(result: Any, sel: Any, scenario: Any, out: Path | None, args: argparse.Namespace) -> str:
    s = result.settings
    robot = scenario.robot
    names = list(robot.leg_names)
    lim_src = "the robot's toe_contact.min_margin" if s.min_margin is None else "--min-margin"
    found = len(sel.ranked) + len(sel.below)
    lines = [
        f"{scenario.name}: {found} distinct plan{'s' if found != 1 else ''} verified in {result.solve_time_s:.2f} s "
        f"({s.starts} start{'s' if s.starts > 1 else ''}, {sum(r.success for r in result.starts)} converged; "
        f"build {result.build_time_s:.2f} s)",
        f"  settings: S_mu {s.s_mu:g}, S_tau {s.s_tau:g}, M = {s.rounds} rounds, switchability "
        f"{'on' if s.switchability else 'off'}, torque model {s.torque_model}, reach model {s.reach_model}, "
        f"min support {s.min_support_legs or 'off'}, margin limit {sel.limit:g} ({lim_src})",
    ]
    if sel.status == "infeasible":
        diag = result.diagnosis
        lines.append(f"  infeasible: {diag.message if diag else 'no start converged'}")
        lines.append(f"  IPOPT said: {', '.join(sorted({r.status for r in result.starts}))}")
        lines.append("  no plan written")
        return "\n".join(lines)
    best = sel.best
    if sel.fallback:
        lines.append(f"the search found no plan with margin {sel.limit:g}; sequences with three supports or more per "
                     f"round, tried with their contacts imposed ({sel.fallback_time_s:.2f} s):")
        lines += [f"  {x}" for x in sel.fallback]
    if best is not None:
        c = best.candidate
        lines.append(f"recommended: {c.sequence.name}  (cost {c.cost:.5f}, start {c.start}, {c.iterations} iterations)")
        lines.append(f"  '{c.sequence.name}' counts the legs that move in each round: "
                     + ", then ".join(f"{len(x)} in round {j}" for j, x in enumerate(c.sequence.lifted, 1) if x) + ".")
        lines += _round_lines(best, names)
        for m in best.mirrors:
            lines.append(f"  mirror image (same cost and margins): lift {_lifted_text(m.sequence.lifted)}; write it "
                         f"with: {_sequence_command(args, m.sequence.lifted, min_margin=s.min_margin)}")
        tau = robot.tau_max / s.s_tau
        lines.append(f"  uses {c.max_friction_use:.2f} of the friction limit mu/S_mu and {c.max_torque_use:.2f} of the "
                     f"torque limit tau_max/S_tau = {tau:.1f} N·m (1.00 = at that limit, the safety factor "
                     f"S_tau {s.s_tau:g} still applied: the motors' {robot.tau_max:g} N·m is not reached)")
        if best.min_margin < sel.robot_limit:
            lines.append(f"  WARNING: round {best.weakest_round} has margin {best.min_margin:.3f}, below the robot's "
                         f"{sel.robot_limit:g}: written only because --min-margin {sel.limit:g} asked for it")
    else:
        lines.append(f"no plan keeps a support margin of {sel.limit:g} in every round; none is recommended and "
                     "none written")
    lines.append(f"  margin: the largest push, as a fraction of the weight m·g = {robot.weight:.1f} N along any "
                 f"axis (or twist of m·g·{best.plan.parameters.margin_length if best else _margin_length(robot):.3f} m about any axis), "
                 "that the supporting feet still hold within mu/S_mu and tau_max/S_tau; two supports, or three "
                 "in a line, cannot resist a tip about their line (margin 0)"
                 + (f", unless bar toes ({' '.join(robot.toe_contact.bar_legs())}) hold it: up to (L/2)·f_n each"
                    if robot.toe_contact.bar_legs() else ""))
    if len(sel.ranked) > 1:
        lines.append(f"alternatives that keep margin {sel.limit:g} (best first):")
        for r in sel.ranked[1:]:
            lines.append(f"  {r.candidate.sequence.name:<6} cost {r.candidate.cost:.5f}  lifts "
                         f"{_lifted_text(r.candidate.sequence.lifted):<24} least margin {r.min_margin:.3f} "
                         f"(round {r.weakest_round})" + (f", and {len(r.mirrors)} mirror image" if r.mirrors else ""))
            if r.min_margin < sel.robot_limit:
                lines.append(f"      FLAGGED: round {r.weakest_round} (support {' '.join(r.candidate.sequence.loaded[r.weakest_round])}) "
                             f"is below the robot's margin {sel.robot_limit:g}: tipping risk")
            lines.append(f"      write it: {_sequence_command(args, r.candidate.sequence.lifted, min_margin=s.min_margin)}")
    if sel.below:
        lines.append(f"not recommended, a round below margin {sel.limit:g} (tipping risk):")
        for r in sel.below:
            j = r.weakest_round
            sup = " ".join(r.candidate.sequence.loaded[j])
            lines.append(f"  {r.candidate.sequence.name:<6} cost {r.candidate.cost:.5f}  lifts "
                         f"{_lifted_text(r.candidate.sequence.lifted):<24} round {j} margin {r.min_margin:.3f} "
                         f"(support {sup})" + (f", and {len(r.mirrors)} mirror image" if r.mirrors else ""))
            lines.append(f"      write it anyway: {_sequence_command(args, r.candidate.sequence.lifted, min_margin=0)}")
    if out is not None:
        lines.append(f"plan written to {out}")
    return "\n".join(lines)


def _margin_length(robot: Any) -> float:
    """L of the support margin [m] (the plan records it; this is for when no plan is recommended)."""
    from silvia.margin import characteristic_length

    return characteristic_length([leg.mount_xyz for leg in robot.legs], robot.com)


def _ranked_json(r: Any) -> dict[str, Any]:
    c = r.candidate
    return {"sequence": c.sequence.name, "lifted": [list(x) for x in c.sequence.lifted], "cost": c.cost,
            "max_friction_use": c.max_friction_use, "max_torque_use": c.max_torque_use,
            "tipping_rounds": c.sequence.tipping_rounds(), "margins": r.margins, "margin_weakest": r.weakest,
            "min_margin": r.min_margin, "mirrors": [[list(x) for x in m.sequence.lifted] for m in r.mirrors]}


def _json(result: Any, sel: Any, out: Path | None) -> dict[str, Any]:
    d: dict[str, Any] = {
        "status": sel.status,
        "solve_time_s": result.solve_time_s,
        "build_time_s": result.build_time_s,
        "starts": len(result.starts),
        "converged_starts": sum(r.success for r in result.starts),
        "iterations": [r.iterations for r in result.starts],
        "margin_limit": sel.limit,
        "robot_margin_limit": sel.robot_limit,
        "below_margin": [_ranked_json(r) for r in sel.below],
        "rejected_by_verify": [{"sequence": name, "violations": v} for name, v in sel.rejected],
        "fallback": sel.fallback,
    }
    best = sel.best
    if best is None:
        diag = result.diagnosis
        d.update(sequence=None, lifted=None, cost=None, alternatives=[], max_friction_use=None, max_torque_use=None,
                 margins=None, infeasible_because=diag.blocking if diag and sel.status == "infeasible" else [],
                 reason=(diag.message if diag else "no start converged") if sel.status == "infeasible"
                 else f"every plan has a round below support margin {sel.limit:g}")
        return d
    d.update(_ranked_json(best))
    d.update(loaded=[list(x) for x in best.candidate.sequence.loaded],
             alternatives=[_ranked_json(r) for r in sel.ranked[1:]], plan_file=str(out) if out else None)
    return d


def run(args: argparse.Namespace) -> int:
    from planner.export import plan_from_candidate
    from planner.select import select_candidates
    from planner.solve import plan_transition
    from silvia.plan import write_plan
    from silvia.scenario import load_scenario

    out: Path | None = args.output
    scenario = _apply_overrides(load_scenario(args.scenario), args)
    if out is not None:
        _check_output(out, args, scenario)
    if scenario.planner.rounds_auto:
        return _run_auto(scenario, out, args)
    if args.sequence is not None:
        from planner.fixed import parse_sequence, plan_sequence

        try:
            lifted = parse_sequence(args.sequence, scenario.robot.leg_names)
            if args.rounds is not None and args.rounds != len(lifted):
                raise ValueError(f"--rounds {args.rounds} disagrees with the {len(lifted)} rounds of --sequence; "
                                 "drop --rounds")
        except ValueError as e:
            raise ConfigError(f"--sequence: {e}") from None
        scenario = scenario.with_settings(rounds=len(lifted))
        result = plan_sequence(scenario, lifted)
    else:
        bar = None if (args.quiet or args.json) else _ProgressLine()
        try:
            result = plan_transition(scenario, workers=args.workers, progress=bar)
        finally:
            if bar is not None:
                bar.close()
    sel = select_candidates(scenario, result, fallback_tries=0 if args.sequence is not None else 6,
                            workers=args.workers or os.cpu_count() or 1)
    written = None
    if sel.best is not None and out is not None:
        written = write_plan(plan_from_candidate(scenario, result, sel.best.candidate), out)
    if args.json:
        print(json.dumps(_json(result, sel, written)))
    else:
        text = _summary(result, sel, scenario, written, args)
        for name, violations in sel.rejected:
            text += (f"\nrejected {name}: it fails exact verification ({len(violations)} violations, first: "
                     f"{violations[0]})")
        print(text)
    sys.stdout.flush()
    return EXIT_OK if sel.best is not None else EXIT_INFEASIBLE


def _try_line(t: Any) -> str:
    """One M of a --rounds auto search: its outcome, why, and (if solved) what it cost."""
    text = f"M = {t.rounds}: {t.outcome}: {t.reason}"
    if t.starts:
        warm = f", {t.warm_starts} warm-started from M = {t.rounds - 1}" if t.warm_starts else ""
        text += f" ({t.time_s:.1f} s, {t.cpu_s:.1f} s CPU, {t.converged}/{t.starts} starts converged{warm})"
    return text


def _run_auto(scenario: Any, out: Path | None, args: argparse.Namespace) -> int:
    """--rounds auto: planner.rounds.search_rounds, its record on stderr, in the plan and the JSON."""
    from planner.rounds import search_rounds
    from silvia.plan import write_plan

    show = not (args.quiet or args.json)
    limit = scenario.planner.max_rounds
    bars: list[_ProgressLine] = []

    def on_start(m: int) -> Any:
        if not show:
            return None
        if bars:
            bars[-1].close()
        sys.stderr.write(f"rounds auto: solving M = {m} ({scenario.planner.starts} starts)\n")
        sys.stderr.flush()
        bars.append(_ProgressLine())
        return bars[-1]

    def on_try(t: Any) -> None:
        if bars:
            bars[-1].close()
        if show:
            sys.stderr.write(f"rounds auto: {_try_line(t)}\n")
            sys.stderr.flush()

    search = search_rounds(scenario, max_rounds=limit, workers=args.workers, on_try=on_try, on_start=on_start)
    record = search.record()
    written = None
    if search.chosen is not None and out is not None:
        written = write_plan(search.plan(), out)
    if args.json:
        if search.result is not None and search.selection is not None:
            d = _json(search.result, search.selection, written)
        else:
            d = {"status": "infeasible", "sequence": None, "plan_file": None}
        d["rounds_search"] = record
        if search.chosen is None:  # status stays that of the M shown: "unsafe" or "infeasible"
            d["reason"] = f"no M from {search.first} to {limit} rounds has a safe, verified plan"
        print(json.dumps(d))
    else:
        lines = [f"rounds auto: M from {search.first} to {limit}, the smallest with a safe, verified plan:"]
        lines += [f"  {_try_line(t)}" for t in search.tried]
        if search.chosen is not None:
            lines.append(f"  chosen: M = {search.chosen}")
        else:
            lines.append(f"  no M up to {limit} has a safe, verified plan; nothing written (raise --max-rounds, "
                         f"or run --rounds N for one M with its diagnosis)")
        text = "\n".join(lines)
        if search.result is not None and search.selection is not None:
            if search.chosen is None:
                text += f"\nthe most informative M tried, M = {search.scenario.planner.rounds}:"
            text += "\n" + _summary(search.result, search.selection, search.scenario, written, args)
            for name, violations in search.selection.rejected:
                text += (f"\nrejected {name}: it fails exact verification ({len(violations)} violations, first: "
                         f"{violations[0]})")
        print(text)
    sys.stdout.flush()
    return EXIT_OK if search.chosen is not None else EXIT_INFEASIBLE
