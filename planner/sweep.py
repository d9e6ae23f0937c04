"""The map of contact sequences: a grid of (S_mu, S_tau), one plan per cell, engine-independent.

What a cell's winner means is what ``silvia plan`` would do at those factors: the multi-start
search (:func:`planner.solve.plan_transition`), then the safe selection
(:func:`planner.select.select_candidates`, exact verification, support margin, fallback). A cell
is ``safe`` when that selection recommends a plan; ``unsafe`` when plans verify but every one has a
round below the margin limit (then the map shows the cheapest of them, flagged); ``infeasible``
when no start converged.

Neighbouring cells warm-start each other (``plan_transition(warm_start=...)``): cell (i, j) (i
along S_mu, j along S_tau) waits for (i-1, j) and (i, j-1) and starts from the one with more
converged starts. The cells of one anti-diagonal i + j (a wave) are independent, so an engine can
run them in parallel. This module knows nothing of the engine: :func:`solve_cell` is the task,
:func:`warm_parents` the dependencies, :class:`ProblemCache` what a worker keeps between tasks.
:func:`run_inline` runs the grid in this process in wave order (tests, and the reference for the
distributed engine in ``silvia.sweep``).
"""

from __future__ import annotations

import csv
import io
import logging
import math
import os
import time
from collections.abc import Callable, Iterable
from dataclasses import MISSING, asdict, dataclass, fields, replace

import numpy as np

from planner.problem import ProblemStructure, TransitionProblem, build_problem, fits
from planner.results import PlanResult
from planner.select import Ranked, select_candidates
from planner.solve import plan_transition
from silvia.scenario import Scenario

__all__ = ["COST_TIE", "MAX_POINTS", "Cell", "CellResult", "ProblemCache", "SweepRow", "cells_of", "changes_along", "parse_range",
           "read_table", "run_inline", "solve_cell", "table_csv", "warm_parents", "wave_order"]

log = logging.getLogger(__name__)

MAX_POINTS = 100
"""Most values along one axis of a sweep (a 100 x 100 grid is already hours of solving)."""

COST_TIE = 1e-4
"""Cost difference below which two sequences tie (the cost does not choose; the initial guess
does): above what the force-cost smoothing still leaves between the parallel wall's sequences
(3e-5, docs/planner.md "Cost per sequence")."""


def parse_range(text: str, flag: str) -> tuple[float, ...]:
    """``A:B:N`` -> N evenly spaced values from A to B, both included (N = 1: A alone, A must equal B).

    Raises ValueError with a message that names ``flag`` and says how to fix it."""
    parts = text.split(":")
    if len(parts) != 3:
        raise ValueError(f"{flag} must be A:B:N (N values from A to B, e.g. 1.1:3.0:6), got {text!r}")
    try:
        a, b = float(parts[0]), float(parts[1])
    except ValueError:
        raise ValueError(f"{flag} {text!r}: A and B must be numbers (e.g. 1.1:3.0:6)") from None
    try:
        n = int(parts[2])
    except ValueError:
        raise ValueError(f"{flag} {text!r}: N must be a whole number of values (e.g. 1.1:3.0:6)") from None
    if not (math.isfinite(a) and math.isfinite(b)) or a <= 0 or b <= 0:
        raise ValueError(f"{flag} {text!r}: a safety factor must be a finite number > 0")
    if b < a:
        raise ValueError(f"{flag} {text!r}: A must not exceed B (write {parts[1]}:{parts[0]}:{parts[2]})")
    if not 1 <= n <= MAX_POINTS:
        raise ValueError(f"{flag} {text!r}: N must be between 1 and {MAX_POINTS}, got {n}")
    if n == 1 and a != b:
        raise ValueError(f"{flag} {text!r}: one value needs A = B (e.g. {parts[0]}:{parts[0]}:1), or N >= 2")
    if n > 1 and a == b:
        raise ValueError(f"{flag} {text!r}: A = B gives one value; write {parts[0]}:{parts[0]}:1")
    return tuple(float(x) for x in np.linspace(a, b, n))


