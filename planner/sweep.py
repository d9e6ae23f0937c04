"""The map of contact sequences: a grid of (S_mu, S_tau), one plan per cell, engine-independent.

What a cell's winner means is what ``silvia plan`` would do at those factors: the multi-start
search (:func:`planner.solve.plan_transition`), then the safe selection
(:func:`planner.select.select_candidates`, exact verification, support margin, fallback). A cell
is ``safe`` when that selection recommends a plan; ``unsafe`` when plans verify but every one has a
round below the margin limit (then the map shows the cheapest of them, flagged); ``infeasible``
when no start converged.

Neighbouring cells warm-start each other without the map depending on the order of the cells
(basin propagation): every cell first runs its own search, independent of every other cell
(:func:`solve_cell`: what ``silvia plan`` answers there); then, in rounds, each cell tries from
its solution every plan a neighbour offers (its recommended and its cheapest) of a sequence the
cell has not found, and selects again over all its plans (:func:`improve_cell`). A round reads
only the states of the round before, so it does not matter which cell is solved first; it stops
when no cell's offers change. A cell only gains plans: its winner is never dearer than its own
search's. This module knows nothing of the engine: :func:`solve_cell` and :func:`improve_cell`
are the tasks, :func:`neighbours` and :func:`needs_round` the dependencies, :class:`ProblemCache`
what a worker keeps between tasks. :func:`run_inline` runs the grid in this process (tests, and the
reference for the distributed engine in ``silvia.sweep``).
"""

from __future__ import annotations

import csv
import io
import logging
import math
import os
import time
from collections.abc import Callable, Container, Iterable, Mapping
from dataclasses import MISSING, asdict, dataclass, field, fields, replace

import numpy as np

from planner.homotopy import solve_from
from planner.problem import ProblemStructure, TransitionProblem, build_problem, fits
from planner.results import Candidate, PlanResult, StartResult, to_candidate
from planner.select import Ranked, mirror_keys, mirror_maps, select_candidates, sequence_key
from planner.solve import plan_transition
from silvia.scenario import Scenario

__all__ = ["COST_TIE", "MAX_POINTS", "Cell", "CellResult", "Offer", "ProblemCache", "SweepRow", "cells_of", "changes_along",
           "improve_cell", "needs_round", "neighbours", "parse_range", "read_table", "round_cap", "run_inline",
           "solve_cell", "table_csv"]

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
    """Every cell of the grid, S_mu then S_tau in the order given."""
    mus, taus = list(s_mu), list(s_tau)
    return [Cell(i, j, m, t) for i, m in enumerate(mus) for j, t in enumerate(taus)]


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
    warm_from: str  # 's_mu/s_tau' of the neighbour(s) whose plan, tried here, is the shown or the cheapest; '' when the cell's own search found both
    warm_points: int  # neighbours' plans tried here (basin propagation), over every round
    worker: str  # which worker solved it
    # cost of the cheapest verified plan of another sequence minus the cheapest's (nan: no other);
    # near 0 the cost does not pick the sequence, the initial guess does (absent in older tables)
    runner_up_gap: float = math.nan
    warm_iterations: int = 0  # IPOPT iterations of those tries (included in iterations; absent in older tables)


@dataclass(frozen=True)
class Offer:
    """A plan a cell offers its neighbours to start from: its recommended or its cheapest verified plan."""

    key: tuple[frozenset[str], ...]  # the legs lifted in each round
    sequence: str
    x: np.ndarray  # the solution, in the problem's variables


