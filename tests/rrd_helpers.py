"""Reading .rrd recordings back with rerun's own loader (no viewer, no server)."""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import rerun as rr


def read_rrd(path: Path) -> dict[str, list[dict[str, list[Any]]]]:
    """entity path (without the leading '/') -> its non-static chunks as {column: values}."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a file without footer (killed writer) warns; we read it anyway
        chunks = rr.chunk.RrdReader(str(path)).stream().to_chunks()
    out: dict[str, list[dict[str, list[Any]]]] = {}
    for c in chunks:
        key = c.entity_path.lstrip("/")
        out.setdefault(key, [])
        if c.is_static:
            continue
        rb = c.to_record_batch()
        out[key].append({n: rb.column(n).to_pylist() for n in rb.schema.names if n != "log_time"})
    return out


def column(rrd: dict[str, list[dict[str, list[Any]]]], entity: str, name: str) -> list[Any]:
    """All values of one column of an entity, in time order of ``name``'s timeline if it is one."""
    rows: list[Any] = []
    for chunk in rrd.get(entity, []):
        rows.extend(chunk.get(name, []))
    return rows


def rows(rrd: dict[str, list[dict[str, list[Any]]]], entity: str, timeline: str, comp: str) -> list[tuple[Any, Any]]:
    """(time point, component value) pairs of an entity, sorted by time."""
    out: list[tuple[Any, Any]] = []
    for chunk in rrd.get(entity, []):
        if timeline in chunk and comp in chunk:
            out.extend(zip(chunk[timeline], chunk[comp]))
    return sorted(out, key=lambda x: x[0])
