"""Reading and writing schema-versioned YAML with validation errors that name the field.

Every data file of the project (robot, scenario, servo map, calibration, plan) goes through
:func:`load_yaml_file` (yaml.safe_load only) and :func:`atomic_write_text` (temporary file in
the same folder, fsync, rename) so that a crash never leaves a half-written file.
"""

from __future__ import annotations

import hashlib
import math
import os
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from silvia.errors import ConfigError

__all__ = [
    "Validator",
    "atomic_write_text",
    "dump_yaml",
    "file_sha256",
    "load_yaml_file",
]


def load_yaml_file(path: str | os.PathLike[str], *, expect_schema: str | None = None) -> dict[str, Any]:
    """Read a YAML mapping with ``yaml.safe_load``.

    With ``expect_schema`` (for example ``"silvia-robot/1"``) the file's ``schema`` (or
    ``format``) field must name that schema family and a supported major version.
    """
    p = Path(path)
    if not p.exists():
        raise ConfigError(f"file not found: {p}", source=str(p))
    if p.is_dir():
        raise ConfigError(f"{p} is a folder, expected a YAML file", source=str(p))
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise ConfigError(f"cannot read file: {e}", source=str(p)) from e
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(e, "problem", None) or str(e)
        raise ConfigError(f"malformed YAML{where}: {problem}", source=str(p)) from e
    if not isinstance(data, dict):
        raise ConfigError(
            f"expected a YAML mapping at the top level, got {type(data).__name__}", source=str(p)
        )
    if expect_schema is not None:
        check_schema(data, expect_schema, source=str(p))
    return data


