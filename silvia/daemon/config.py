"""``silvia-daemon/1`` settings (``silvia/config/daemon.yaml``), validated with errors naming the field."""

from __future__ import annotations

import os
from pathlib import Path

from silvia.daemon.control import DaemonSettings
from silvia.yamlio import Validator, load_yaml_file

__all__ = ["bundled_daemon_config_path", "load_daemon_settings"]

DAEMON_SCHEMA = "silvia-daemon/1"


def bundled_daemon_config_path() -> Path:
    return Path(__file__).resolve().parents[1] / "config" / "daemon.yaml"


def load_daemon_settings(path: str | os.PathLike[str] | None = None) -> DaemonSettings:
    p = Path(path) if path is not None else bundled_daemon_config_path()
    data = load_yaml_file(p, expect_schema=DAEMON_SCHEMA)
    v = Validator(data, source=str(p))
    v.reject_unknown(["schema", "hold", "start", "planning", "socket"])
    hold, start, planning, sock = v.child("hold"), v.child("start"), v.child("planning"), v.child("socket")
    name = sock.string("name")
    if name.startswith("/") or ".." in Path(name).parts:
        raise sock.error("must be a relative path under $XDG_RUNTIME_DIR (use --socket for an absolute path)", "name")
    return DaemonSettings(
        hold_rate_hz=hold.number("rate_hz", positive=True),
        status_every=hold.integer("status_every", minimum=1),
        start_posture_tolerance_rad=start.number("posture_tolerance_rad", positive=True),
        plan_timeout_s=planning.number("timeout_s", positive=True),
        plan_niceness=planning.integer("niceness", minimum=0),
        plan_workers=planning.integer("workers", minimum=1),
        max_clients=sock.integer("max_clients", minimum=1),
        subscriber_queue=sock.integer("subscriber_queue", minimum=1),
        socket_name=name,
        accept_timeout_s=sock.number("accept_timeout_s", positive=True),
        gil_switch_interval_s=hold.number("gil_switch_interval_s", positive=True),
        gc_freeze=hold.boolean("gc_freeze"),
        plan_scheduler=planning.string("scheduler", choices=("other", "batch", "idle")),
        plan_own_session=planning.boolean("own_session"),
    )