@dataclass(frozen=True)
class Cell:
    """One grid point: index i along S_mu, j along S_tau."""

    i: int
    j: int
    s_mu: float
    s_tau: float

    @property
    def label(self) -> str:
        return f"S_mu {self.s_mu:g} / S_tau {self.s_tau:g}"


def cells_of(s_mu: Iterable[float], s_tau: Iterable[float]) -> list[Cell]:
    """Every cell of the grid, in wave order (i + j ascending): each cell after its warm parents."""
    mus, taus = list(s_mu), list(s_tau)
    return wave_order([Cell(i, j, m, t) for i, m in enumerate(mus) for j, t in enumerate(taus)])


def wave_order(cells: Iterable[Cell]) -> list[Cell]:
    """Anti-diagonal waves (i + j ascending): every cell after the neighbours it warm-starts from."""
    return sorted(cells, key=lambda c: (c.i + c.j, c.i))


def warm_parents(cell: Cell) -> list[tuple[int, int]]:
    """The already solved neighbours a cell may warm-start from: one step down in S_mu, one in S_tau."""
    return [(i, j) for i, j in ((cell.i - 1, cell.j), (cell.i, cell.j - 1)) if i >= 0 and j >= 0]


@dataclass
class SweepRow:
    """One row of the sweep table (CSV). Margins in units of m·g (docs/planner.md, "Support margin"); times in s."""

    s_mu: float
    s_tau: float
    status: str  # safe | unsafe | infeasible (what silvia plan would say at these factors)
    sequence: str  # safe: silvia plan's recommendation; unsafe: the cheapest verified plan (not recommended)
    lifted: str  # the legs lifted in each round of that plan, rounds split by '/'
    cost: float  # nan when infeasible
    min_margin: float  # least support margin over its rounds [m·g]
    safe: bool  # silvia plan would write it
    margins: str  # per round, '/'-separated
    cheapest_sequence: str  # the lowest-cost verified plan at any margin: the paper's criterion (cost only)
    cheapest_cost: float
    cheapest_min_margin: float
    found: str  # every verified distinct sequence, cheapest first, ';'-separated (mirror images merged)
    starts: int
    converged: int
    iterations: int  # IPOPT iterations over every start (presolves and polish included)
    solve_time_s: float  # wall time of the multi-start search
    select_time_s: float  # wall time of verification, margins and fallback
    cpu_time_s: float  # CPU time of the task's thread: search + selection
    built_problem: bool  # this cell built the solver (False: the worker's cached one was reused)
    warm_from: str  # 's_mu/s_tau' of the neighbour whose solutions seeded the starts, '' when cold
    warm_points: int  # starts that had a neighbour's solution to try first
    worker: str  # which worker solved it
    # cost of the cheapest verified plan of another sequence minus the cheapest's (nan: no other);
    # near 0 the cost does not pick the sequence, the initial guess does (absent in older tables)
    runner_up_gap: float = math.nan


@dataclass
class CellResult:
    """What a cell task returns: its row, and what its neighbours need to warm-start from it."""

    cell: Cell
    row: SweepRow
    warm: PlanResult | None  # the starts (x per start) and structure only; candidates dropped

    @property
    def converged(self) -> int:
        return self.row.converged


class ProblemCache:
    """The solvers one worker has built, reused for every cell whose problem structure fits.

    Changing S_mu or S_tau never rebuilds (they are parameters); :func:`planner.problem.fits`
    decides."""

    def __init__(self) -> None:
        self._problems: list[TransitionProblem] = []
        self.builds = 0

    def get(self, scenario: Scenario) -> tuple[TransitionProblem, bool]:
        """(problem, built now?)"""
        for p in self._problems:
            if fits(p, scenario):
                return p, False
        p = build_problem(scenario, ProblemStructure.from_settings(scenario.planner))
        p.prepare()
        self._problems.append(p)
        self.builds += 1
        return p, True


