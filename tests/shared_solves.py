"""Solves shared by the whole test session: one `silvia plan` (or one free search) per distinct input.

Why: the same plan was solved in many modules (the parallel-wall tripod in nine, its 3-start
search in three, the ground-walk-tripod search in two). Tests that execute, record, serve or
mutate a plan need the plan, not another solve of it; the tests whose subject is the solve itself
call the planner directly. Every caller gets its own copy (a new file, a deep copy of a search),
so no test can change what another one reads, and the first caller's solve asserts what the
original fixture asserted (exit 0, a plan written).

This is the test session's memo (a module-level dict, like a session fixture), not product state.
"""

from __future__ import annotations

import copy
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = ["Search", "plan_file", "search"]

_PLAN_FILES: dict[tuple[str, ...], bytes] = {}   # (scenario, *options) -> the plan file `silvia plan` wrote
_SEARCHES: dict[tuple[str, int, int], "Search"] = {}


def plan_file(dest_dir: Path, scenario: str, *options: str) -> Path:
    """``silvia plan SCENARIO OPTIONS -o DEST_DIR/SCENARIO.yaml --quiet`` (exit 0), solved once per
    session for each (scenario, options): later calls get a byte copy of the first call's file."""
    options = tuple(o for o in options if o != "--quiet")
    key = (scenario, *options)
    if key not in _PLAN_FILES:
        from silvia.cli import main

        with tempfile.TemporaryDirectory(prefix="shared-plan-") as d:
            out = Path(d) / f"{scenario}.yaml"
            rc = main(["plan", scenario, *options, "-o", str(out), "--quiet"])
            assert rc == 0 and out.exists(), f"silvia plan {' '.join(key)} -> exit {rc}"
            _PLAN_FILES[key] = out.read_bytes()
    dest = Path(dest_dir) / f"{scenario}.yaml"
    dest.write_bytes(_PLAN_FILES[key])
    return dest


@dataclass
class Search:
    """A free search as `silvia plan NAME --starts N` runs it: the scenario, the planner's result
    and the selection (verified, measured, ranked)."""

    scenario: Any
    result: Any
    selection: Any

    def write_recommended(self, path: Path) -> Path:
        """The file `silvia plan` writes for this search (its recommended candidate), as it writes it."""
        from planner.export import plan_from_candidate
        from silvia.plan import write_plan

        assert self.selection.best is not None, "the search recommends no plan"
        return write_plan(plan_from_candidate(self.scenario, self.result, self.selection.best.candidate), path)


def search(scenario: str, *, starts: int, workers: int = 2) -> Search:
    """``select_candidates(sc, plan_transition(sc, workers=workers))`` for the bundled scenario with
    ``starts`` starts, solved once per session; each call returns a deep copy."""
    key = (scenario, starts, workers)
    if key not in _SEARCHES:
        from planner.select import select_candidates
        from planner.solve import plan_transition
        from silvia.scenario import load_scenario

        sc = load_scenario(scenario).with_settings(starts=starts)
        res = plan_transition(sc, workers=workers)
        _SEARCHES[key] = Search(sc, res, select_candidates(sc, res))
    return copy.deepcopy(_SEARCHES[key])
