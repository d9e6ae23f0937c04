"""`silvia sweep`: grid parsing, the cell logic (warm starts, one solver), the Dask run and its files."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import pytest

from planner.sweep import SweepRow, cells_of, changes_along, neighbours, parse_range, read_table, run_inline, table_csv
from silvia.cli import main
from silvia.scenario import load_scenario

GRID_MU = (1.1, 1.5)
GRID_TAU = (1.8, 2.4)
STARTS = 2


# -- grid parsing -----------------------------------------------------------------------------------
def test_range_gives_n_values_from_a_to_b() -> None:
    assert parse_range("1.1:3:3", "--s-mu") == pytest.approx((1.1, 2.05, 3.0))
    assert parse_range("1.8:1.8:1", "--s-tau") == (1.8,)


@pytest.mark.parametrize("text,words", [
    ("1:2", "A:B:N"), ("a:2:3", "must be numbers"), ("1:2:x", "whole number"), ("1:2:2.5", "whole number"),
    ("0:2:3", "> 0"), ("-1:2:3", "> 0"), ("1:nan:3", "finite"), ("2:1:3", "must not exceed"),
    ("1:2:1", "one value needs A = B"), ("1:1:3", "gives one value"), ("1:2:0", "between 1 and"),
    ("1:2:101", "between 1 and"), ("1:2:3:4", "A:B:N"),
])
def test_bad_range_is_refused_with_the_flag_and_the_fix(text: str, words: str) -> None:
    with pytest.raises(ValueError) as e:
        parse_range(text, "--s-mu")
    assert "--s-mu" in str(e.value) and words in str(e.value)


def test_bad_flags_exit_2_before_anything_runs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    base = ["sweep", "parallel-wall", "--s-tau", "1.8:1.8:1", "-o", str(tmp_path)]
    for argv, words in [
        (base + ["--s-mu", "2:1:3"], "--s-mu '2:1:3': A must not exceed B"),
        (base + ["--s-mu", "1:2:2", "--workers", "0"], "--workers must be between"),
        (base + ["--s-mu", "1:2:2", "--scheduler", "nohost"], "not a Dask scheduler address"),
        (base + ["--s-mu", "1:2:2", "--scheduler", "tcp://h:1", "--workers", "2"], "not allowed with"),
    ]:
        with pytest.raises(SystemExit) as e:
            main(argv)
        assert e.value.code == 2
        assert words in capsys.readouterr().err
    assert main(["sweep", "parallel-wall", "--s-mu", "1:2:2", "--s-tau", "1:1:1", "-o", str(tmp_path / "no")]) == 2
    assert "folder does not exist" in capsys.readouterr().err
    (tmp_path / "sweep.csv").write_text("earlier sweep\n")
    assert main(["sweep", "parallel-wall", "--s-mu", "1:2:2", "--s-tau", "1:1:1", "-o", str(tmp_path)]) == 2
    assert "--force" in capsys.readouterr().err
    assert (tmp_path / "sweep.csv").read_text() == "earlier sweep\n"  # nothing overwritten
    assert not (tmp_path / "sweep.png").exists()


def test_an_unreachable_scheduler_is_a_clear_error(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    import silvia.sweep.engine as engine

    monkeypatch.setattr(engine, "CONNECT_TIMEOUT_S", 1.0)
    code = main(["sweep", "parallel-wall", "--s-mu", "1.1:1.1:1", "--s-tau", "1.8:1.8:1", "-q",
                 "--scheduler", "tcp://127.0.0.1:9", "-o", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2
    assert "--scheduler tcp://127.0.0.1:9: no Dask scheduler answered" in err and "dask scheduler" in err
    assert list(tmp_path.iterdir()) == []


def test_a_scheduler_without_workers_is_a_clear_error(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    from distributed import LocalCluster

    import silvia.sweep.engine as engine

    monkeypatch.setattr(engine, "CONNECT_TIMEOUT_S", 1.0)
    with LocalCluster(n_workers=0, processes=False, protocol="tcp", dashboard_address=":0") as cluster:
        code = main(["sweep", "parallel-wall", "--s-mu", "1.1:1.1:1", "--s-tau", "1.8:1.8:1", "-q",
                     "--scheduler", cluster.scheduler_address, "-o", str(tmp_path)])
    assert code == 2
    assert "has no workers" in capsys.readouterr().err and list(tmp_path.iterdir()) == []


# -- neighbours -------------------------------------------------------------------------------------
def test_a_cell_tries_the_plans_of_the_cells_one_step_away_on_either_side() -> None:
    cells = cells_of((1.0, 2.0, 3.0), (1.0, 2.0))
    grid = {(c.i, c.j) for c in cells}
    by = {(c.i, c.j): c for c in cells}
    assert sorted(neighbours(by[(1, 0)], grid)) == [(0, 0), (1, 1), (2, 0)]
    assert sorted(neighbours(by[(0, 1)], grid)) == [(0, 0), (1, 1)]
    assert all((c.i, c.j) in neighbours(by[k], grid) for c in cells for k in neighbours(c, grid))  # symmetric


# -- the cell logic, in this process ----------------------------------------------------------------
@pytest.fixture(scope="module")
def scenario():  # type: ignore[no-untyped-def]
    return load_scenario("parallel-wall").with_settings(starts=STARTS)


@pytest.fixture(scope="module")
def warm_rows(scenario) -> list[SweepRow]:  # type: ignore[no-untyped-def]
    return [r.row for r in run_inline(scenario, cells_of(GRID_MU, GRID_TAU))]


def test_a_cell_means_what_silvia_plan_does(warm_rows: list[SweepRow]) -> None:
    by = {(r.s_mu, r.s_tau): r for r in warm_rows}
    nominal = by[(1.1, 1.8)]
    assert (nominal.status, nominal.sequence, nominal.safe) == ("safe", "3-3", True)  # silvia plan's tripod
    assert nominal.min_margin >= 0.1 and nominal.lifted.count("/") == 1
    for r in warm_rows:  # a fragile cell is flagged, never called safe
        assert r.safe == (r.status == "safe")
        if r.status == "unsafe":
            assert r.sequence and r.min_margin < 0.1
        if r.status != "infeasible":
            assert r.cheapest_cost <= r.cost + 1e-9  # the cost-only winner is never dearer than the one shown


def test_each_cell_keeps_its_own_search_and_one_solver_serves_the_grid(scenario, warm_rows: list[SweepRow]) -> None:  # type: ignore[no-untyped-def]
    assert [r.built_problem for r in warm_rows].count(True) == 1  # one solver for the whole grid
    cold = {(r.row.s_mu, r.row.s_tau): r for r in run_inline(scenario, cells_of(GRID_MU, GRID_TAU), warm=False)}
    for r in warm_rows:  # the neighbours' plans only add: never a dearer winner than the cell's own search
        c = cold[(r.s_mu, r.s_tau)].row
        assert r.cheapest_cost <= c.cheapest_cost + 1e-9 and (r.safe or not c.safe)
        assert r.iterations == c.iterations + r.warm_iterations and r.converged == c.converged
    assert all(r.row.warm_points == 0 and r.row.warm_from == "" for r in cold.values())


LINE_TAU = (1.8, 3.0)  # at S_mu 1.1: the 2-4 wins at 3.0 by cost alone, the cell at 1.8 does not find it itself


@pytest.fixture(scope="module")
def line_rows(scenario) -> list[SweepRow]:  # type: ignore[no-untyped-def]
    return [r.row for r in run_inline(scenario, cells_of((1.1,), LINE_TAU))]


def test_the_map_does_not_depend_on_the_order_of_the_cells(scenario, line_rows: list[SweepRow]) -> None:  # type: ignore[no-untyped-def]
    """With two starts the cell-after-cell warm start found the 2-4 at S_tau 3.0 only when 3.0 was solved
    first; walked up from 1.8 it reported a 3-3 costing 0.012 more (1.8716 against 1.8600)."""
    down = {(r.row.s_mu, r.row.s_tau): r.row for r in run_inline(scenario, cells_of((1.1,), LINE_TAU[::-1]))}
    for r in line_rows:
        d = down[(r.s_mu, r.s_tau)]
        assert (r.status, r.sequence, r.cheapest_sequence, r.found) == (d.status, d.sequence, d.cheapest_sequence, d.found)
        assert math.isclose(r.cheapest_cost, d.cheapest_cost, rel_tol=1e-9)
    at18, at3 = sorted(line_rows, key=lambda r: r.s_tau)
    assert at3.cheapest_sequence == "2-4" and at3.cheapest_cost < 1.865  # the cell's own search's 2-4 is kept
    assert at18.warm_points > 0 and "2-4" in at18.found.split(";")  # 3.0's 2-4, tried at 1.8, holds there


def test_a_neighbours_plan_wins_where_the_cells_own_search_missed_the_cheaper_basin(scenario) -> None:  # type: ignore[no-untyped-def]
    """One start: at S_tau 4.2 it ends in a 4-2 (1.8950); the 2-4 that S_tau 3.6's start found, tried at 4.2,
    holds there and is cheaper (1.8676, what four starts find at 4.2 on their own)."""
    rows = {r.row.s_tau: r.row for r in run_inline(scenario.with_settings(starts=1), cells_of((1.1,), (3.6, 4.2)))}
    at42 = rows[4.2]
    assert (at42.cheapest_sequence, at42.warm_from) == ("2-4", "1.1/3.6") and at42.cheapest_cost < 1.87
    assert "4-2" in at42.found.split(";") and at42.warm_points >= 1 and at42.converged == 1


def _row(s_mu: float, s_tau: float, seq: str, safe: bool) -> SweepRow:
    status = "safe" if safe else ("unsafe" if seq else "infeasible")
    cost = 1.8 if seq else math.nan
    return SweepRow(s_mu, s_tau, status, seq, "", cost, 0.3 if safe else 0.0, safe, "", seq, cost,
                    0.0, seq, 2, 2 if seq else 0, 100, 1.0, 0.1, 1.1, False, "", 0, "w")


def test_changes_along_the_line_nearest_the_asked_factor() -> None:
    rows = [_row(1.0, 1.0, "3-3", True), _row(2.0, 1.0, "3-3", True), _row(3.0, 1.0, "4-2", False),
            _row(4.0, 1.0, "", False), _row(1.0, 2.0, "2-4", False), _row(2.0, 2.0, "3-3", True),
            _row(3.0, 2.0, "3-3", True), _row(4.0, 2.0, "3-3", True)]
    assert changes_along(rows, s_tau=1.2) == [(2.0, 3.0, "3-3", "4-2 (fragile)"), (3.0, 4.0, "4-2 (fragile)",
                                                                                    "infeasible")]
    assert changes_along(rows, s_tau=1.2, cheapest=True) == [(2.0, 3.0, "3-3", "4-2"), (3.0, 4.0, "4-2", "infeasible")]
    assert changes_along(rows, s_mu=1.0) == [(1.0, 2.0, "3-3", "2-4 (fragile)")]
    assert changes_along(rows, s_tau=1.9) == [(1.0, 2.0, "2-4 (fragile)", "3-3")]
    with pytest.raises(ValueError):
        changes_along(rows)


def test_the_picture_marks_fragile_and_infeasible_cells_and_the_paper_points(tmp_path: Path) -> None:
    from matplotlib.image import imread

    from silvia.sweep.picture import render_map
    from silvia.sweep.reference import paper_points

    rows = [_row(1.0, 1.0, "3-3", True), _row(2.0, 1.0, "4-2", False), _row(1.0, 2.0, "", False),
            _row(2.0, 2.0, "4-4", False)]
    points = paper_points("parallel-wall")
    assert [p.sequence for p in points] == ["3-3", "4-2", "2-4"]
    out = render_map(rows, tmp_path / "map.png", title="t", margin_limit=0.1, points=points)
    img = imread(out)
    assert img.ndim == 3 and img.shape[1] > img.shape[0] > 300


# -- one real distributed run ---------------------------------------------------------------------------
def test_sweep_on_a_local_dask_cluster_writes_the_table_and_the_picture(
        tmp_path: Path, line_rows: list[SweepRow], capsys: pytest.CaptureFixture[str]) -> None:
    from matplotlib.image import imread

    code = main(["sweep", "parallel-wall", "--s-mu", "1.1:1.1:1", "--s-tau", f"{LINE_TAU[0]}:{LINE_TAU[1]}:2",
                 "--starts", str(STARTS), "--workers", "1", "-q", "-o", str(tmp_path)])
    out = capsys.readouterr().out
    assert code == 0, out
    with open(tmp_path / "sweep.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [(float(r["s_mu"]), float(r["s_tau"])) for r in rows] == [(1.1, 1.8), (1.1, 3.0)]
    inline = {(r.s_mu, r.s_tau): r for r in line_rows}
    for r in rows:  # the distributed engine answers what the inline one does, cell by cell, tries included
        ref = inline[(float(r["s_mu"]), float(r["s_tau"]))]
        assert (r["status"], r["sequence"], r["warm_from"], r["found"]) == (ref.status, ref.sequence, ref.warm_from,
                                                                          ref.found)
        assert math.isclose(float(r["cost"]), ref.cost, rel_tol=1e-5)
        assert (int(r["warm_points"]), int(r["iterations"])) == (ref.warm_points, ref.iterations)
        assert r["worker"].startswith("tcp://")
    assert [r["built_problem"] for r in rows].count("True") == 1  # the worker built its solver once
    img = imread(tmp_path / "sweep.png")
    assert img.ndim == 3 and img.shape[0] > 300 and img.shape[1] > 600
    assert "2 cells" in out and "cells/s" in out
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no temporary left behind


def test_table_has_one_row_per_cell_and_blank_numbers_when_infeasible() -> None:
    row = _row(2.0, 3.0, "", False)
    text = table_csv([row, SweepRow(**{**row.__dict__, "s_mu": 1.0})])
    lines = text.splitlines()
    assert len(lines) == 3 and lines[1].startswith("1,3,infeasible") and ",nan" not in text
    back = read_table(text)
    assert [(r.s_mu, r.status, r.safe, r.iterations) for r in back] == [(1.0, "infeasible", False, 100),
                                                                          (2.0, "infeasible", False, 100)]
    assert math.isnan(back[0].cost) and table_csv(back) == text
    with pytest.raises(ValueError, match="line 2: safe must be True or False"):
        read_table(text.replace(",False,", ",maybe,", 1))
    with pytest.raises(ValueError, match="not a sweep table"):
        read_table("a,b\n1,2\n")
