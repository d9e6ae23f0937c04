"""Shared by the daemon tests (imported by name: the test folder is on sys.path)."""

from __future__ import annotations

import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def daemon_env(tmp: Path) -> dict[str, str]:
    """A subprocess environment: this tree first, private runtime and rerun analytics folders."""
    return {**os.environ, "PYTHONPATH": str(ROOT), "XDG_RUNTIME_DIR": str(tmp / "run"),
            "XDG_CONFIG_HOME": str(tmp / "cfg"), "XDG_DATA_HOME": str(tmp / "data")}