@dataclass
class CellResult:
    """A cell's state after a round: its row, every start it ran, and what it offers its neighbours."""

    cell: Cell
    row: SweepRow
    starts: list[StartResult]  # its own search's starts, then the neighbours' plans it tried (x kept, candidates attached)
    offers: list[Offer]  # recommended, then cheapest (one when they are the same plan); solutions from the fallback are not offered
    keys: frozenset[tuple[frozenset[str], ...]]  # the sequences it has (mirror images included): not tried again
    origin: dict[int, str] = field(default_factory=dict)  # tried start -> 's_mu/s_tau' of the neighbour it came from
    tried: frozenset[tuple[str, tuple[frozenset[str], ...]]] = frozenset()  # (neighbour, sequence) offers tried: once each
    round: int = 0  # 0: the cell's own search; r: after the r-th round of tries
    changed: bool = True  # its offers changed in this round (its neighbours try them in the next)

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


def _label(cell: Cell) -> str:
    return f"{cell.s_mu:g}/{cell.s_tau:g}"


@dataclass
class _Tally:
    """What a cell has spent, over its own search and every round of tries."""

    iterations: int = 0
    solve_time_s: float = 0.0
    select_time_s: float = 0.0
    cpu_time_s: float = 0.0
    tried: int = 0
    tried_iterations: int = 0


def _assess(sc: Scenario, problem: TransitionProblem, cell: Cell, starts: list[StartResult], own: int,
            origin: dict[int, str], tally: _Tally, built: bool, worker: str) -> CellResult:
    """Select over every converged start of the cell (``silvia plan``'s selection) and write its row."""
    settings = sc.planner
    for r in starts:
        if r.success and r.candidate is None:
            r.candidate = to_candidate(problem, settings, r)
    cands = sorted((r.candidate for r in starts if r.success and r.candidate is not None), key=lambda c: c.cost)
    distinct: dict[tuple[tuple[str, ...], ...], Candidate] = {}
    for c in cands:
        distinct.setdefault(c.sequence.lifted, c)
    result = PlanResult("solved" if distinct else "infeasible", list(distinct.values()), starts, settings,
                        ProblemStructure.from_settings(settings), 0.0, 0.0)
    t0 = time.perf_counter()
    sel = select_candidates(sc, result, problem=problem)
    tally.select_time_s += time.perf_counter() - t0
    verified = sorted(sel.ranked + sel.below, key=lambda r: r.candidate.cost)
    shown = sel.best if sel.best is not None else (sel.below[0] if sel.below else None)
    status = {"solved": "safe", "unsafe": "unsafe"}.get(sel.status, "infeasible")
    seq, lifted, cost, margin, margins = _row_of(shown)
    cheap = verified[0] if verified else None
    by_id = {id(r.candidate): r for r in starts if r.candidate is not None}
    offers: list[Offer] = []
    for r in (shown, cheap):
        s = by_id.get(id(r.candidate)) if r is not None else None
        if s is not None and s.x is not None and all(o.key != sequence_key(r.candidate.sequence.lifted) for o in offers):
            offers.append(Offer(sequence_key(r.candidate.sequence.lifted), r.candidate.sequence.name, s.x))
    maps = mirror_maps(sc.robot)
    keys: set[tuple[frozenset[str], ...]] = set()
    for c in [*distinct.values(), *(r.candidate for r in verified)]:
        keys |= mirror_keys(c.sequence.lifted, maps)
    came = sorted({origin[by_id[id(r.candidate)].start] for r in (shown, cheap)
                   if r is not None and id(r.candidate) in by_id and by_id[id(r.candidate)].start in origin})
    mine = starts[:own]
    row = SweepRow(
        s_mu=cell.s_mu, s_tau=cell.s_tau, status=status, sequence=seq, lifted=lifted, cost=cost,
        min_margin=margin, safe=sel.best is not None, margins=margins,
        cheapest_sequence=cheap.candidate.sequence.name if cheap else "",
        cheapest_cost=float(cheap.candidate.cost) if cheap else math.nan,
        cheapest_min_margin=float(cheap.min_margin) if cheap else math.nan,
        found=";".join(r.candidate.sequence.name for r in verified),
        starts=len(mine), converged=sum(r.success for r in mine), iterations=tally.iterations,
        solve_time_s=tally.solve_time_s, select_time_s=tally.select_time_s, cpu_time_s=tally.cpu_time_s,
        built_problem=built, warm_from=" ".join(came), warm_points=tally.tried, worker=worker or str(os.getpid()),
        runner_up_gap=_runner_up_gap(verified), warm_iterations=tally.tried_iterations)
    return CellResult(cell, row, starts, offers, frozenset(keys), dict(origin))


