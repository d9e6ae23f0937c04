"""Reading and writing schema-versioned YAML with validation errors that name the field.

Every data file of the project (robot, scenario, servo map, calibration, plan) goes through
:func:`load_yaml_file` (yaml.safe_load only) and :func:`atomic_write_text` (temporary file in
the same folder, fsync, rename) so that a crash never leaves a half-written file.

The loader is hardened for every file kind at once: a duplicate key is an error (YAML would
silently keep the last one), and the file size, the nesting depth and the size of the document
once aliases are expanded are limited (an "alias bomb" of a few hundred bytes expands to
gigabytes the moment anything walks or prints it). Files are parsed by libyaml (PyYAML's C
loader, about 9x faster than the pure-Python one) when PyYAML has it, with the same safe
constructor and the same checks; text with control characters goes to the Python reader, whose
message names them. The :class:`Validator` rejects unknown keys
where asked, and non-finite or implausible numbers: no number in these files is above
``MAX_MAGNITUDE`` in SI units, so a mass of 1e308 kg is bad input, not a robot.
"""

from __future__ import annotations

import difflib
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
    "MAX_ALIAS_EXPANSION",
    "MAX_DEPTH",
    "MAX_FILE_BYTES",
    "MAX_MAGNITUDE",
    "Validator",
    "parse_yaml_text",
    "atomic_write_bytes",
    "atomic_write_text",
    "cannot_write_into",
    "dump_yaml",
    "file_sha256",
    "load_yaml_file",
]


MAX_FILE_BYTES = 16 * 1024 * 1024
"""Largest data file read (a plan of 20 rounds is about 100 kB)."""
MAX_DEPTH = 32
"""Deepest nesting of mappings and lists (the deepest real file, a plan, nests 6)."""
MAX_ALIAS_EXPANSION = 1_000_000
"""Most nodes the document may have with every alias expanded."""
MAX_MAGNITUDE = 1e9
"""Largest absolute value of any number in a data file, in SI units."""