def _best_parent(parents: list[CellResult]) -> CellResult | None:
    usable = [p for p in parents if p.warm is not None and p.converged > 0]
    return max(usable, key=lambda p: p.converged) if usable else None


def _row_of(r: Ranked | None) -> tuple[str, str, float, float, str]:
    if r is None:
        return "", "", math.nan, math.nan, ""
    c = r.candidate
    return (c.sequence.name, " / ".join(" ".join(x) or "-" for x in c.sequence.lifted), float(c.cost),
            float(r.min_margin), "/".join(f"{m:.3f}" for m in r.margins))


def _runner_up_gap(verified: list[Ranked]) -> float:
    """Cost of the cheapest verified plan whose sequence differs from the cheapest's, minus its cost."""
    if not verified:
        return math.nan
    first = verified[0].candidate
    other = next((r.candidate for r in verified if r.candidate.sequence.name != first.sequence.name), None)
    return float(other.cost - first.cost) if other is not None else math.nan


def solve_cell(scenario: Scenario, cell: Cell, cache: ProblemCache, parents: Iterable[CellResult] = (),
               *, warm: bool = True, worker: str = "") -> CellResult:
    """Plan one cell as ``silvia plan`` would, warm-started from the best solved neighbour.

    ``scenario`` carries every other setting (rounds, starts, seed, margin limit); only S_mu and
    S_tau are replaced. The search runs its starts in this thread (``workers=1``): the engine
    parallelises over cells."""
    t_cpu = time.thread_time()
    sc = scenario.with_settings(s_mu=cell.s_mu, s_tau=cell.s_tau)
    problem, built = cache.get(sc)
    parent = _best_parent(list(parents)) if warm else None
    t0 = time.perf_counter()
    result = plan_transition(sc, workers=1, problem=problem, diagnose=False,
                             warm_start=parent.warm if parent is not None else None)
    t1 = time.perf_counter()
    sel = select_candidates(sc, result, problem=problem)
    t2 = time.perf_counter()
    verified = sorted(sel.ranked + sel.below, key=lambda r: r.candidate.cost)
    shown = sel.best if sel.best is not None else (sel.below[0] if sel.below else None)
    status = {"solved": "safe", "unsafe": "unsafe"}.get(sel.status, "infeasible")
    seq, lifted, cost, margin, margins = _row_of(shown)
    cheap = verified[0] if verified else None
    converged = sum(r.success for r in result.starts)
    row = SweepRow(
        s_mu=cell.s_mu, s_tau=cell.s_tau, status=status, sequence=seq, lifted=lifted, cost=cost,
        min_margin=margin, safe=sel.best is not None, margins=margins,
        cheapest_sequence=cheap.candidate.sequence.name if cheap else "",
        cheapest_cost=float(cheap.candidate.cost) if cheap else math.nan,
        cheapest_min_margin=float(cheap.min_margin) if cheap else math.nan,
        found=";".join(r.candidate.sequence.name for r in verified),
        starts=len(result.starts), converged=converged, iterations=sum(r.iterations for r in result.starts),
        solve_time_s=t1 - t0, select_time_s=t2 - t1, cpu_time_s=time.thread_time() - t_cpu, built_problem=built,
        warm_from=f"{parent.cell.s_mu:g}/{parent.cell.s_tau:g}" if parent is not None else "",
        warm_points=sum(1 for r in parent.warm.starts if r.success) if parent is not None and parent.warm else 0,
        worker=worker or str(os.getpid()), runner_up_gap=_runner_up_gap(verified))
    keep = replace(result, candidates=[], diagnosis=None) if converged else None
    log.info("%s: %s %s (%d/%d converged, %d iterations%s)", cell.label, status, seq, converged,
             len(result.starts), row.iterations, f", warm from {row.warm_from}" if parent else "")
    return CellResult(cell, row, keep)


