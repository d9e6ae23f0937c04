"""The daemon's Unix-socket server: line-based JSON, one thread per client, never a network port.

The socket is created with mode 0600 (umask around ``bind``, then ``chmod``) in a folder of mode
0700; only the daemon's user can talk to it. A client that sends garbage gets an error reply and
the connection stays usable (an oversized line is skipped up to its newline); a client that
disconnects, even mid-request, changes nothing. Events for ``subscribe`` go through a bounded
queue per subscriber, so a slow or stuck client never blocks the control loop (oldest events are
dropped and the count is reported in the next event).
"""

from __future__ import annotations

import contextlib
import logging
import os
import queue
import socket
import stat
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

from silvia.daemon.protocol import MAX_LINE_BYTES, ProtocolError, encode, error_reply, ok_reply, parse_request

__all__ = ["DaemonServer", "SocketInUse", "default_socket_path", "prepare_socket_path"]

logger = logging.getLogger(__name__)


class SocketInUse(Exception):
    """Another daemon answers on the socket path."""


def default_socket_path(name: str = "silvia/daemon.sock") -> Path:
    """``$XDG_RUNTIME_DIR/silvia/daemon.sock`` (per-user, tmpfs, cleaned at logout)."""
    run = os.environ.get("XDG_RUNTIME_DIR")
    if not run:
        from silvia.errors import ConfigError

        raise ConfigError("XDG_RUNTIME_DIR is not set, so there is no default socket path; pass --socket PATH "
                          "(a path in a folder only your user can write, e.g. /run/silvia/daemon.sock)",
                          field="--socket")
    return Path(run) / name


def prepare_socket_path(path: Path) -> None:
    """Make the folder (0700 if we create it); remove a stale socket; refuse a live one."""
    if not path.parent.exists():
        path.parent.mkdir(mode=0o700, parents=True)
    if path.exists() or path.is_symlink():
        if not stat.S_ISSOCK(path.lstat().st_mode):
            raise SocketInUse(f"{path} exists and is not a socket; remove it or pick another --socket")
        probe = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        probe.settimeout(1.0)
        try:
            probe.connect(str(path))
        except OSError:
            path.unlink()  # nobody listens: a stale socket from a killed daemon
        else:
            raise SocketInUse(f"a daemon already listens on {path}; stop it (silvia ctl shutdown) or pick another "
                              "--socket")
        finally:
            probe.close()


class _Client:
    def __init__(self, conn: socket.socket, number: int, queue_size: int):
        self.conn = conn
        self.number = number
        self.write_lock = threading.Lock()
        self.events: queue.Queue[dict[str, Any]] | None = None
        self.queue_size = queue_size
        self.dropped = 0
        self.closed = threading.Event()

    def send(self, obj: dict[str, Any]) -> bool:
        data = encode(obj)
        with self.write_lock:
            try:
                self.conn.sendall(data)
                return True
            except OSError:
                self.closed.set()
                return False