class _RefuseDuplicateKeys:
    """Constructor mixin that refuses duplicate mapping keys (YAML keeps the last one silently)."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        if isinstance(node, yaml.MappingNode):
            self.flatten_mapping(node)
            seen: dict[Any, Any] = {}
            for key_node, _ in node.value:
                key = self.construct_object(key_node, deep=True)
                try:
                    hash(key)
                except TypeError:
                    raise yaml.constructor.ConstructorError(
                        None, None, f"a {type(key).__name__} cannot be a mapping key", key_node.start_mark) from None
                if key in seen:
                    raise yaml.constructor.ConstructorError(
                        None, None, f"duplicate key {key!r} (first at line {seen[key].line + 1}); "
                        "YAML would silently keep only the last one: remove one", key_node.start_mark)
                seen[key] = key_node.start_mark
        return super().construct_mapping(node, deep=deep)  # type: ignore[misc]


class _StrictLoader(_RefuseDuplicateKeys, yaml.SafeLoader):
    """The pure-Python safe loader with duplicate keys refused (used where libyaml is missing)."""


_CSafeLoader = getattr(yaml, "CSafeLoader", None)
if _CSafeLoader is not None:
    class _StrictCLoader(_RefuseDuplicateKeys, _CSafeLoader):  # type: ignore[misc, valid-type]
        """libyaml's safe loader with duplicate keys refused: the same documents, about 9x faster.

        Its composer recurses in C without Python's recursion limit, so
        :func:`parse_yaml_text` checks the nesting depth on the (iterative) event stream first.
        """
else:                                                    # pragma: no cover - PyYAML built without libyaml
    _StrictCLoader = None  # type: ignore[assignment, misc]


def _key_text(node: yaml.Node) -> str:
    return str(node.value) if isinstance(node, yaml.ScalarNode) and len(str(node.value)) <= 60 else "?"


def _check_graph(root: yaml.Node, source: str) -> None:
    """Depth and alias-expanded size of a composed document, without expanding it."""
    size: dict[int, int] = {}
    on_path: set[int] = set()
    # iterative post-order walk: (node, field path, depth, children pushed?)
    stack: list[tuple[yaml.Node, str, int, bool]] = [(root, "", 0, False)]
    while stack:
        node, path, depth, done = stack.pop()
        nid = id(node)
        if done:
            on_path.discard(nid)
            kids = _children(node, path)
            size[nid] = 1 + sum(size[id(k)] for k, _ in kids)
            if size[nid] > MAX_ALIAS_EXPANSION:
                raise ConfigError(f"the document expands to more than {MAX_ALIAS_EXPANSION:,} values once its "
                                  "aliases (*name) are expanded; write the values out instead of nesting aliases",
                                  source=source, field=path or None)
            continue
        if nid in size:
            continue
        if nid in on_path:
            raise ConfigError("a recursive alias (a node that contains itself) is not data", source=source,
                              field=path or None)
        if depth > MAX_DEPTH:
            raise ConfigError(f"nested deeper than {MAX_DEPTH} levels; no silvia file nests like this",
                              source=source, field=path or None)
        on_path.add(nid)
        stack.append((node, path, depth, True))
        for kid, kid_path in _children(node, path):
            if id(kid) not in size:
                stack.append((kid, kid_path, depth + 1, False))


def _children(node: yaml.Node, path: str) -> list[tuple[yaml.Node, str]]:
    if isinstance(node, yaml.SequenceNode):
        return [(k, f"{path}[{i}]") for i, k in enumerate(node.value)]
    if isinstance(node, yaml.MappingNode):
        out = []
        seen: dict[tuple[str, str], yaml.Node] = {}
        for k, v in node.value:
            name = _key_text(k)
            sub = f"{path}.{name}" if path else name
            if isinstance(k, yaml.ScalarNode) and k.tag != "tag:yaml.org,2002:merge":
                first = seen.setdefault((k.tag, str(k.value)), k)
                if first is not k:
                    raise _DuplicateKey(sub, first.start_mark.line + 1, k.start_mark.line + 1)
            out += [(k, sub), (v, sub)]
        return out
    return []


class _DuplicateKey(Exception):
    def __init__(self, field: str, first_line: int, line: int):
        self.field, self.first_line, self.line = field, first_line, line
        super().__init__(field)


def _deep_path(text: str) -> str | None:
    """Field path where nesting passes MAX_DEPTH, from the (non-recursive) event stream."""
    stack: list[list[Any]] = []          # per open container: [kind, index or pending key, expecting key?]
    path: list[str] = []
    try:
        for ev in yaml.parse(text, Loader=yaml.SafeLoader):
            if isinstance(ev, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
                if stack:
                    top = stack[-1]
                    path.append(f"[{top[1]}]" if top[0] == "seq" else f".{top[1]}")
                if len(stack) > MAX_DEPTH:
                    return "".join(path).lstrip(".") or None
                stack.append(["seq", 0, False] if isinstance(ev, yaml.SequenceStartEvent) else ["map", "?", True])
            elif isinstance(ev, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
                stack.pop()
                if path:
                    path.pop()
                _advance(stack)
            elif isinstance(ev, (yaml.ScalarEvent, yaml.AliasEvent)):
                if stack and stack[-1][0] == "map" and stack[-1][2]:
                    stack[-1][1] = getattr(ev, "value", "?")
                    stack[-1][2] = False
                else:
                    _advance(stack)
    except yaml.YAMLError:
        return None
    return None


def _advance(stack: list[list[Any]]) -> None:
    if stack:
        top = stack[-1]
        if top[0] == "seq":
            top[1] += 1
        else:
            top[2] = True


def _too_deep(text: str) -> bool:
    """True when the document nests deeper than MAX_DEPTH (libyaml's event stream, no recursion)."""
    depth = 0
    try:
        for ev in yaml.parse(text, Loader=_CSafeLoader):
            if isinstance(ev, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
                depth += 1
                if depth > MAX_DEPTH + 1:
                    return True
            elif isinstance(ev, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
                depth -= 1
    except yaml.YAMLError as e:            # libyaml stops at its own limit (1000) while reading ahead
        return "nesting depth" in str(e)   # any other syntax error: the loader reports it with its place
    return False


def _printable(text: str) -> bool:
    return yaml.reader.Reader.NON_PRINTABLE.search(text) is None


def parse_yaml_text(text: str, *, source: str) -> Any:
    """``yaml.safe_load`` with the limits above; every problem is a ConfigError naming ``source``."""
    # libyaml when it is there and the text is printable; the Python reader refuses control
    # characters with a precise message, so text that has any goes to it. Both give the same
    # documents and, through the checks below, the same errors.
    use_libyaml = _StrictCLoader is not None and _printable(text)
    if use_libyaml and _too_deep(text):
        raise ConfigError(f"nested deeper than {MAX_DEPTH} levels; no silvia file nests like this",
                          source=source, field=_deep_path(text))
    try:
        loader = _StrictCLoader(text) if use_libyaml else _StrictLoader(text)
    except yaml.YAMLError as e:
        raise ConfigError(f"not YAML text: {getattr(e, 'reason', None) or e}", source=source) from e
    try:
        try:
            node = loader.get_single_node()
        except RecursionError:
            raise ConfigError(f"nested deeper than {MAX_DEPTH} levels; no silvia file nests like this",
                              source=source, field=_deep_path(text)) from None
        if node is None:
            return None
        try:
            _check_graph(node, source)
        except _DuplicateKey as e:
            raise ConfigError(f"duplicate key at lines {e.first_line} and {e.line}; YAML would silently keep only "
                              "the last one: remove one", source=source, field=e.field) from None
        return loader.construct_document(node)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(e, "problem", None) or str(e)
        raise ConfigError(f"malformed YAML{where}: {problem}", source=source) from e
    finally:
        loader.dispose()


def load_yaml_file(path: str | os.PathLike[str], *, expect_schema: str | None = None) -> dict[str, Any]:
    """Read a YAML mapping with ``yaml.safe_load`` (duplicate keys refused, size limits).

    With ``expect_schema`` (for example ``"silvia-robot/1"``) the file's ``schema`` (or
    ``format``) field must name that schema family and a supported major version.
    """
    p = Path(path)
    if not p.exists():
        raise ConfigError(f"file not found: {p}", source=str(p))
    if p.is_dir():
        raise ConfigError(f"{p} is a folder, expected a YAML file", source=str(p))
    try:
        nbytes = p.stat().st_size
        if nbytes > MAX_FILE_BYTES:
            raise ConfigError(f"file is {nbytes:,} bytes, more than the {MAX_FILE_BYTES:,} any silvia file needs; "
                              "is this the right file?", source=str(p))
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise ConfigError(f"cannot read file: {e}", source=str(p)) from e
    data = parse_yaml_text(text, source=str(p))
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
    return atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (a picture, a table): temporary file beside it, fsync, rename."""
    p = Path(path)
    folder = p.parent if str(p.parent) else Path(".")
    if not folder.exists():
        raise ConfigError(f"folder {folder} does not exist; create it first", source=str(p))
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=folder)
    try:
        # mkstemp creates the file 0600; a plan or calibration is a normal file, so give it the
        # permissions any other file made here gets (0666 less the umask)
        umask = os.umask(0)
        os.umask(umask)
        os.fchmod(fd, 0o666 & ~umask)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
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


def cannot_write_into(folder: Path) -> OSError | None:
    """Why a file could not be created in the existing ``folder`` (None: it can). The commands ask
    before a long solve, so an unwritable ``-o`` fails in a second, not after the result is lost."""
    try:
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".silvia-write-test-"):
            pass
    except OSError as e:
        return e
    return None


def dump_yaml(data: Any) -> str:
    """YAML text with keys in insertion order (block style, readable floats)."""
    return yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=100)


def file_sha256(path: str | os.PathLike[str]) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


MAX_SERVO_ID = 252
"""Largest servo id of Dynamixel Protocol 2.0 (0xFD..0xFF are reserved, 0xFE is broadcast)."""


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
        bad = [k for k in self.data if not isinstance(k, str)]
        if bad:
            raise self.error(f"keys must be names (text), got {_short(bad[0])}")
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
            hint = ""
            close = difflib.get_close_matches(str(extra[0]), [str(a) for a in allowed], n=1)
            if close:
                hint = f" (did you mean {close[0]!r}?)"
            raise self.error(f"unknown field(s) [{', '.join(_short(e) for e in extra)}]{hint}; allowed: {sorted(allowed)}",
                             extra[0])

    def name(self, key: str) -> str:
        """A required name (non-empty text, at most 200 characters): what a list of names holds."""
        c = self.child(key)
        return c.as_name()

    def as_name(self) -> str:
        if not isinstance(self.data, str) or not self.data or len(self.data) > 200:
            raise self.error(f"expected a name (non-empty text), got {_short(self.data)}")
        return self.data

    def names(self, *, min_length: int = 0, unique: bool = True) -> list[str]:
        """A list of names (``leg_names``): each entry text, no duplicates."""
        seq = self.sequence(min_length=min_length)
        out = [Validator(x, source=self.source, path=self._field(i)).as_name() for i, x in enumerate(seq)]
        if unique and len(set(out)) != len(out):
            dup = sorted({n for n in out if out.count(n) > 1})
            raise self.error(f"names must be unique, {dup} appear more than once")
        return out

    # -- scalars ----------------------------------------------------------------------------
    @staticmethod
    def _to_float(value: Any) -> float | None:
        if isinstance(value, bool):
            return None
        if isinstance(value, int):
            try:
                return float(value)
            except OverflowError:
                return math.inf if value > 0 else -math.inf
        if isinstance(value, float):
            return value
        if isinstance(value, str) and value.strip().lower() in {".nan", "nan"}:
            return math.nan
        return None

    def as_servo_id(self) -> int:
        """This value as a Dynamixel Protocol 2.0 servo id (0..252; 253..255 are reserved).

        One check for every file that names servos (servo map, calibration, emulator faults)."""
        if isinstance(self.data, bool) or not isinstance(self.data, int):
            raise self.error(f"expected an integer servo id, got {self.data!r}")
        if not 0 <= self.data <= MAX_SERVO_ID:
            raise self.error(f"servo id must be in 0..{MAX_SERVO_ID} (253..255 are reserved), got {self.data}")
        return int(self.data)

    def as_number(self, *, positive: bool = False, nonnegative: bool = False,
                  minimum: float | None = None, maximum: float | None = None) -> float:
        x = self._to_float(self.data)
        if x is None:
            raise self.error(f"expected a number, got {_short(self.data)}")
        if not math.isfinite(x):
            raise self.error(f"must be a finite number, got {_short(self.data)}")
        if abs(x) > MAX_MAGNITUDE:
            raise self.error(f"{x:g} is not a plausible value (no quantity in these files exceeds "
                             f"{MAX_MAGNITUDE:g} in SI units); check the units and the exponent")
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
            raise c.error(f"expected an integer, got {_short(c.data)}")
        if abs(c.data) > 2**31 - 1:
            raise c.error(f"{_short(c.data)} is not a plausible integer here (more than 2**31 - 1)")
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
            raise c.error(f"expected true or false, got {_short(c.data)}")
        return c.data

    def string(self, key: str, default: str | None = None, *, choices: Sequence[str] | None = None) -> str:
        if default is not None and not self.has(key):
            return default
        c = self.child(key)
        if not isinstance(c.data, str) or not c.data:
            raise c.error(f"expected a non-empty string, got {_short(c.data)}")
        if choices is not None and c.data not in choices:
            raise c.error(f"must be one of {list(choices)}, got {_short(c.data)}")
        return c.data

    def as_vector(self, n: int | None = None, **kw: Any) -> tuple[float, ...]:
        seq = self.sequence(length=n)
        return tuple(Validator(x, source=self.source, path=self._field(i)).as_number(**kw) for i, x in enumerate(seq))

    def text(self, key: str, default: str = "", *, max_length: int = 10_000) -> str:
        """Free text (a description); must be a string when present."""
        if not self.has(key):
            return default
        c = self.child(key)
        if not isinstance(c.data, str) or len(c.data) > max_length:
            raise c.error(f"expected text of at most {max_length} characters, got {_short(c.data)}")
        return c.data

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


def _short(value: Any, limit: int = 80) -> str:
    """``repr`` for an error message, cut short: formatting a huge value must not be the error."""
    if isinstance(value, (dict, list, tuple, set)):
        return f"a {type(value).__name__} of {len(value)} entries"
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 64:
        return f"an integer of {len(str(abs(value)))} digits"
    text = repr(value)
    return text if len(text) <= limit else text[:limit] + "..."