def solve_cell(scenario: Scenario, cell: Cell, cache: ProblemCache, *, worker: str = "") -> CellResult:
    """Plan one cell as ``silvia plan`` would: the multi-start search, then the safe selection.

    ``scenario`` carries every other setting (rounds, starts, seed, margin limit); only S_mu and
    S_tau are replaced. The search runs its starts in this thread (``workers=1``): the engine
    parallelises over cells. Independent of every other cell: the map's base does not depend on
    the order in which the cells are solved."""
    t_cpu = time.thread_time()
    sc = scenario.with_settings(s_mu=cell.s_mu, s_tau=cell.s_tau)
    problem, built = cache.get(sc)
    t0 = time.perf_counter()
    result = plan_transition(sc, workers=1, problem=problem, diagnose=False)
    tally = _Tally(iterations=sum(r.iterations for r in result.starts), solve_time_s=time.perf_counter() - t0)
    res = _assess(sc, problem, cell, list(result.starts), len(result.starts), {}, tally, built, worker)
    res.row.cpu_time_s = time.thread_time() - t_cpu
    log.info("%s: %s %s (%d/%d converged, %d iterations)", cell.label, res.row.status, res.row.sequence,
             res.row.converged, res.row.starts, res.row.iterations)
    return res


def _untried(own: CellResult, neighbours: Iterable[CellResult]) -> list[tuple[Cell, Offer]]:
    """The offers of the neighbours that changed last round whose sequence this cell does not have
    and has not tried from that neighbour before."""
    return [(n.cell, o) for n in sorted(neighbours, key=lambda n: (n.cell.i, n.cell.j)) if n.changed
            for o in n.offers if o.key not in own.keys and (_label(n.cell), o.key) not in own.tried]


def _adds(own: CellResult, cand: Candidate) -> bool:
    """Would this plan change the cell's selection? A sequence it lacks, or one cheaper than its own
    plan of the same sequence (a warm start may slide into a basin the cell has)."""
    if sequence_key(cand.sequence.lifted) not in own.keys:
        return True
    same = [r.candidate.cost for r in own.starts if r.candidate is not None
            and r.candidate.sequence.lifted == cand.sequence.lifted]
    return not same or cand.cost < min(same) - 1e-9