def run_inline(scenario: Scenario, cells: list[Cell], *, warm: bool = True,
               on_result: Callable[[CellResult], None] | None = None) -> list[CellResult]:
    """Solve the grid in this process, wave by wave, one solver for all cells (no engine)."""
    cache = ProblemCache()
    done: dict[tuple[int, int], CellResult] = {}
    for cell in wave_order(cells):
        parents = [done[k] for k in warm_parents(cell) if k in done]
        done[(cell.i, cell.j)] = res = solve_cell(scenario, cell, cache, parents, warm=warm)
        if on_result is not None:
            on_result(res)
    return [done[(c.i, c.j)] for c in cells]


def table_csv(rows: list[SweepRow]) -> str:
    """The sweep table as CSV text: one row per cell, S_mu then S_tau ascending."""
    buf = io.StringIO()
    names = [f.name for f in fields(SweepRow)]
    w = csv.DictWriter(buf, fieldnames=names, lineterminator="\n")
    w.writeheader()
    for r in sorted(rows, key=lambda r: (r.s_mu, r.s_tau)):
        d = asdict(r)
        for k, v in d.items():
            if isinstance(v, float):
                d[k] = "" if math.isnan(v) else f"{v:.6g}"
        w.writerow(d)
    return buf.getvalue()


def changes_along(rows: list[SweepRow], *, s_mu: float | None = None, s_tau: float | None = None,
                  cheapest: bool = False) -> list[tuple[float, float, str, str]]:
    """Where the winner changes along one line of the grid (the row of the S_tau value nearest
    ``s_tau``, or the column of the S_mu nearest ``s_mu``): (value before, value after, winner
    before, winner after), a winner being 'SEQ' (safe), 'SEQ (fragile)' or 'infeasible'.
    ``cheapest``: the cost-only winner instead of silvia plan's."""
    if (s_mu is None) == (s_tau is None):
        raise ValueError("give exactly one of s_mu, s_tau: the line to walk along")
    fixed, moving = ("s_tau", "s_mu") if s_tau is not None else ("s_mu", "s_tau")
    target = s_tau if s_tau is not None else s_mu
    line_at = min({getattr(r, fixed) for r in rows}, key=lambda v: abs(v - target))  # type: ignore[operator]
    line = sorted((r for r in rows if getattr(r, fixed) == line_at), key=lambda r: getattr(r, moving))

    def name(r: SweepRow) -> str:
        seq = r.cheapest_sequence if cheapest else r.sequence
        if not seq:
            return "infeasible"
        return seq if (cheapest or r.safe) else f"{seq} (fragile)"

    out = []
    for a, b in zip(line, line[1:]):
        if name(a) != name(b):
            out.append((getattr(a, moving), getattr(b, moving), name(a), name(b)))
    return out


def read_table(text: str, source: str = "sweep table") -> list[SweepRow]:
    """Rows back from :func:`table_csv`'s text (to redraw a map or compare sweeps without solving)."""
    kinds = {f.name: f.type for f in fields(SweepRow)}
    optional = {f.name for f in fields(SweepRow) if f.default is not MISSING}  # columns added later
    reader = csv.DictReader(io.StringIO(text))
    if reader.fieldnames is None or not set(kinds) - optional <= set(reader.fieldnames) <= set(kinds):
        missing = sorted(set(kinds) - optional - set(reader.fieldnames or []))
        raise ValueError(f"{source}: not a sweep table (columns missing: {missing})")
    rows = []
    for n, d in enumerate(reader, start=2):
        try:
            vals = {}
            for k, kind in kinds.items():
                if k not in d:
                    continue  # an optional column an older table lacks: its default
                v = d[k]
                if kind == "float":
                    vals[k] = float(v) if v != "" else math.nan
                elif kind == "int":
                    vals[k] = int(v)
                elif kind == "bool":
                    if v not in ("True", "False"):
                        raise ValueError(f"{k} must be True or False, got {v!r}")
                    vals[k] = v == "True"
                else:
                    vals[k] = v
            rows.append(SweepRow(**vals))
        except ValueError as e:
            raise ValueError(f"{source}, line {n}: {e}") from None
    return rows
