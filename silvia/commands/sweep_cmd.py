"""``silvia sweep``: the map of contact sequences over a grid of safety factors, solved on Dask.

Every flag and the output folder are checked before a cluster starts or a cell is solved. The table
(CSV) and the picture (PNG) are written atomically once every cell is done: a sweep that fails or
is interrupted leaves no half-written file.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from silvia.commands.args import count, nonnegative_float
from silvia.errors import ConfigError
from silvia.exit_codes import EXIT_NEGATIVE, EXIT_OK
from silvia.yamlio import cannot_write_into

__all__ = ["add_command", "run"]

CSV_NAME = "sweep.csv"
PNG_NAME = "sweep.png"
DEFAULT_STARTS = 4  # per cell: the neighbours' plans, tried in each cell, make up for fewer starts than `silvia plan`'s 16


def _grid(flag: str) -> Any:
    def parse(text: str) -> tuple[float, ...]:
        from planner.sweep import parse_range

        try:
            return parse_range(text, flag)
        except ValueError as e:
            raise argparse.ArgumentTypeError(str(e)) from None
    return parse


_MISSING = ("silvia sweep needs the 'sweep' extra (dask.distributed and matplotlib): pip install "
            "'silvia-transition[sweep]' (from a checkout: pip install -e '.[sweep]')")


def _engine() -> Any:
    """The Dask side, or a clear error naming the extra to install (exit 2, nothing run)."""
    try:
        import silvia.sweep.engine as engine
        import silvia.sweep.picture  # noqa: F401 - matplotlib, checked before any cell is solved
    except ImportError as e:
        raise ConfigError(f"{_MISSING} ({e})") from None
    return engine


def _address(text: str) -> str:
    try:
        from silvia.sweep.engine import check_address
    except ImportError as e:
        raise argparse.ArgumentTypeError(f"{_MISSING} ({e})") from None

    try:
        return check_address(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def add_command(sub: Any) -> None:
    p = sub.add_parser("sweep", help="map which contact sequence wins over a grid of S_mu and S_tau",
                       description="Plan every cell of a grid of safety factors as `silvia plan` would (search, exact "
                       "verification, support margin) and write a table (CSV, one row per cell) and a picture (PNG) "
                       "of which sequence wins where. Then each cell tries its neighbours' plans of sequences it did not find "
                       "(rounds until none changes), so the map does not depend on the order of the cells. Runs on Dask: a "
                       "local cluster of --workers processes, or an existing scheduler (--scheduler). "
                       "Exit 0 done, 1 no cell has a plan, 2 bad input.")
    p.add_argument("scenario", help="a bundled scenario name (e.g. parallel-wall) or a scenario YAML path")
    p.add_argument("--s-mu", required=True, type=_grid("--s-mu"), metavar="A:B:N",
                   help="friction safety factors: N values from A to B (e.g. 1.1:7.7:12)")
    p.add_argument("--s-tau", required=True, type=_grid("--s-tau"), metavar="C:D:N",
                   help="torque safety factors: N values from C to D (e.g. 0.6:9.6:16)")
    p.add_argument("--rounds", type=count("--rounds", 1, 20), help="number of rounds M (default: the scenario's)")
    p.add_argument("--starts", type=count("--starts", 1, 256), default=DEFAULT_STARTS,
                   help=f"initial guesses per cell (default {DEFAULT_STARTS})")
    p.add_argument("--seed", type=count("--seed", 0, 2**31 - 1), help="seed of the initial guesses")
    p.add_argument("--min-margin", type=nonnegative_float("--min-margin"), dest="min_margin",
                   help="least support margin of every round (default: the robot's toe_contact.min_margin)")
    p.add_argument("--cold", action="store_true",
                   help="no tries of the neighbours' plans: every cell is its own search alone (to measure what they add)")
    p.add_argument("-o", "--output", type=Path, default=Path("."), metavar="DIR",
                   help=f"folder for {CSV_NAME} and {PNG_NAME} (default: the current folder)")
    p.add_argument("--force", action="store_true", help=f"overwrite {CSV_NAME} and {PNG_NAME} if they exist")
    engine = p.add_mutually_exclusive_group()
    engine.add_argument("--scheduler", metavar="ADDRESS", type=_address,
                        help="run on this Dask scheduler (e.g. tcp://10.0.0.5:8786) instead of a local cluster")
    engine.add_argument("--workers", type=count("--workers", 1, 256),
                        help="processes of the local cluster (default: the CPU count); with --scheduler, the "
                             "cluster's own dask-worker processes are used")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=run)


def _check_folder(folder: Path, force: bool) -> tuple[Path, Path]:
    """The output folder exists, is writable, and holds no earlier sweep unless --force."""
    if folder.exists() and not folder.is_dir():
        raise ConfigError(f"-o {folder} is a file; -o takes a folder (the sweep writes {CSV_NAME} and {PNG_NAME} "
                          "into it)")
    if not folder.is_dir():
        raise ConfigError(f"-o {folder}: folder does not exist; create it (mkdir -p {folder}) or choose another")
    if (e := cannot_write_into(folder)) is not None:
        raise ConfigError(f"-o {folder}: cannot write into this folder ({e.strerror}); choose another -o")
    csv_path, png_path = folder / CSV_NAME, folder / PNG_NAME
    existing = [str(x) for x in (csv_path, png_path) if x.exists()]
    if existing and not force:
        raise ConfigError(f"{' and '.join(existing)} exist{'s' if len(existing) == 1 else ''}; add --force to "
                          "overwrite, or choose another -o folder")
    return csv_path, png_path


def _changes_text(changes: list[tuple[float, float, str, str]], what: str) -> str:
    if not changes:
        return "no change"
    return "; ".join(f"{b} -> {a} between {what} {x:g} and {y:g}" for x, y, b, a in changes)


def _summary(rows: list[Any], wall_s: float, workers: str, csv_path: Path, png_path: Path,
             points: Sequence[Any] = ()) -> str:
    from collections import Counter

    from planner.sweep import COST_TIE, changes_along

    n = len(rows)
    by = Counter(r.status for r in rows)
    seqs = Counter((r.sequence, r.safe) for r in rows if r.sequence)
    cpu = sum(r.cpu_time_s for r in rows)
    iters = sum(r.iterations for r in rows)
    warm = sum(1 for r in rows if r.warm_from)
    tried = sum(r.warm_points for r in rows)
    tried_iters = sum(r.warm_iterations for r in rows)
    lines = [
        f"{n} cell{'s' if n != 1 else ''} in {wall_s:.1f} s on {workers} ({n / wall_s:.2f} cells/s; CPU {cpu:.1f} s in the cell tasks, "
        f"{iters} IPOPT iterations, {tried_iters} of them in {tried} tries of a neighbour's plan; "
        f"{warm} cell{'s' if warm != 1 else ''} won by a neighbour's plan)",
        f"  {by.get('safe', 0)} safe, {by.get('unsafe', 0)} with fragile plans only (nothing recommended), "
        f"{by.get('infeasible', 0)} infeasible",
        "  winners: " + ", ".join(f"{s}{'' if safe else ' (fragile)'} x{k}" for (s, safe), k in seqs.most_common()),
    ]
    taus, mus = sorted({r.s_tau for r in rows}), sorted({r.s_mu for r in rows})
    # the lines through the paper's nominal point (the scenario's own factors when the paper has none)
    nominal = next((p for p in points if p.note == "nominal"), None)
    mu0 = nominal.s_mu if nominal is not None else rows[0].s_mu
    tau0 = nominal.s_tau if nominal is not None else rows[0].s_tau
    for cheapest, label in ((False, "silvia plan"), (True, "cost alone")):
        if len(mus) > 1:
            at = min(taus, key=lambda v: abs(v - tau0))
            lines.append(f"  {label}, along S_tau {at:g}: "
                         f"{_changes_text(changes_along(rows, s_tau=tau0, cheapest=cheapest), 'S_mu')}")
        if len(taus) > 1:
            at = min(mus, key=lambda v: abs(v - mu0))
            lines.append(f"  {label}, along S_mu {at:g}: "
                         f"{_changes_text(changes_along(rows, s_mu=mu0, cheapest=cheapest), 'S_tau')}")
    ties = sum(1 for r in rows if r.runner_up_gap < COST_TIE)
    if ties:
        lines.append(f"  {ties} cell{'s' if ties != 1 else ''} where another sequence costs within {COST_TIE:g} of the "
                     "cheapest (a tie: the initial guess decides)")
    others = [p for p in points if p is not nominal]
    if others:
        lines.append("  the paper: " + "; ".join(f"{p.sequence} at S_mu {p.s_mu:g}, S_tau {p.s_tau:g}" for p in others))
    lines.append(f"table written to {csv_path}, picture to {png_path}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from planner.sweep import cells_of, table_csv
    from silvia.scenario import load_scenario
    from silvia.sweep.reference import paper_points
    from silvia.yamlio import atomic_write_text

    engine = _engine()
    from silvia.sweep.picture import render_map

    scenario = load_scenario(args.scenario)
    changes: dict[str, Any] = {"starts": args.starts}
    for key in ("rounds", "seed", "min_margin"):
        if getattr(args, key) is not None:
            changes[key] = getattr(args, key)
    if scenario.planner.rounds_auto:   # one M for every cell; the search would plan at max_rounds
        if args.rounds is None:
            raise ConfigError(f"the scenario has planner.rounds: auto, but a sweep maps the sequences of one M over "
                              f"every cell: pass --rounds M (silvia plan {args.scenario} --rounds auto finds the "
                              "smallest M at its own S_mu and S_tau)", source=scenario.source, field="planner.rounds")
        changes["rounds_auto"] = False
    scenario = scenario.with_settings(**changes)
    csv_path, png_path = _check_folder(args.output, args.force)
    cells = cells_of(args.s_mu, args.s_tau)
    points = paper_points(scenario.name)
    n_workers = args.workers or os.cpu_count() or 1
    where = f"the scheduler at {args.scheduler}" if args.scheduler else f"a local cluster of {n_workers} worker process" \
        + ("es" if n_workers != 1 else "")
    done: list[Any] = []
    t0 = time.perf_counter()

    def progress(res: Any) -> None:
        r = res.row
        if res.round == 0:
            done.append(res)
            line = (f"cell {len(done)}/{len(cells)}: S_mu {r.s_mu:g}, S_tau {r.s_tau:g}: {r.status} {r.sequence} "
                    f"({r.converged}/{r.starts} converged, {r.iterations} iterations")
        else:
            line = (f"round {res.round}: S_mu {r.s_mu:g}, S_tau {r.s_tau:g} now {r.status} {r.sequence}, cheapest "
                    f"{r.cheapest_sequence} (a neighbour's plan tried here{', from ' + r.warm_from if r.warm_from else ''}")
        if not args.quiet:
            print(f"{line}; {time.perf_counter() - t0:.1f} s)", file=sys.stderr, flush=True)

    if not args.quiet:
        print(f"sweep: {len(cells)} cells ({len(args.s_mu)} S_mu x {len(args.s_tau)} S_tau), {args.starts} starts "
              f"each, on {where}", file=sys.stderr, flush=True)
    with engine.dask_client(args.scheduler, n_workers) as client:
        t0 = time.perf_counter()
        results = engine.run_on_dask(client, scenario, cells, warm=not args.cold, on_result=progress)
    wall = time.perf_counter() - t0
    rows = [r.row for r in results]

    limit = scenario.planner.margin_limit(scenario.robot)
    render_map(rows, png_path, margin_limit=limit, points=points,
               title=f"{scenario.name}: contact sequence per (S_mu, S_tau), M = {scenario.planner.rounds} rounds, "
                     f"{args.starts} starts per cell{', cold' if args.cold else ', neighbour plans tried in each cell'}")
    atomic_write_text(csv_path, table_csv(rows))
    print(_summary(rows, wall, where, csv_path, png_path, points))
    return EXIT_OK if any(r.sequence for r in rows) else EXIT_NEGATIVE
