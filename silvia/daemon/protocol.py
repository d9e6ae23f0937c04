"""The daemon's wire protocol: one JSON object per line, UTF-8, over a Unix socket.

Request:  ``{"v": 1, "id": <any JSON scalar, echoed>, "cmd": "<name>", ...arguments}``
Reply:    ``{"v": 1, "id": ..., "ok": true, "result": {...}}`` or
          ``{"v": 1, "id": ..., "ok": false, "error": {"code": "...", "message": "..."}}``
Event:    ``{"v": 1, "event": "<kind>", ...}`` (only on a connection that sent ``subscribe``)

Requests (arguments): ``load`` (``plan``: a path, or a file name in the daemon's plans folder),
``plan`` (``scenario``; optional ``settings`` with the keys of :data:`PLAN_SETTINGS`), ``start``,
``next``, ``abort`` (optional ``reason``), ``retry``, ``retreat``, ``status``, ``subscribe``,
``shutdown``. Parsing is pure: a request that fails here changes nothing in the daemon.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any

__all__ = [
    "COMMANDS",
    "MAX_LINE_BYTES",
    "PLAN_SETTINGS",
    "PROTOCOL_VERSION",
    "ProtocolError",
    "Request",
    "encode",
    "error_reply",
    "event_message",
    "ok_reply",
    "parse_request",
    "plan_cli_args",
]

PROTOCOL_VERSION = 1
MAX_LINE_BYTES = 64 * 1024

# command -> {argument: (type check, required)}
_STR = "string"
COMMANDS: dict[str, dict[str, tuple[str, bool]]] = {
    "load": {"plan": (_STR, True)},
    "plan": {"scenario": (_STR, True), "settings": ("object", False)},
    "start": {},
    "next": {},
    "abort": {"reason": (_STR, False)},
    "retry": {},
    "retreat": {},
    "status": {},
    "subscribe": {},
    "shutdown": {},
}

# planner settings a client may pass with ``plan``: name -> (type, flag of ``silvia plan``)
PLAN_SETTINGS: dict[str, tuple[str, str]] = {
    "s_mu": ("positive", "--s-mu"),
    "s_tau": ("positive", "--s-tau"),
    "rounds": ("count", "--rounds"),
    "sequence": (_STR, "--sequence"),
    "starts": ("count", "--starts"),
    "seed": ("integer", "--seed"),
    "min_support": ("count", "--min-support"),
    "torque_model": ("choice:full,bound", "--torque-model"),
    "reach_model": ("choice:full,sphere", "--reach-model"),
    "switchability": ("boolean", "--no-switchability"),
}

_MAX_STRING = 4096


class ProtocolError(Exception):
    """A request the daemon will not act on; ``code`` is stable, ``message`` says how to fix it."""

    def __init__(self, code: str, message: str, request_id: Any = None):
        super().__init__(message)
        self.code = code
        self.message = message
        self.request_id = request_id


@dataclass(frozen=True)
class Request:
    cmd: str
    id: Any = None
    args: dict[str, Any] = field(default_factory=dict)


def _check_setting(name: str, value: Any) -> Any:
    kind, _ = PLAN_SETTINGS[name]
    if kind == "boolean":
        if not isinstance(value, bool):
            raise ProtocolError("bad_argument", f"settings.{name} must be true or false, got {value!r}")
        return value
    if kind.startswith("choice:"):
        choices = kind.split(":", 1)[1].split(",")
        if value not in choices:
            raise ProtocolError("bad_argument", f"settings.{name} must be one of {choices}, got {value!r}")
        return value
    if kind == _STR:
        if not isinstance(value, str) or not value.strip() or len(value) > _MAX_STRING:
            raise ProtocolError("bad_argument", f"settings.{name} must be a non-empty string")
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ProtocolError("bad_argument", f"settings.{name} must be a finite number, got {value!r}")
    if kind == "positive" and value <= 0:
        raise ProtocolError("bad_argument", f"settings.{name} must be > 0, got {value!r}")
    if kind in ("count", "integer"):
        if not float(value).is_integer():
            raise ProtocolError("bad_argument", f"settings.{name} must be an integer, got {value!r}")
        value = int(value)
        if kind == "count" and value < 1:
            raise ProtocolError("bad_argument", f"settings.{name} must be >= 1, got {value!r}")
    return value


def parse_request(line: bytes | str) -> Request:
    """Validate one request line; raise :class:`ProtocolError` naming what is wrong."""
    if isinstance(line, str):
        line = line.encode("utf-8", "surrogatepass")
    if len(line) > MAX_LINE_BYTES:
        raise ProtocolError("too_large", f"request of {len(line)} bytes exceeds the limit of {MAX_LINE_BYTES}")
    try:
        text = line.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ProtocolError("bad_encoding", f"request is not UTF-8 ({e.reason} at byte {e.start})") from None
    if not text.strip():
        raise ProtocolError("empty", "empty request line; send one JSON object per line")
    try:
        obj = json.loads(text, parse_constant=lambda c: (_ for _ in ()).throw(ValueError(f"{c} is not JSON")))
    except (ValueError, RecursionError) as e:
        raise ProtocolError("bad_json", f"request is not valid JSON: {e}") from None
    if not isinstance(obj, dict):
        raise ProtocolError("not_an_object", f"request must be a JSON object, got {type(obj).__name__}")
    rid = obj.get("id")
    if rid is not None and not isinstance(rid, (str, int, float, bool)):
        raise ProtocolError("bad_id", "id must be a string or a number (it is echoed in the reply)")
    if isinstance(rid, str) and len(rid) > 256:
        raise ProtocolError("bad_id", "id longer than 256 characters", None)
    if "v" not in obj:
        raise ProtocolError("no_version", f'request has no "v" field; this daemon speaks version {PROTOCOL_VERSION}',
                            rid)
    if obj["v"] != PROTOCOL_VERSION or isinstance(obj["v"], bool):
        raise ProtocolError("bad_version", f"protocol version {obj['v']!r} is not supported; use {PROTOCOL_VERSION}",
                            rid)
    cmd = obj.get("cmd")
    if cmd is None:
        raise ProtocolError("no_command", f'request has no "cmd"; commands are {sorted(COMMANDS)}', rid)
    if not isinstance(cmd, str):
        raise ProtocolError("bad_command", f'"cmd" must be a string, got {type(cmd).__name__}', rid)
    if cmd not in COMMANDS:
        raise ProtocolError("unknown_command", f"unknown command {cmd[:64]!r}; commands are {sorted(COMMANDS)}", rid)
    spec = COMMANDS[cmd]
    extra = sorted(set(obj) - {"v", "id", "cmd"} - set(spec))
    if extra:
        raise ProtocolError("unknown_argument", f"{cmd} takes {sorted(spec) or 'no arguments'}; unknown {extra}", rid)
    args: dict[str, Any] = {}
    for name, (kind, required) in spec.items():
        if name not in obj:
            if required:
                raise ProtocolError("missing_argument", f"{cmd} needs {name!r}", rid)
            continue
        value = obj[name]
        if kind == _STR:
            if not isinstance(value, str) or not value.strip():
                raise ProtocolError("bad_argument", f"{cmd}: {name!r} must be a non-empty string", rid)
            if len(value) > _MAX_STRING or "\x00" in value:
                raise ProtocolError("bad_argument", f"{cmd}: {name!r} is too long or contains NUL", rid)
        elif kind == "object":
            if not isinstance(value, dict):
                raise ProtocolError("bad_argument", f"{cmd}: {name!r} must be an object", rid)
            unknown = sorted(set(value) - set(PLAN_SETTINGS))
            if unknown:
                raise ProtocolError("bad_argument", f"{cmd}: unknown settings {unknown}; known {sorted(PLAN_SETTINGS)}",
                                    rid)
            try:
                value = {k: _check_setting(k, v) for k, v in value.items()}
            except ProtocolError as e:
                raise ProtocolError(e.code, f"{cmd}: {e.message}", rid) from None
        args[name] = value
    return Request(cmd, rid, args)


def plan_cli_args(scenario: str, settings: dict[str, Any]) -> list[str]:
    """``silvia plan`` arguments for validated settings."""
    out = [scenario]
    for name, value in settings.items():
        kind, flag = PLAN_SETTINGS[name]
        if kind == "boolean":
            if value is False:
                out.append(flag)
        else:
            out += [flag, str(value)]
    return out


def _clean(x: Any) -> Any:
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if hasattr(x, "tolist"):
        return _clean(x.tolist())
    return x


def encode(obj: dict[str, Any]) -> bytes:
    """One line of JSON (NaN/inf become null; numpy values become lists/numbers)."""
    return (json.dumps(_clean(obj), separators=(",", ":"), allow_nan=False, default=str) + "\n").encode()


def ok_reply(request_id: Any, result: dict[str, Any] | None = None) -> dict[str, Any]:
    return {"v": PROTOCOL_VERSION, "id": request_id, "ok": True, "result": result or {}}


def error_reply(request_id: Any, code: str, message: str) -> dict[str, Any]:
    return {"v": PROTOCOL_VERSION, "id": request_id, "ok": False, "error": {"code": code, "message": message}}


def event_message(kind: str, **fields: Any) -> dict[str, Any]:
    return {"v": PROTOCOL_VERSION, "event": kind, **fields}