def improve_cell(scenario: Scenario, cell: Cell, cache: ProblemCache, own: CellResult,
                 neighbours: Iterable[CellResult], *, worker: str = "") -> CellResult:
    """One round of basin propagation: try, from its solution, every plan a neighbour offers
    (recommended or cheapest) of a sequence this cell has not found, then select again over all of
    the cell's plans. The cell can only gain plans, so its winner never gets dearer than its own
    search's; ``changed`` says whether its offers changed (its neighbours then try them).

    Cost per round: one warm-started start per untried offer, at most two per neighbour (four
    neighbours), plus one selection when a try converges; nothing when every offer's sequence is
    one the cell has."""
    todo = _untried(own, neighbours)
    if not todo:
        return replace(own, round=own.round + 1, changed=False)
    t_cpu = time.thread_time()
    sc = scenario.with_settings(s_mu=cell.s_mu, s_tau=cell.s_tau)
    problem, built = cache.get(sc)
    r0 = own.row
    tally = _Tally(r0.iterations, r0.solve_time_s, r0.select_time_s, r0.cpu_time_s, r0.warm_points, r0.warm_iterations)
    k = max((r.start for r in own.starts), default=-1) + 1
    tries, origin = [], dict(own.origin)
    tried = own.tried | {(_label(n), o.key) for n, o in todo}
    t0 = time.perf_counter()
    for n, offer in todo:
        res = solve_from(problem, sc.planner, k, offer.x)
        origin[k], k = _label(n), k + 1
        tries.append(res)
    tally.solve_time_s += time.perf_counter() - t0
    spent = sum(r.iterations for r in tries)
    tally.iterations += spent
    tally.tried += len(tries)
    tally.tried_iterations += spent
    for r in tries:
        if r.success:
            r.candidate = to_candidate(problem, sc.planner, r)
    if not any(r.success and _adds(own, r.candidate) for r in tries):  # type: ignore[arg-type]
        row = replace(r0, iterations=tally.iterations, solve_time_s=tally.solve_time_s, warm_points=tally.tried,
                      warm_iterations=tally.tried_iterations, cpu_time_s=r0.cpu_time_s + time.thread_time() - t_cpu,
                      built_problem=r0.built_problem or built)
        return replace(own, row=row, starts=own.starts + tries, origin=origin, tried=tried, round=own.round + 1,
                       changed=False)
    res = _assess(sc, problem, cell, own.starts + tries, r0.starts, origin, tally, r0.built_problem or built,
                  worker)
    res.row.cpu_time_s = r0.cpu_time_s + time.thread_time() - t_cpu
    res.round, res.tried = own.round + 1, tried
    res.changed = [o.key for o in res.offers] != [o.key for o in own.offers]
    log.info("%s: tried %d neighbours' plans (%d iterations): %s %s%s", cell.label, len(tries), spent,
             res.row.status, res.row.sequence, ", improved" if res.changed else "")
    return res


def neighbours(cell: Cell, grid: Container[tuple[int, int]]) -> list[tuple[int, int]]:
    """The cells one step away in S_mu or in S_tau (up to four) that are in ``grid``."""
    return [k for k in ((cell.i - 1, cell.j), (cell.i + 1, cell.j), (cell.i, cell.j - 1), (cell.i, cell.j + 1))
            if k in grid]


def round_cap(cells: Iterable[Cell]) -> int:
    """Most rounds of tries: a sequence moves one cell per round, so the grid's two sides together
    (a cell may change more than once); a sweep that stops here with changes left says so."""
    cells = list(cells)
    return len({c.i for c in cells}) + len({c.j for c in cells})


def needs_round(cell: Cell, state: Mapping[tuple[int, int], CellResult]) -> bool:
    """A cell has something to try next round: a neighbour's offers changed in the last one."""
    return any(state[k].changed for k in neighbours(cell, state))


def run_inline(scenario: Scenario, cells: list[Cell], *, warm: bool = True,
               on_result: Callable[[CellResult], None] | None = None) -> list[CellResult]:
    """Solve the grid in this process, one solver for all cells (no engine): every cell's own
    search, then (``warm``) rounds of basin propagation, each round from the states of the round
    before (so the answer does not depend on the order of the cells), until no cell changes."""
    cache = ProblemCache()
    state: dict[tuple[int, int], CellResult] = {}
    for cell in cells:
        state[(cell.i, cell.j)] = res = solve_cell(scenario, cell, cache)
        if on_result is not None:
            on_result(res)
    for _ in range(round_cap(cells) if warm else 0):
        todo = [c for c in cells if needs_round(c, state)]
        if not todo:
            break
        new = {(c.i, c.j): improve_cell(scenario, c, cache, state[(c.i, c.j)],
                                        [state[k] for k in neighbours(c, state)]) for c in todo}
        for k, res in state.items():
            if k not in new:
                state[k] = replace(res, changed=False)
        state.update(new)
        for res in new.values():
            if res.changed and on_result is not None:
                on_result(res)
    else:
        if warm and any(r.changed for r in state.values()):
            log.warning("basin propagation stopped after %d rounds with cells still changing", round_cap(cells))
    return [state[(c.i, c.j)] for c in cells]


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
