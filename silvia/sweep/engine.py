"""Run a sweep's cells on ``dask.distributed``: a local cluster of processes, or an existing scheduler.

Each cell's own search is one task (:func:`planner.sweep.solve_cell`), independent of the others,
so Dask runs them all in parallel. Each round of basin propagation is one task per cell
(:func:`planner.sweep.improve_cell`) that depends on the futures of that cell and its neighbours
(:func:`planner.sweep.neighbours`) from the round before: the first round is submitted with the
searches (a cell's tries start as soon as its neighbourhood is solved), the later ones, rare and
small, once the round before has finished, for the cells a neighbour of which changed
(:func:`planner.sweep.needs_round`). Each worker builds its solver once: :class:`SolverCache`, a worker plugin, holds a :class:`planner.sweep.ProblemCache` for the
life of the worker, and every task on that worker takes its problem from there.

A cell's starts run sequentially in the task's thread: Dask parallelises over cells (a worker
process does not fork start processes of its own), so ``--workers`` is the whole parallelism.
"""

from __future__ import annotations

import logging
import threading
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import replace
from typing import Any

from distributed import Client, LocalCluster, WorkerPlugin, as_completed, get_worker

from planner.sweep import Cell, CellResult, ProblemCache, improve_cell, needs_round, neighbours, round_cap, solve_cell
from silvia.errors import ConfigError, SilviaError
from silvia.exit_codes import EXIT_NEGATIVE
from silvia.scenario import Scenario

__all__ = ["CONNECT_TIMEOUT_S", "PLUGIN_NAME", "SolverCache", "SweepEngineError", "check_address", "dask_client",
           "run_on_dask"]

log = logging.getLogger(__name__)

PLUGIN_NAME = "silvia-sweep-solvers"
CONNECT_TIMEOUT_S = 10.0  # how long `--scheduler ADDRESS` waits for a scheduler to answer


class SweepEngineError(SilviaError):
    """A cell task failed on a worker (a bug or a lost worker, not an infeasible cell). The sweep
    stops, its other cells are cancelled and nothing is written; ``silvia sweep`` exits 1."""

    exit_code = int(EXIT_NEGATIVE)


class SolverCache(WorkerPlugin):
    """Per worker: the solvers built so far, kept between tasks (built once per problem structure).

    One cache per worker thread: a built solver is not shared by two tasks running at once (with
    the default of one thread per worker, that is one cache per worker)."""

    name = PLUGIN_NAME

    def __init__(self) -> None:
        self.caches: dict[int, ProblemCache] = {}
        self.address = ""
        self._lock = threading.Lock()

    def setup(self, worker: Any) -> None:
        self.caches = {}
        self.address = str(worker.address)

    def cache(self) -> ProblemCache:
        with self._lock:
            return self.caches.setdefault(threading.get_ident(), ProblemCache())

    def __getstate__(self) -> dict[str, Any]:  # sent to the workers empty; the lock is made there
        return {"address": self.address}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__()  # type: ignore[misc]
        self.address = state["address"]


def _cell_task(scenario: Scenario, cell: Cell) -> CellResult:
    """One cell's own search on a worker, with that worker's cached solver."""
    plugin: SolverCache = get_worker().plugins[PLUGIN_NAME]
    return solve_cell(scenario, cell, plugin.cache(), worker=plugin.address)


def _improve_task(scenario: Scenario, cell: Cell, changed: tuple[bool, ...], own: CellResult,
                  *around: CellResult) -> CellResult:
    """One round of a cell's tries of its neighbours' plans, on a worker, with its cached solver.
    ``changed``: per neighbour, whether it changed in the last round (a neighbour not run in the last
    round still holds the flag of the round it last ran)."""
    plugin: SolverCache = get_worker().plugins[PLUGIN_NAME]
    around = tuple(replace(n, changed=f) for n, f in zip(around, changed, strict=True))
    return improve_cell(scenario, cell, plugin.cache(), own, around, worker=plugin.address)


def check_address(text: str) -> str:
    """A scheduler address as Dask writes it (tcp://HOST:PORT, tls://HOST:PORT, or HOST:PORT);
    ValueError with the fix otherwise. Checked before anything connects or runs."""
    from distributed.comm import get_address_host_port

    try:
        get_address_host_port(text)
    except ValueError as e:
        raise ValueError(f"{text!r} is not a Dask scheduler address ({e}); write it as tcp://HOST:PORT, "
                         "as `dask scheduler` prints it (e.g. tcp://10.0.0.5:8786)") from None
    return text


@contextmanager
def dask_client(scheduler: str | None = None, workers: int = 1) -> Iterator[Client]:
    """A client of ``scheduler`` (an address such as tcp://10.0.0.5:8786), or of a new local cluster
    of ``workers`` processes with one thread each. A scheduler that does not answer is a ConfigError
    (exit 2) that names the address and how to start one. Dask's own INFO chatter (scheduler
    started, worker registered) is held back unless this process logs at DEBUG (``silvia -vv``)."""
    dask_log = logging.getLogger("distributed")
    saved = dask_log.level
    if logging.getLogger().getEffectiveLevel() > logging.DEBUG:
        dask_log.setLevel(logging.WARNING)
    try:
        with _client(scheduler, workers) as client:
            yield client
    finally:
        dask_log.setLevel(saved)


