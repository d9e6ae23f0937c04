"""silvia-daemon/1 settings: the loop and worker settings are read, and a wrong one is named."""

from __future__ import annotations

import pytest

from silvia.daemon.config import bundled_daemon_config_path, load_daemon_settings
from silvia.errors import ConfigError


def test_bundled_settings_set_the_loop_and_the_worker():
    s = load_daemon_settings()
    assert 0 < s.gil_switch_interval_s < 0.005 and s.gc_freeze is True
    assert s.plan_scheduler in ("other", "batch", "idle") and s.plan_niceness > 0


@pytest.mark.parametrize("old,new,field", [("scheduler: batch", "scheduler: fastest", "scheduler"),
                                           ("gil_switch_interval_s: 0.0005", "gil_switch_interval_s: 0", "gil_switch"),
                                           ("gc_freeze: true", "gc_freeze: maybe", "gc_freeze")])
def test_a_wrong_setting_is_refused_naming_the_field(tmp_path, old, new, field):
    text = bundled_daemon_config_path().read_text()
    assert old in text
    p = tmp_path / "daemon.yaml"
    p.write_text(text.replace(old, new))
    with pytest.raises(ConfigError) as e:
        load_daemon_settings(p)
    assert field in str(e.value) and str(p) in str(e.value)


def test_a_record_dir_that_cannot_be_written_is_refused_before_bring_up(monkeypatch, capsys):
    """--record-dir must take new files (not only exist): exit 2 naming the flag, and the daemon
    (socket, bus, emulator) is never started."""
    import silvia.daemon.service as service
    from silvia.cli import main

    def no_daemon(*a, **k):
        raise AssertionError("the daemon was started")

    monkeypatch.setattr(service, "run_daemon", no_daemon)
    assert main(["daemon", "--emulate", "--record-dir", "/proc"]) == 2
    err = capsys.readouterr().err
    assert "--record-dir" in err and "cannot write into folder /proc" in err
