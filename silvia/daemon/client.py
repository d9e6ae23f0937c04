"""A client of the daemon's socket (used by ``silvia ctl`` and the tests)."""

from __future__ import annotations

import json
import socket
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from silvia.daemon.protocol import PROTOCOL_VERSION, encode
from silvia.errors import SilviaError

__all__ = ["DaemonClient", "DaemonUnreachable"]


class DaemonUnreachable(SilviaError):
    """No daemon answers on the socket."""


class DaemonClient:
    """One connection; ``request`` sends a command and returns its reply (events in between are kept)."""

    def __init__(self, path: str | Path, *, timeout_s: float = 30.0):
        self.path = Path(path)
        self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self._sock.settimeout(timeout_s)
        try:
            self._sock.connect(str(self.path))
        except (FileNotFoundError, ConnectionRefusedError) as e:
            self._sock.close()
            raise DaemonUnreachable(f"no daemon listens on {self.path} ({e.strerror}); start it with "
                                    "silvia daemon --emulate (or --port PORT), or pass its --socket") from None
        except PermissionError:
            self._sock.close()
            raise DaemonUnreachable(f"{self.path}: permission denied (the socket is 0600: run as the daemon's user)") \
                from None
        self._buf = b""
        self._n = 0
        self.pending_events: list[dict[str, Any]] = []

    def close(self) -> None:
        self._sock.close()

    def __enter__(self) -> "DaemonClient":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def send_raw(self, data: bytes) -> None:
        self._sock.sendall(data)

    def read_message(self, timeout_s: float | None = None) -> dict[str, Any]:
        if timeout_s is not None:
            self._sock.settimeout(timeout_s)
        while b"\n" not in self._buf:
            chunk = self._sock.recv(65536)
            if not chunk:
                raise DaemonUnreachable(f"the daemon on {self.path} closed the connection")
            self._buf += chunk
        line, self._buf = self._buf.split(b"\n", 1)
        return json.loads(line)

    def request(self, cmd: str, **args: Any) -> dict[str, Any]:
        self._n += 1
        rid = self._n
        self.send_raw(encode({"v": PROTOCOL_VERSION, "id": rid, "cmd": cmd, **args}))
        while True:
            msg = self.read_message()
            if "event" in msg:
                self.pending_events.append(msg)
                continue
            return msg

    def events(self, timeout_s: float | None = None) -> Iterator[dict[str, Any]]:
        """Events after ``subscribe`` (first those that arrived while waiting for replies)."""
        while self.pending_events:
            yield self.pending_events.pop(0)
        while True:
            msg = self.read_message(timeout_s)
            if "event" in msg:
                yield msg
