"""Executor settings (``silvia-executor/1``): the streaming loop and the monitors' thresholds.

Every safety field is required; there are no defaults in code. Errors name the file and the
field (``silvia/config/executor.yaml: torque.abort_margin: must be > 0, got -1``). The bundled
file is ``silvia/config/executor.yaml``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from silvia.yamlio import Validator, load_yaml_file

__all__ = [
    "EXECUTOR_SCHEMA",
    "CanSettings",
    "ContactTorqueSettings",
    "ExecutorConfig",
    "LoopSettings",
    "MonitorThresholds",
    "SwingSettings",
    "bundled_executor_config_path",
    "executor_config_from_dict",
    "load_executor_config",
]

EXECUTOR_SCHEMA = "silvia-executor/1"
_BUNDLED = Path(__file__).resolve().parents[1] / "config" / "executor.yaml"
_SECTIONS = ("schema", "loop", "temperature", "torque", "tracking", "pair", "communication", "can", "contact_torque",
             "swing")


@dataclass(frozen=True)
class LoopSettings:
    rate_hz: float                 # goal stream rate
    telemetry_every: int           # one telemetry read every N ticks
    wire_budget_fraction: float    # share of the period the wire may use
    log_telemetry_every: int       # every Nth telemetry frame goes to the event log


@dataclass(frozen=True)
class MonitorThresholds:
    temperature_warn_below_limit_c: float
    temperature_abort_below_limit_c: float
    torque_warn_fraction: float
    torque_abort_margin: float
    torque_abort_samples: int
    tracking_warn_rad: float
    tracking_abort_rad: float
    tracking_abort_samples: int
    pair_abort_samples: int
    stale_warn_frames: int


@dataclass(frozen=True)
class CanSettings:
    heartbeat_timeout_s: float
    abort_on_heartbeat_loss: bool


@dataclass(frozen=True)
class ContactTorqueSettings:
    """What the gate lets through of a plan's contact torques tau_c (bar toes are passive)."""

    tolerance_nm: float            # torque a toe cannot give (a point toe, a bar's own axis) treated as noise


@dataclass(frozen=True)
class SwingSettings:
    obstacle_clearance_m: float    # a swing toe's carry passes at least this far from every obstacle
    idle_standoff_m: float         # an idle toe (unloaded at its surface through a round) waits this far off it
    place_force_n: float           # a toe put down on its surface then presses on with this normal force


@dataclass(frozen=True)
class ExecutorConfig:
    loop: LoopSettings
    monitors: MonitorThresholds
    can: CanSettings
    contact_torque: ContactTorqueSettings
    swing: SwingSettings
    source: str | None = None


def bundled_executor_config_path() -> Path:
    return _BUNDLED


def executor_config_from_dict(data: Mapping[str, Any], *, source: str | None = None) -> ExecutorConfig:
    """Validate a parsed ``silvia-executor/1`` mapping (every field required)."""
    v = Validator(data, source=source)
    v.reject_unknown(_SECTIONS)
    lp = v.child("loop")
    lp.reject_unknown(["rate_hz", "telemetry_every", "wire_budget_fraction", "log_telemetry_every"])
    loop = LoopSettings(
        rate_hz=lp.number("rate_hz", positive=True, maximum=1000.0),
        telemetry_every=lp.integer("telemetry_every", minimum=1, maximum=100),
        wire_budget_fraction=lp.number("wire_budget_fraction", positive=True, maximum=1.0),
        log_telemetry_every=lp.integer("log_telemetry_every", minimum=1),
    )
    t = v.child("temperature")
    t.reject_unknown(["warn_below_limit_c", "abort_below_limit_c"])
    warn_c = t.number("warn_below_limit_c", positive=True)
    abort_c = t.number("abort_below_limit_c", positive=True)
    if warn_c <= abort_c:
        raise t.error(f"must be larger than abort_below_limit_c ({abort_c:g}): the warning comes before the "
                      f"abort, got {warn_c:g}", "warn_below_limit_c")
    tq = v.child("torque")
    tq.reject_unknown(["warn_fraction", "abort_margin", "abort_samples"])
    warn_f = tq.number("warn_fraction", positive=True)
    margin = tq.number("abort_margin", positive=True)
    if warn_f >= margin:
        raise tq.error(f"must be below abort_margin ({margin:g}), got {warn_f:g}", "warn_fraction")
    tr = v.child("tracking")
    tr.reject_unknown(["warn_rad", "abort_rad", "abort_samples"])
    warn_r = tr.number("warn_rad", positive=True)
    abort_r = tr.number("abort_rad", positive=True)
    if warn_r >= abort_r:
        raise tr.error(f"must be below abort_rad ({abort_r:g}), got {warn_r:g}", "warn_rad")
    pr = v.child("pair")
    pr.reject_unknown(["abort_samples"])
    cm = v.child("communication")
    cm.reject_unknown(["stale_warn_frames"])
    monitors = MonitorThresholds(
        temperature_warn_below_limit_c=warn_c, temperature_abort_below_limit_c=abort_c,
        torque_warn_fraction=warn_f, torque_abort_margin=margin,
        torque_abort_samples=tq.integer("abort_samples", minimum=1, maximum=100),
        tracking_warn_rad=warn_r, tracking_abort_rad=abort_r,
        tracking_abort_samples=tr.integer("abort_samples", minimum=1, maximum=100),
        pair_abort_samples=pr.integer("abort_samples", minimum=1, maximum=100),
        stale_warn_frames=cm.integer("stale_warn_frames", minimum=1),
    )
    c = v.child("can")
    c.reject_unknown(["heartbeat_timeout_s", "abort_on_heartbeat_loss"])
    can = CanSettings(heartbeat_timeout_s=c.number("heartbeat_timeout_s", positive=True, maximum=10.0),
                      abort_on_heartbeat_loss=c.boolean("abort_on_heartbeat_loss"))
    ct = v.child("contact_torque")
    ct.reject_unknown(["tolerance_nm"])
    contact = ContactTorqueSettings(tolerance_nm=ct.number("tolerance_nm", positive=True, maximum=1.0))
    sw = v.child("swing")
    sw.reject_unknown(["obstacle_clearance_m", "idle_standoff_m", "place_force_n"])
    swing = SwingSettings(obstacle_clearance_m=sw.number("obstacle_clearance_m", minimum=0.0, maximum=0.2),
                          idle_standoff_m=sw.number("idle_standoff_m", minimum=0.0, maximum=0.05),
                          place_force_n=sw.number("place_force_n", minimum=0.0, maximum=10.0))
    return ExecutorConfig(loop=loop, monitors=monitors, can=can, contact_torque=contact, swing=swing, source=source)


def load_executor_config(path: str | os.PathLike[str] | None = None) -> ExecutorConfig:
    """Read and validate an executor settings file (None: the bundled one)."""
    p = Path(path) if path is not None else _BUNDLED
    return executor_config_from_dict(load_yaml_file(p, expect_schema=EXECUTOR_SCHEMA), source=str(p))