@contextmanager
def _client(scheduler: str | None, workers: int) -> Iterator[Client]:
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=f"{CONNECT_TIMEOUT_S}s")
        except (OSError, TimeoutError) as e:
            raise ConfigError(f"--scheduler {scheduler}: no Dask scheduler answered within {CONNECT_TIMEOUT_S:g} s "
                              f"({type(e).__name__}: {e}). Start one with `dask scheduler` (it prints its address, "
                              "e.g. tcp://HOST:8786) and workers with `dask worker tcp://HOST:8786 --nthreads 1`, "
                              "or leave out --scheduler to run on a local cluster") from None
        except ValueError as e:
            raise ConfigError(f"--scheduler {scheduler}: {e}") from None
        try:
            try:  # a scheduler without workers would take the tasks and never run them
                client.wait_for_workers(1, timeout=CONNECT_TIMEOUT_S)
            except (TimeoutError, OSError):
                raise ConfigError(f"--scheduler {scheduler}: the scheduler answered but has no workers (none joined "
                                  f"within {CONNECT_TIMEOUT_S:g} s); start them with `dask worker {scheduler} "
                                  "--nthreads 1` on machines that have this project installed") from None
            yield client
        finally:
            client.close()
        return
    # no dashboard; the scheduler's HTTP endpoint on a free port (the default 8787 clashes with any
    # other cluster on the machine)
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0",
                           scheduler_kwargs={"dashboard": False}, silence_logs=logging.ERROR)
    try:
        client = Client(cluster)
        try:
            yield client
        finally:
            client.close()
    finally:
        cluster.close()


def run_on_dask(client: Client, scenario: Scenario, cells: list[Cell], *, warm: bool = True,
                on_result: Callable[[CellResult], None] | None = None) -> list[CellResult]:
    """Solve every cell on the client's cluster; results in the order of ``cells``.

    ``warm``: then rounds of basin propagation between neighbours, as :func:`planner.sweep.run_inline`
    runs them (the same answer); without it every cell is its own search alone. ``on_result`` is
    called with each cell's search, then with each cell whose plans a round changed."""
    client.register_plugin(SolverCache(), name=PLUGIN_NAME)
    [sc] = client.scatter([scenario], broadcast=True)
    tag = uuid.uuid4().hex[:8]
    label = {(c.i, c.j): c.label for c in cells}
    keys = set(label)
    futures: dict[tuple[int, int], Any] = {}  # the latest state of each cell
    rounds: list[dict[tuple[int, int], Any]] = [{}]
    for cell in cells:
        rounds[0][(cell.i, cell.j)] = client.submit(_cell_task, sc, cell, pure=False,
                                                    key=f"silvia-sweep-{tag}-0-{cell.i}-{cell.j}")
    futures.update(rounds[0])
    if warm:  # round 1 right away: each cell's tries wait only for its own neighbourhood
        rounds.append(_submit_round(client, sc, [c for c in cells if neighbours(c, keys)], futures, 1, tag, None))
    state: dict[tuple[int, int], CellResult] = {}
    _collect(rounds[0], state, label, futures, on_result, first=True)
    cap = round_cap(cells)
    r = 1
    while warm and r < len(rounds):
        _collect(rounds[r], state, label, futures, on_result, first=False)
        for k in keys - set(rounds[r]):
            state[k].changed = False  # not run this round: nothing changed
        futures.update(rounds[r])
        todo = [c for c in cells if needs_round(c, state)]
        if todo and r < cap:
            rounds.append(_submit_round(client, sc, todo, futures, r + 1, tag, state))
        elif todo:
            log.warning("basin propagation stopped after %d rounds with cells still changing", cap)
        r += 1
    return [state[(c.i, c.j)] for c in cells]


def _submit_round(client: Client, sc: Any, todo: list[Cell], futures: dict[tuple[int, int], Any], r: int,
                  tag: str, state: dict[tuple[int, int], CellResult] | None) -> dict[tuple[int, int], Any]:
    """Round ``r``'s tasks; ``state``: the round before's (None: round 1, every cell's search is new)."""
    keys = set(futures)
    out = {}
    for c in todo:
        around = neighbours(c, keys)
        changed = tuple(state[k].changed if state is not None else True for k in around)
        out[(c.i, c.j)] = client.submit(_improve_task, sc, c, changed, futures[(c.i, c.j)],
                                        *[futures[k] for k in around], pure=False,
                                        key=f"silvia-sweep-{tag}-{r}-{c.i}-{c.j}")
    return out


def _collect(batch: dict[tuple[int, int], Any], state: dict[tuple[int, int], CellResult], label: dict[tuple[int, int], str],
             futures: dict[tuple[int, int], Any], on_result: Callable[[CellResult], None] | None, *, first: bool) -> None:
    """Wait for one round's tasks; the first failure cancels everything (nothing written)."""
    where = {f.key: k for k, f in batch.items()}
    for fut in as_completed(list(batch.values())):
        k = where[fut.key]
        try:
            res = fut.result()
        except Exception as e:  # noqa: BLE001 - the worker's exception, re-raised with the cell it belongs to
            for f in [*futures.values(), *batch.values()]:
                f.cancel()
            raise SweepEngineError(f"the sweep stopped, nothing written: cell {label[k]} failed on its "
                                   f"worker: {type(e).__name__}: {e}") from e
        state[k] = res
        if on_result is not None and (first or res.changed):
            on_result(res)
