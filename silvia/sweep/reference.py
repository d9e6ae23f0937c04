"""The sequences the paper reports at given safety factors (``silvia/config/paper-sequences.yaml``).

Marked on the sweep map so the measured regions can be read against the paper's points. Kept in a
data file, not in code: they are the paper's numbers, per scenario."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from silvia.yamlio import Validator, load_yaml_file

__all__ = ["PAPER_SEQUENCES_FILE", "SCHEMA", "PaperPoint", "paper_points"]

SCHEMA = "silvia-paper-sequences/1"
PAPER_SEQUENCES_FILE = Path(__file__).resolve().parents[1] / "config" / "paper-sequences.yaml"


@dataclass(frozen=True)
class PaperPoint:
    s_mu: float
    s_tau: float
    sequence: str
    note: str


def paper_points(scenario_name: str, path: Path = PAPER_SEQUENCES_FILE) -> list[PaperPoint]:
    """The paper's points for this scenario (none when the paper reports none for it)."""
    data = load_yaml_file(path, expect_schema=SCHEMA)
    v = Validator(data, source=str(path))
    v.reject_unknown(["schema", "scenarios"])
    scen = v.child("scenarios")
    if not scen.has(scenario_name):
        return []
    out = []
    entries = scen.child(scenario_name)
    for k in range(len(entries.sequence())):
        e = entries.child(k)
        e.reject_unknown(["s_mu", "s_tau", "sequence", "note"])
        out.append(PaperPoint(e.number("s_mu", positive=True), e.number("s_tau", positive=True),
                              e.string("sequence"), e.text("note")))
    return out
