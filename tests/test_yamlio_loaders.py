"""libyaml and the pure-Python loader must read every silvia file identically (issue 8 speed)."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from silvia import yamlio
from silvia.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]
DATA = sorted(p for d in ("silvia", "tests/corpus") for p in (ROOT / d).rglob("*.yaml"))

pytestmark = pytest.mark.skipif(yamlio._StrictCLoader is None, reason="PyYAML built without libyaml")


def _python_load(text: str):
    loader = yamlio._StrictLoader(text)
    try:
        return loader.get_single_data()
    finally:
        loader.dispose()


def _outcome(text: str):
    try:
        return ("ok", yamlio.parse_yaml_text(text, source="f.yaml"))
    except ConfigError:
        return ("error", None)


@pytest.mark.parametrize("path", DATA, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_data_file_reads_the_same_with_libyaml(path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Same data, or refused by both (syntax messages differ between the two parsers)."""
    text = path.read_text(encoding="utf-8", errors="replace")
    with_libyaml = _outcome(text)
    monkeypatch.setattr(yamlio, "_StrictCLoader", None)
    assert with_libyaml == _outcome(text)
    if "corpus" not in path.parts:
        assert with_libyaml[0] == "ok"        # every bundled file reads


def test_duplicate_keys_are_refused_by_the_libyaml_path() -> None:
    with pytest.raises(ConfigError, match="duplicate key"):
        yamlio.parse_yaml_text("a: 1\nb: 2\na: 3\n", source="f.yaml")


def test_deep_nesting_is_refused_before_libyaml_composes_it() -> None:
    with pytest.raises(ConfigError, match="nested deeper than"):
        yamlio.parse_yaml_text("[" * 5000 + "]" * 5000, source="f.yaml")
    with pytest.raises(ConfigError, match="nested deeper than"):
        yamlio.parse_yaml_text("[" * 40 + "]" * 40, source="f.yaml")


values = st.recursive(
    st.none() | st.booleans() | st.integers(-10**12, 10**12) | st.floats(allow_nan=False) | st.text(max_size=8),
    lambda kids: st.lists(kids, max_size=4) | st.dictionaries(st.text(max_size=6), kids, max_size=4),
    max_leaves=15)


@settings(max_examples=150, deadline=None, derandomize=True)
@given(values, st.booleans())
def test_libyaml_and_python_agree_on_dumped_documents(value, flow: bool) -> None:
    text = yaml.safe_dump({"v": value}, default_flow_style=flow, allow_unicode=True)
    assert yamlio.parse_yaml_text(text, source="f.yaml") == _python_load(text)
