"""The exit codes are defined once (silvia.exit_codes) and every subcommand returns them."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from silvia import cli
from silvia.exit_codes import ExitCode

REPO = Path(__file__).resolve().parents[1]


def test_documented_values() -> None:
    assert [int(c) for c in ExitCode] == [0, 1, 2, 3, 130, 141]


def test_commands_return_named_codes_not_literals() -> None:
    """A literal ``return 2`` in a handler would drift from the table; handlers use silvia.exit_codes."""
    offenders = []
    for path in sorted((REPO / "silvia" / "commands").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef) and node.name in ("run", "_main"):
                for ret in ast.walk(node):
                    if isinstance(ret, ast.Return) and isinstance(ret.value, ast.Constant) \
                            and isinstance(ret.value.value, int):
                        offenders.append(f"{path.name}:{ret.lineno}")
    assert not offenders, offenders
    assert not (REPO / "drivers" / "commands").exists(), "the CLI has one home: silvia/commands/"


def test_interrupt_exits_130(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    from silvia.commands import verify_cmd

    def interrupted(args: object) -> int:
        raise KeyboardInterrupt

    monkeypatch.setattr(verify_cmd, "run", interrupted)
    assert cli.main(["verify", "x.yaml"]) == ExitCode.INTERRUPTED
    assert "interrupted" in capsys.readouterr().err