def check_schema(data: Mapping[str, Any], expected: str, *, source: str | None = None) -> None:
    """Check ``schema: family/major`` (or ``format:``) against ``expected``."""
    key = "format" if "format" in data and "schema" not in data else "schema"
    got = data.get(key)
    if got is None:
        raise ConfigError(f"missing schema version; add '{key}: {expected}'", source=source, field=key)
    if not isinstance(got, str) or "/" not in got:
        raise ConfigError(f"expected '{expected}', got {got!r}", source=source, field=key)
    fam, _, ver = got.partition("/")
    efam, _, ever = expected.partition("/")
    if fam != efam:
        raise ConfigError(f"this is a '{fam}' file, expected '{efam}'", source=source, field=key)
    if ver != ever:
        raise ConfigError(
            f"schema version {ver} is not supported by this version of silvia (supports {ever})",
            source=source,
            field=key,
        )


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` to ``path`` atomically: temporary file beside it, fsync, rename."""
    p = Path(path)
    folder = p.parent if str(p.parent) else Path(".")
    if not folder.exists():
        raise ConfigError(f"folder {folder} does not exist; create it first", source=str(p))
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return p


def dump_yaml(data: Any) -> str:
    """YAML text with keys in insertion order (block style, readable floats)."""
    return yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=100)


def file_sha256(path: str | os.PathLike[str]) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


class Validator:
    """Typed access to a parsed YAML mapping; every error names the source file and field path.

    ``v = Validator(data, source="silvia.yaml")``; ``v.number("mass", positive=True)``;
    ``v.child("legs").child("LF")``.
    """

    def __init__(self, data: Any, *, source: str | None = None, path: str = ""):
        self.data = data
        self.source = source
        self.path = path

    # -- navigation -------------------------------------------------------------------------
    def _field(self, key: str | int) -> str:
        if isinstance(key, int):
            return f"{self.path}[{key}]"
        return f"{self.path}.{key}" if self.path else str(key)

    def error(self, message: str, key: str | int | None = None) -> ConfigError:
        return ConfigError(message, source=self.source, field=self._field(key) if key is not None else (self.path or None))

    def mapping(self) -> Mapping[str, Any]:
        if not isinstance(self.data, Mapping):
            raise self.error(f"expected a mapping, got {type(self.data).__name__}")
        return self.data

    def has(self, key: str) -> bool:
        return key in self.mapping() and self.mapping()[key] is not None

    def raw(self, key: str, default: Any = ..., ) -> Any:
        m = self.mapping()
        if key not in m or m[key] is None:
            if default is ...:
                raise self.error("missing required field", key)
            return default
        return m[key]

    def child(self, key: str | int) -> "Validator":
        if isinstance(key, int):
            seq = self.sequence()
            return Validator(seq[key], source=self.source, path=self._field(key))
        return Validator(self.raw(key), source=self.source, path=self._field(key))

    def sequence(self, *, length: int | None = None, min_length: int = 0) -> Sequence[Any]:
        if not isinstance(self.data, Sequence) or isinstance(self.data, (str, bytes)):
            raise self.error(f"expected a list, got {type(self.data).__name__}")
        if length is not None and len(self.data) != length:
            raise self.error(f"expected {length} entries, got {len(self.data)}")
        if len(self.data) < min_length:
            raise self.error(f"expected at least {min_length} entries, got {len(self.data)}")
        return self.data

    def items(self) -> list[tuple[str, "Validator"]]:
        return [(str(k), Validator(v, source=self.source, path=self._field(str(k)))) for k, v in self.mapping().items()]

    def reject_unknown(self, allowed: Sequence[str]) -> None:
        """Refuse misspelt keys: an unknown field is an error, not silently ignored."""
        extra = [k for k in self.mapping() if k not in allowed]
        if extra:
            raise self.error(f"unknown field(s) {extra}; allowed: {sorted(allowed)}")

    # -- scalars ----------------------------------------------------------------------------
    @staticmethod
    def _to_float(value: Any) -> float | None:
        if isinstance(value, bool):
            return None
        if isinstance(value, (int, float)):
            return float(value)
        if isinstance(value, str) and value.strip().lower() in {".nan", "nan"}:
            return math.nan
        return None

    def as_number(self, *, positive: bool = False, nonnegative: bool = False,
                  minimum: float | None = None, maximum: float | None = None) -> float:
        x = self._to_float(self.data)
        if x is None:
            raise self.error(f"expected a number, got {self.data!r}")
        if not math.isfinite(x):
            raise self.error(f"must be a finite number, got {x}")
        if positive and x <= 0:
            raise self.error(f"must be > 0, got {x:g}")
        if nonnegative and x < 0:
            raise self.error(f"must be >= 0, got {x:g}")
        if minimum is not None and x < minimum:
            raise self.error(f"must be >= {minimum:g}, got {x:g}")
        if maximum is not None and x > maximum:
            raise self.error(f"must be <= {maximum:g}, got {x:g}")
        return x

    def number(self, key: str, default: float | None = None, **kw: Any) -> float:
        if default is not None and not self.has(key):
            return float(default)
        return self.child(key).as_number(**kw)

    def integer(self, key: str, default: int | None = None, *, minimum: int | None = None,
                maximum: int | None = None) -> int:
        if default is not None and not self.has(key):
            return default
        c = self.child(key)
        if isinstance(c.data, bool) or not isinstance(c.data, int):
            raise c.error(f"expected an integer, got {c.data!r}")
        if minimum is not None and c.data < minimum:
            raise c.error(f"must be >= {minimum}, got {c.data}")
        if maximum is not None and c.data > maximum:
            raise c.error(f"must be <= {maximum}, got {c.data}")
        return int(c.data)

    def boolean(self, key: str, default: bool | None = None) -> bool:
        if default is not None and not self.has(key):
            return default
        c = self.child(key)
        if not isinstance(c.data, bool):
            raise c.error(f"expected true or false, got {c.data!r}")
        return c.data

    def string(self, key: str, default: str | None = None, *, choices: Sequence[str] | None = None) -> str:
        if default is not None and not self.has(key):
            return default
        c = self.child(key)
        if not isinstance(c.data, str) or not c.data:
            raise c.error(f"expected a non-empty string, got {c.data!r}")
        if choices is not None and c.data not in choices:
            raise c.error(f"must be one of {list(choices)}, got {c.data!r}")
        return c.data

    def as_vector(self, n: int | None = None, **kw: Any) -> tuple[float, ...]:
        seq = self.sequence(length=n)
        return tuple(Validator(x, source=self.source, path=self._field(i)).as_number(**kw) for i, x in enumerate(seq))

    def vector(self, key: str, n: int | None = None, default: Sequence[float] | None = None, **kw: Any) -> tuple[float, ...]:
        if default is not None and not self.has(key):
            return tuple(float(x) for x in default)
        return self.child(key).as_vector(n, **kw)

    def unit_vector(self, key: str) -> tuple[float, float, float]:
        v = self.vector(key, 3)
        norm = math.sqrt(sum(x * x for x in v))
        if abs(norm - 1.0) > 1e-6:
            raise self.child(key).error(f"must be a unit vector (norm 1), got norm {norm:.6g}")
        return (v[0], v[1], v[2])
