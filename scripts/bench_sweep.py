#!/usr/bin/env python3
"""Sweep benchmark: cells per second of `silvia sweep` on 1 and 2 local Dask workers, and what the
basin propagation between neighbours (each cell trying its neighbours' plans) costs over cold cells.

Two local clusters (1 worker, 2 workers; processes, one thread each) stay up for the whole run and
take turns sample by sample, so a load change on this shared machine hits both alike. A sample is
one full sweep of the grid (``run_on_dask``: the worker plugin is registered afresh, so each
sample builds its solver once per worker, as a real sweep does). Per sample the script records:

- wall time from the first submit to the last result, and cells/s;
- CPU seconds of the worker processes over the sample (``client.run(time.process_time)``), and of
  the cell tasks' threads (the solves themselves);
- IPOPT iterations over every cell, and those of the tries of a neighbour's plan;
- the cells whose cheapest plan or recommended plan came from a neighbour's plan.

Then, on the 1-worker cluster, the same grid cold (``warm=False``: every cell its own search
alone), and the tries warm-started from the neighbour's point itself
(``planner.homotopy.WARM_SETTLE`` and ``WARM_POLISH_SETTLED``, measured, not the default). Medians are printed with the load average before and
after. The cluster start time (processes spawned, imports) is printed separately: it is paid once
per sweep, not per cell.

Usage: python scripts/bench_sweep.py [--repeats 3] [--s-mu 1.1:1.7:3] [--s-tau 1.8:2.4:3] [--starts 4]
       [--cases 1,2,cold,settle]

The script also runs against a tree from before session 5 (PYTHONPATH=that tree): the old
cell-after-cell warm start, with no tries to count.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from typing import Any


def _set_warm_settle(on: bool) -> None:
    """On a worker: which path warm-started starts take (planner.homotopy.WARM_SETTLE and
    WARM_POLISH_SETTLED: from the previous point itself, or the default from IPOPT's initial point)."""
    import planner.homotopy

    planner.homotopy.WARM_SETTLE = planner.homotopy.WARM_POLISH_SETTLED = on


def _sample(client: Any, scenario: Any, cells: list[Any], warm: bool, settle: bool = False) -> dict[str, float]:
    from silvia.sweep.engine import run_on_dask

    client.run(_set_warm_settle, settle)
    cpu0 = sum(client.run(time.process_time).values())
    t0 = time.perf_counter()
    results = run_on_dask(client, scenario, cells, warm=warm)
    wall = time.perf_counter() - t0
    cpu = sum(client.run(time.process_time).values()) - cpu0
    rows = [r.row for r in results]
    return {"wall": wall, "cells_per_s": len(rows) / wall, "worker_cpu": cpu,
            "task_cpu": sum(r.cpu_time_s for r in rows), "iterations": sum(r.iterations for r in rows),
            # tables of the old cell-after-cell warm start (before session 5) have no tries
            "tried": sum(r.warm_points for r in rows) if hasattr(rows[0], "warm_iterations") else 0,
            "tried_iterations": sum(getattr(r, "warm_iterations", 0) for r in rows),
            "won": sum(1 for r in rows if r.warm_from) if hasattr(rows[0], "warm_iterations") else 0,
            "safe": sum(r.safe for r in rows), "builds": sum(r.built_problem for r in rows)}


def _median(samples: list[dict[str, float]], key: str) -> float:
    return statistics.median(s[key] for s in samples)


def main() -> None:
    from planner.sweep import cells_of, parse_range
    from silvia.scenario import load_scenario
    from silvia.sweep.engine import dask_client

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--s-mu", default="1.1:1.7:3")
    ap.add_argument("--s-tau", default="1.8:2.4:3")
    ap.add_argument("--starts", type=int, default=4)
    ap.add_argument("--cases", default="1,2,cold,settle",
                    help="which samples to take: 1 and 2 workers, 1 worker cold, 1 worker with the settle flags")
    args = ap.parse_args()
    wanted = set(args.cases.split(","))
    scenario = load_scenario("parallel-wall").with_settings(starts=args.starts)
    cells = cells_of(parse_range(args.s_mu, "--s-mu"), parse_range(args.s_tau, "--s-tau"))
    load0 = os.getloadavg()
    print(f"grid {args.s_mu} x {args.s_tau} = {len(cells)} cells, {args.starts} starts per cell, "
          f"{args.repeats} repeats; {os.cpu_count()} CPUs, load average {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}")
    samples: dict[str, list[dict[str, float]]] = {"1 worker": [], "2 workers": [], "1 worker, cold": [],
                                                  "1 worker, settle warm": []}
    t0 = time.perf_counter()
    with dask_client(None, 1) as c1:
        start1 = time.perf_counter() - t0
        t0 = time.perf_counter()
        with dask_client(None, 2) as c2:
            start2 = time.perf_counter() - t0
            c1.run(lambda: None)
            c2.run(lambda: None)
            for rep in range(args.repeats):
                for case, name, client, warm, settle in (("1", "1 worker", c1, True, False),
                                                         ("2", "2 workers", c2, True, False),
                                                         ("cold", "1 worker, cold", c1, False, False),
                                                         ("settle", "1 worker, settle warm", c1, True, True)):
                    if case not in wanted:
                        continue
                    s = _sample(client, scenario, cells, warm, settle)
                    samples[name].append(s)
                    print(f"  sample {rep + 1} {name:<15} {s['wall']:7.2f} s wall  {s['cells_per_s']:6.3f} cells/s  "
                          f"worker CPU {s['worker_cpu']:6.2f} s  task CPU {s['task_cpu']:6.2f} s  "
                          f"{int(s['iterations'])} iterations ({int(s['tried_iterations'])} in {int(s['tried'])} tries, "
                          f"{int(s['won'])} cells won by a try)  {int(s['safe'])} safe  {int(s['builds'])} solver builds  "
                          f"load {os.getloadavg()[0]:.2f}", flush=True)
    load1 = os.getloadavg()
    print(f"\ncluster start: 1 worker {start1:.2f} s, 2 workers {start2:.2f} s (once per sweep)")
    print(f"{'case':<16}{'wall s':>9}{'cells/s':>10}{'worker CPU s':>14}{'task CPU s':>12}{'iterations':>12}"
          f"{'in tries':>10}{'won':>5}")
    for name, ss in samples.items():
        if not ss:
            continue
        print(f"{name:<16}{_median(ss, 'wall'):9.2f}{_median(ss, 'cells_per_s'):10.3f}{_median(ss, 'worker_cpu'):14.2f}"
              f"{_median(ss, 'task_cpu'):12.2f}{_median(ss, 'iterations'):12.0f}{_median(ss, 'tried_iterations'):10.0f}"
              f"{_median(ss, 'won'):5.0f}")
    one, two, cold = samples["1 worker"], samples["2 workers"], samples["1 worker, cold"]
    st = samples["1 worker, settle warm"]
    if one and two:
        print(f"speed-up 1 -> 2 workers (cells/s, medians): {_median(two, 'cells_per_s') / _median(one, 'cells_per_s'):.2f}x "
              f"(the cells' own searches are independent; a round of tries waits for a cell's neighbours)")
    if one and cold:
        print(f"basin propagation against cold (1 worker, medians): iterations {_median(cold, 'iterations'):.0f} -> "
              f"{_median(one, 'iterations'):.0f} ({_median(cold, 'iterations') / _median(one, 'iterations'):.2f}x), "
              f"task CPU {_median(cold, 'task_cpu'):.2f} -> {_median(one, 'task_cpu'):.2f} s "
              f"({_median(cold, 'task_cpu') / _median(one, 'task_cpu'):.2f}x)")
    if one and st:
        print(f"tries from IPOPT's default point -> from the neighbour's point itself (WARM_SETTLE and "
              f"WARM_POLISH_SETTLED; 1 worker, medians): iterations {_median(one, 'iterations'):.0f} -> "
              f"{_median(st, 'iterations'):.0f}, task CPU {_median(one, 'task_cpu'):.2f} -> {_median(st, 'task_cpu'):.2f} s, "
              f"safe cells {_median(one, 'safe'):.0f} -> {_median(st, 'safe'):.0f}")
    print(f"load average at the end {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}")


if __name__ == "__main__":
    main()
