"""The malformed-input corpus: every bad file is exit 2 with a message naming the file and the
field, and never a traceback.

Layout: ``tests/corpus/<kind>/COMMAND`` holds the ``silvia`` arguments with ``{file}`` (and
``{corpus}`` for this folder, where ``base_plan.yaml`` is a valid plan); every
``*.yaml`` beside it is one case whose header says ``# expect-field: <field>``. A new file kind
(calibration, executor config, ...) is a new folder: this test picks it up unchanged.
Regenerate the bundled cases with ``tests/corpus/generate.py``.

Nothing may start: the emulator's ``start`` and the planner's solve are replaced by a tripwire, so
a case that is wrongly accepted fails here instead of serving a bus or solving for minutes.
"""

from __future__ import annotations

import shlex
import traceback
from pathlib import Path

import pytest

from silvia import cli
from silvia.exit_codes import EXIT_BAD_INPUT

CORPUS = Path(__file__).resolve().parent / "corpus"
CASES = sorted(p for p in CORPUS.glob("*/*.yaml"))


def _expected_field(path: Path) -> str:
    for line in path.read_text(errors="replace").splitlines()[:5]:
        if line.startswith("# expect-field:"):
            return line.split(":", 1)[1].strip()
    raise AssertionError(f"{path}: no '# expect-field:' header")


class Accepted(Exception):
    """A corpus file got past validation."""


@pytest.fixture
def tripwires(monkeypatch: pytest.MonkeyPatch) -> None:
    from drivers.emulator.bus import BusEmulator

    def refuse(*args: object, **kwargs: object) -> None:
        raise Accepted("the file was accepted: validation let it through")

    monkeypatch.setattr(BusEmulator, "start", refuse)
    import planner.solve

    monkeypatch.setattr(planner.solve, "plan_transition", refuse)


def test_corpus_is_large_enough() -> None:
    kinds = {p.parent.name for p in CASES}
    assert len(CASES) >= 100 and {"robot", "servo_map", "scenario", "plan", "emulator_faults"} <= kinds
    for kind in kinds:
        assert (CORPUS / kind / "COMMAND").is_file(), f"corpus folder {kind} has no COMMAND file"


@pytest.mark.parametrize("case", CASES, ids=[f"{p.parent.name}/{p.stem}" for p in CASES])
def test_malformed_file_is_exit_2_naming_file_and_field(case: Path, tripwires: None,
                                                        capsys: pytest.CaptureFixture[str]) -> None:
    template = (case.parent / "COMMAND").read_text().strip()
    argv = [a.replace("{file}", str(case)).replace("{corpus}", str(CORPUS)) for a in shlex.split(template)]
    try:
        code = cli.main(argv)
    except Accepted as e:
        pytest.fail(f"{case.name}: {e}")
    except BaseException as e:  # noqa: BLE001 - any escape is the bug this test is for
        pytest.fail(f"{case.name}: {type(e).__name__} escaped the CLI:\n{traceback.format_exc()}")
    out = capsys.readouterr()
    text = out.err + out.out
    assert "Traceback" not in text
    assert code == EXIT_BAD_INPUT, f"exit {code}, expected 2; output:\n{text}"
    assert str(case) in text, f"the message does not name the file:\n{text}"
    field = _expected_field(case)
    assert field in text, f"the message does not name the field {field!r}:\n{text}"