class DaemonServer:
    """Accepts clients on ``path`` and hands parsed requests to ``handle(request) -> result``."""

    def __init__(self, path: Path, handle: Callable[[Any], dict[str, Any]], *, max_clients: int = 16,
                 subscriber_queue: int = 256):
        self.path = Path(path)
        self._handle = handle
        self.max_clients = max_clients
        self.subscriber_queue = subscriber_queue
        self._sock: socket.socket | None = None
        self._clients: dict[int, _Client] = {}
        self._lock = threading.Lock()
        self._n = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # -- lifecycle ------------------------------------------------------------------------------
    def start(self) -> None:
        prepare_socket_path(self.path)
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        # bound under a temporary name and renamed once listening: the socket file appears only
        # when connects succeed (a client that waited for the file and connected between bind and
        # listen got "connection refused", seen in the daemon tests on a loaded machine)
        tmp = self.path.parent / f".{os.getpid()}.sock-tmp"
        tmp.unlink(missing_ok=True)
        old = os.umask(0o177)
        try:
            sock.bind(str(tmp))
        finally:
            os.umask(old)
        os.chmod(tmp, 0o600)
        sock.listen(8)
        os.replace(tmp, self.path)
        sock.settimeout(0.2)
        self._sock = sock
        self._thread = threading.Thread(target=self._accept_loop, name="silvia-daemon-accept", daemon=True)
        self._thread.start()
        logger.info("listening on %s (mode 0600)", self.path)

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(5.0)
        with self._lock:
            clients = list(self._clients.values())
        for c in clients:
            with contextlib.suppress(OSError):
                c.conn.shutdown(socket.SHUT_RDWR)
            c.closed.set()
        if self._sock is not None:
            self._sock.close()
        with contextlib.suppress(FileNotFoundError):
            self.path.unlink()

    @property
    def client_count(self) -> int:
        with self._lock:
            return len(self._clients)

    # -- events ---------------------------------------------------------------------------------
    def broadcast(self, event: dict[str, Any]) -> None:
        """Queue an event for every subscriber; never blocks (drops the oldest on a full queue)."""
        with self._lock:
            subs = [c for c in self._clients.values() if c.events is not None]
        for c in subs:
            assert c.events is not None
            while True:
                try:
                    c.events.put_nowait(event)
                    break
                except queue.Full:
                    with contextlib.suppress(queue.Empty):
                        c.events.get_nowait()
                        c.dropped += 1

    # -- threads --------------------------------------------------------------------------------
    def _accept_loop(self) -> None:
        assert self._sock is not None
        while not self._stop.is_set():
            try:
                conn, _ = self._sock.accept()
            except (TimeoutError, socket.timeout):
                continue
            except OSError:
                if self._stop.is_set():
                    return
                continue
            with self._lock:
                too_many = len(self._clients) >= self.max_clients
                self._n += 1
                client = _Client(conn, self._n, self.subscriber_queue)
                if not too_many:
                    self._clients[client.number] = client
            if too_many:
                client.send(error_reply(None, "too_many_clients", f"the daemon serves at most {self.max_clients} "
                                                                  "clients at once; close one and retry"))
                conn.close()
                continue
            threading.Thread(target=self._serve, args=(client,), name=f"silvia-daemon-client-{client.number}",
                             daemon=True).start()

    def _serve(self, client: _Client) -> None:
        conn = client.conn
        conn.settimeout(0.5)
        buf = b""
        skipping = False
        try:
            while not self._stop.is_set() and not client.closed.is_set():
                try:
                    data = conn.recv(65536)
                except (TimeoutError, socket.timeout):
                    continue
                except OSError:
                    return
                if not data:
                    return
                buf += data
                while True:
                    nl = buf.find(b"\n")
                    if nl < 0:
                        if len(buf) > MAX_LINE_BYTES:
                            if not skipping:
                                client.send(error_reply(None, "too_large", f"request line longer than {MAX_LINE_BYTES} "
                                                                           "bytes; it is ignored up to its newline"))
                            skipping, buf = True, b""
                        break
                    line, buf = buf[:nl], buf[nl + 1:]
                    if skipping:
                        skipping = False
                        continue
                    self._one(client, line)
        finally:
            with self._lock:
                self._clients.pop(client.number, None)
            client.closed.set()
            with contextlib.suppress(OSError):
                conn.close()

    def _one(self, client: _Client, line: bytes) -> None:
        from silvia.daemon.control import Refused
        from silvia.errors import SilviaError

        line = line.rstrip(b"\r")
        try:
            req = parse_request(line)
        except ProtocolError as e:
            client.send(error_reply(e.request_id, e.code, e.message))
            return
        if req.cmd == "subscribe":
            if client.events is None:
                client.events = queue.Queue(maxsize=client.queue_size)
                threading.Thread(target=self._pump, args=(client,), name=f"silvia-daemon-events-{client.number}",
                                 daemon=True).start()
            client.send(ok_reply(req.id, {"subscribed": True, "status": self._handle_status()}))
            return
        try:
            result = self._handle(req)
        except Refused as e:
            client.send(error_reply(req.id, e.code, e.message))
        except SilviaError as e:
            client.send(error_reply(req.id, "rejected", str(e)))
        except Exception as e:  # a bug must not take the daemon down; the client learns what happened
            logger.exception("request %s failed", req.cmd)
            client.send(error_reply(req.id, "internal", f"{type(e).__name__}: {e}"))
        else:
            client.send(ok_reply(req.id, result))

    def _handle_status(self) -> dict[str, Any]:
        from silvia.daemon.protocol import Request

        try:
            return self._handle(Request("status"))
        except Exception as e:
            return {"error": str(e)}

    def _pump(self, client: _Client) -> None:
        assert client.events is not None
        while not client.closed.is_set() and not self._stop.is_set():
            try:
                ev = client.events.get(timeout=0.5)
            except queue.Empty:
                continue
            if client.dropped:
                ev = {**ev, "dropped_before": client.dropped}
                client.dropped = 0
            if not client.send(ev):
                return
