"""silvia-executor/1: every safety field required, errors name the file and the field."""

from __future__ import annotations

import copy

import pytest
import yaml

from silvia.errors import ConfigError
from silvia.execution.config import bundled_executor_config_path, executor_config_from_dict, load_executor_config
from silvia.execution.wire import check_rate, wire_budget

BUNDLED = yaml.safe_load(bundled_executor_config_path().read_text())


def test_bundled_config_loads():
    cfg = load_executor_config()
    assert cfg.loop.rate_hz == 100 and cfg.monitors.torque_abort_samples >= 1


SAFETY_FIELDS = [("temperature", "warn_below_limit_c"), ("temperature", "abort_below_limit_c"),
                 ("torque", "warn_fraction"), ("torque", "abort_margin"), ("torque", "abort_samples"),
                 ("tracking", "warn_rad"), ("tracking", "abort_rad"), ("tracking", "abort_samples"),
                 ("pair", "abort_samples"), ("communication", "stale_warn_frames"),
                 ("can", "heartbeat_timeout_s"), ("can", "abort_on_heartbeat_loss"),
                 ("loop", "wire_budget_fraction"), ("contact_torque", "tolerance_nm"), ("swing", "place_force_n")]


@pytest.mark.parametrize("section,key", SAFETY_FIELDS)
def test_every_safety_field_is_required(section, key):
    d = copy.deepcopy(BUNDLED)
    del d[section][key]
    with pytest.raises(ConfigError, match=rf"{section}\.{key}: missing required field"):
        executor_config_from_dict(d, source="x.yaml")


@pytest.mark.parametrize("section,key,value,match", [
    ("torque", "abort_margin", -1, "must be > 0"),
    ("torque", "warn_fraction", 2.0, "must be below abort_margin"),
    ("temperature", "warn_below_limit_c", 5, "must be larger than abort_below_limit_c"),
    ("tracking", "abort_samples", 0, "must be >= 1"),
    ("can", "abort_on_heartbeat_loss", "yes", "expected true or false"),
    ("loop", "rate_hz", "fast", "expected a number"),
    ("contact_torque", "tolerance_nm", 0, "must be > 0"),
    ("contact_torque", "tolerance_nm", 5.0, "must be <= 1"),
    ("swing", "place_force_n", -1.0, "must be >= 0"),
    ("swing", "place_force_n", 50.0, "must be <= 10"),
])
def test_bad_values_name_the_field(section, key, value, match):
    d = copy.deepcopy(BUNDLED)
    d[section][key] = value
    with pytest.raises(ConfigError, match=rf"x.yaml: {section}\.{key}: .*{match}"):
        executor_config_from_dict(d, source="x.yaml")


def test_misspelt_field_is_refused():
    d = copy.deepcopy(BUNDLED)
    d["torque"]["abort_margn"] = 1.0
    with pytest.raises(ConfigError, match=r"torque\.abort_margn: unknown field\(s\) \[.abort_margn.\]"):
        executor_config_from_dict(d, source="x.yaml")


def test_wrong_schema(tmp_path):
    p = tmp_path / "e.yaml"
    d = copy.deepcopy(BUNDLED)
    d["schema"] = "silvia-robot/1"
    p.write_text(yaml.safe_dump(d))
    with pytest.raises(ConfigError, match="this is a 'silvia-robot' file, expected 'silvia-executor'"):
        load_executor_config(p)


def test_wire_budget_matches_the_protocol_byte_counts():
    # domain notes: 36 servos, goal sync write 194 bytes; a 21-byte sync read is 50 + 1152 bytes,
    # 13.96 ms per cycle at 1 Mbps
    b = wire_budget(36, 1_000_000, 0, telemetry_bytes=21, budget_fraction=1.0)
    assert b.sync_write_bytes == 194 and b.sync_read_bytes == 50 + 1152
    assert b.telemetry_tick_s == pytest.approx(13.96e-3)
    # Return Delay Time adds per reply: the default 500 us costs 18 ms for 36 servos
    b500 = wire_budget(36, 1_000_000, 500, telemetry_bytes=21, budget_fraction=1.0)
    assert b500.telemetry_tick_s - b.telemetry_tick_s == pytest.approx(18e-3)


def test_rate_check_says_the_limit_and_the_fix():
    b = wire_budget(36, 1_000_000, 0, telemetry_bytes=14, budget_fraction=0.8)
    check_rate(60, b)
    with pytest.raises(ConfigError) as e:
        check_rate(100, b)
    assert f"{b.max_rate_hz:.1f} Hz" in str(e.value) and "servos.baud_rate" in str(e.value)
    assert wire_budget(36, 3_000_000, 0, telemetry_bytes=14, budget_fraction=0.8).max_rate_hz > 200
