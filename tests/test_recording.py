"""Recordings: ``silvia show`` of a plan and the run recorder, read back with rerun's own loader."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from silvia.recording import read_recording as read_rrd
from silvia.recording import recording_rows as rows
from silvia.cli import main
from silvia.plan import load_plan
from tests.shared_solves import plan_file as shared_plan_file
from silvia.recording import RecordingError, RunEvent, RunRecorder, RunTick, friction_use, record_plan, support_polygon

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(autouse=True)
def rerun_home(tmp_path, monkeypatch):
    """rerun writes analytics state under XDG dirs: keep it in the test's temp dir."""
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "xdg-config"))
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg-data"))


@pytest.fixture(scope="module")
def plan_file(tmp_path_factory):
    return shared_plan_file(tmp_path_factory.mktemp("plan"), "parallel-wall", "--starts", "3")


def test_show_writes_every_round_and_the_fig4_view(plan_file, tmp_path):
    plan = load_plan(plan_file)
    out = tmp_path / "pw.rrd"
    assert main(["show", str(plan_file), "-o", str(out)]) == 0
    rrd = read_rrd(out)
    n = len(plan.rounds)
    for s in ("ground", "left_wall", "right_wall"):
        assert f"world/surfaces/{s}" in rrd
    surfaces = {s.name: s for s in plan.surfaces}
    for leg in plan.robot.leg_names:
        fn = rows(rrd, f"fig4/{leg}/normal_force_N", "round", "Scalars:scalars")
        assert [t for t, _ in fn] == list(range(n))
        for (j, v), r in zip(fn, plan.rounds):
            lr = r.legs[leg]
            expect = float(np.dot(lr.f, surfaces[lr.surface].normal)) if lr.surface else 0.0
            assert v[0] == pytest.approx(expect, abs=1e-6)
        height = rows(rrd, f"fig4/{leg}/toe_height_m", "round", "Scalars:scalars")
        assert [v[0] for _, v in height] == pytest.approx([r.legs[leg].p[2] for r in plan.rounds], abs=1e-9)
        stance = rows(rrd, f"fig4/{leg}/stance", "round", "Scalars:scalars")
        assert [v[0] > 0 for _, v in stance] == [r.legs[leg].state == "stance" for r in plan.rounds]


def test_show_draws_legs_from_the_joint_angles_to_the_planned_toes(plan_file, tmp_path):
    """The legs come from FK of the plan's q; their last points must be the plan's toe positions."""
    plan = load_plan(plan_file)
    out = record_plan(plan, tmp_path / "pw.rrd")
    rrd = read_rrd(out)
    legs = rows(rrd, "world/robot/legs", "round", "LineStrips3D:strips")
    assert [t for t, _ in legs] == list(range(len(plan.rounds)))
    for (_, strips), r in zip(legs, plan.rounds):
        assert len(strips) == 6
        for strip, leg in zip(strips, plan.robot.leg_names):
            assert len(strip) == 5  # mount, 3 joints, toe
            np.testing.assert_allclose(strip[-1], r.legs[leg].p, atol=2e-4)  # float32 in the file
    forces = rows(rrd, "world/robot/forces", "round", "Arrows3D:vectors")
    for (_, vecs), r in zip(forces, plan.rounds):
        assert len(vecs) == sum(lr.state == "stance" for lr in r.legs.values())
    assert len(rows(rrd, "world/support/polygon", "round", "LineStrips3D:strips")) >= 1


def test_show_refuses_bad_output_and_writes_nothing(plan_file, tmp_path, capsys):
    assert main(["show", str(plan_file), "-o", str(tmp_path / "x.txt")]) == 2
    assert "must end in .rrd" in capsys.readouterr().err
    assert main(["show", str(plan_file), "-o", str(tmp_path / "nope" / "x.rrd")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_friction_use_and_support_polygon():
    from silvia.scenario import Surface

    ground = Surface("g", (0, 0, 0), (0, 0, 1), 0.5)
    assert friction_use(np.array([1.0, 0.0, 4.0]), ground) == pytest.approx(0.5)
    assert friction_use(np.array([0.0, 0.0, 4.0]), ground) == 0.0
    hull = support_polygon(np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5]]))
    assert len(hull) == 4


def _ticks(n, dt=0.01):
    for k in range(n):
        q = np.full(18, 0.01 * k)
        yield RunTick(t=k * dt, tick=k, goal_rad=q, measured_rad=q - 0.001, torque_nm=np.ones(18),
                      temperature_c=np.full(18, 30.0), vjm_offset_rad=np.full(18, 0.002), period_s=dt,
                      late_s=0.0001, planned_forces={"LF": np.array([0, 0, 16.0])},
                      simulated_forces={"LF": np.array([0, 0, 15.0])})


def test_run_recorder_holds_every_tick_and_event(plan_file, tmp_path):
    plan = load_plan(plan_file)
    out = tmp_path / "run.rrd"
    with RunRecorder(out, plan.robot, plan=plan, posture_interval_s=0.0) as rec:
        rec.begin_round(1, plan.rounds[0].com, plan.rounds[0].rpy)
        for s in _ticks(40):
            assert rec.tick(s)
        rec.event(RunEvent(0.2, "monitor", "tracking error 0.05 rad on LF_knee", "WARN"))
        rec.event(RunEvent(0.3, "abort", "aborted by operator; holding", "ERROR"))
    assert rec.dropped == 0
    rrd = read_rrd(out)
    q_cmd = rows(rrd, "run/q_cmd", "tick", "Scalars:scalars")
    assert [t for t, _ in q_cmd] == list(range(40)) and len(q_cmd[5][1]) == 18
    assert q_cmd[5][1][0] == pytest.approx(0.05)
    for e in ("run/q_meas", "run/torque_Nm", "run/temperature_C", "run/vjm_offset", "run/tick/period_s",
              "run/force_N/LF/planned", "run/force_N/LF/simulated", "world/robot/legs", "world/robot/sim_forces"):
        assert len(rows(rrd, e, "tick", next(k for k in rrd[e][0] if ":" in k))) == 40, e
    texts = [v[0] for _, v in rows(rrd, "run/events", "run_time", "TextLog:text")]
    assert texts == ["[monitor] tracking error 0.05 rad on LF_knee", "[abort] aborted by operator; holding"]


def test_run_recorder_never_blocks_a_full_queue_drops_and_counts(plan_file, tmp_path):
    plan = load_plan(plan_file)
    rec = RunRecorder(tmp_path / "run.rrd", plan.robot, queue_size=5)  # writer not started: nothing drains
    results = [rec.tick(s) for s in _ticks(20)]
    assert results == [True] * 5 + [False] * 15 and rec.dropped == 15
    rec.close()


_KILLED_WRITER = r"""
import sys, time, numpy as np
from silvia.robot import load_robot
from silvia.recording import RunRecorder, RunTick
rec = RunRecorder(sys.argv[1], load_robot(), flush_interval_s=0.1).start()
k = 0
while True:
    rec.tick(RunTick(t=k * 0.01, tick=k, goal_rad=np.zeros(18), period_s=0.01))
    if k == 50:
        time.sleep(0.5)   # two flush intervals: ticks 0..50 are on disk
        print("flushed", flush=True)
    k += 1
    time.sleep(0.002)
"""


def test_recording_survives_sigkill_up_to_the_last_flush(tmp_path):
    out = tmp_path / "killed.rrd"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-c", _KILLED_WRITER, str(out)], stdout=subprocess.PIPE, env=env,
                            text=True)
    try:
        assert proc.stdout.readline().strip() == "flushed"
        time.sleep(0.3)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(30)
    ticks = [t for t, _ in rows(read_rrd(out), "run/q_cmd", "tick", "Scalars:scalars")]
    assert ticks[:51] == list(range(51))
    assert ticks == sorted(ticks)


def test_run_recorder_refuses_bad_path(tmp_path):
    from silvia.robot import load_robot

    with pytest.raises(RecordingError, match=r"\.rrd"):
        RunRecorder(tmp_path / "x.bin", load_robot())


def test_recorder_tap_records_what_the_loop_sent_and_read(plan_file, tmp_path):
    """The tap sits between an executor-shaped loop and a JointBus-shaped object; the recording
    holds the goals that were sent, the telemetry that was read and the trajectory's expectation."""
    from types import SimpleNamespace

    from silvia.recording import RecorderTap

    plan = load_plan(plan_file)
    names = [j.name for leg in plan.robot.legs for j in leg.joints]

    class Bus:
        def __init__(self):
            self.sent = []

        def command(self, goals):
            self.sent.append(dict(goals))

        def read_telemetry(self):
            last = self.sent[-1]
            return SimpleNamespace(joints={n: SimpleNamespace(position_rad=last[n] - 0.01, torque_nm=1.5,
                                                             temperature_c=31.0) for n in names})

    class Traj:
        duration_s = 1.0
        phases = ()

        def sample(self, t):
            q = np.full(18, t)
            return SimpleNamespace(goal_rad=q + 0.02, expected_rad=q, phase="move", expected_forces={"LF": [0, 0, 10.0]})

        def reverse(self, until_t):
            return self

    out = tmp_path / "tap.rrd"
    with RunRecorder(out, plan.robot, posture_interval_s=0.0) as rec:
        body = SimpleNamespace(forces={"LF": np.array([0, 0, 9.0])}, com=np.array([0, 0, 0.25]), rpy=np.zeros(3))
        tap = RecorderTap(rec, 100.0, body_state=lambda: body, forces_every=1)
        bus, traj = tap.bus(Bus()), tap.trajectory(Traj())
        for k in range(10):
            t = 5.0 + k * 0.01
            tap.on_tick(k, t)
            s = traj.sample(k * 0.01)
            bus.command(dict(zip(names, s.goal_rad.tolist())))
            bus.read_telemetry()
        tap.flush()
    rrd = read_rrd(out)
    cmd = rows(rrd, "run/q_cmd", "tick", "Scalars:scalars")
    assert [t for t, _ in cmd] == list(range(10))
    assert cmd[3][1][0] == pytest.approx(0.03 + 0.02)
    meas = rows(rrd, "run/q_meas", "tick", "Scalars:scalars")
    assert meas[3][1][0] == pytest.approx(0.04)
    vjm = rows(rrd, "run/vjm_offset", "tick", "Scalars:scalars")
    assert vjm[3][1][5] == pytest.approx(0.02)
    assert rows(rrd, "run/force_N/LF/simulated", "tick", "Scalars:scalars")[0][1] == pytest.approx([0, 0, 9.0])
    periods = [v[0] for _, v in rows(rrd, "run/tick/period_s", "tick", "Scalars:scalars")]
    assert len(periods) == 9 and periods == pytest.approx([0.01] * 9)


@pytest.fixture(scope="module")
def tripod_file(tmp_path_factory):
    return shared_plan_file(tmp_path_factory.mktemp("tripod"), "parallel-wall", "--sequence", "LF LR RM / LM RF RR",
                            "--workers", "1")


def test_silvia_run_record_on_the_emulated_robot(tripod_file, tmp_path):
    """``silvia run --record`` (lockstep: deterministic): every tick, the simulated forces beside the
    planned ones, the 3D posture and the executor's events are in the file."""
    out = tmp_path / "run.rrd"
    log = tmp_path / "run.jsonl"
    import yaml

    from silvia.execution.config import bundled_executor_config_path

    cfg = yaml.safe_load(bundled_executor_config_path().read_text())
    cfg["torque"]["abort_margin"] = 1.25  # the plan spends the whole torque budget; this test is about the file
    cfg_path = tmp_path / "executor.yaml"
    cfg_path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    rc = main(["run", str(tripod_file), "--emulate", "--lockstep", "--yes", "--record", str(out), "--log", str(log),
               "--config", str(cfg_path)])
    assert rc == 0
    import json

    ends = [e for e in map(json.loads, log.read_text().splitlines()) if e["event"] == "round_end"]
    rrd = read_rrd(out)
    ticks = [t for t, _ in rows(rrd, "run/q_cmd", "tick", "Scalars:scalars")]
    assert len(ticks) == sum(e["stats"]["ticks"] for e in ends) and ticks == list(range(len(ticks)))
    sim = rows(rrd, "run/force_N/LF/simulated", "tick", "Scalars:scalars")
    planned = rows(rrd, "run/force_N/LF/planned", "tick", "Scalars:scalars")
    assert sim and planned and np.linalg.norm(planned[-1][1]) > 20.0  # LF ends loaded on the wall
    # at the end of the transition the simulated force of a loaded wall leg is near the planned one
    assert np.linalg.norm(np.array(sim[-1][1]) - np.array(planned[-1][1])) < 0.15 * np.linalg.norm(planned[-1][1]) + 1.0
    texts = [v[0] for _, v in rows(rrd, "run/events", "run_time", "TextLog:text")]
    assert "[round_end] round 2: completed" in texts and any(t.startswith("[phase] round 1") for t in texts)
    legs = rows(rrd, "world/robot/legs", "tick", "LineStrips3D:strips")
    assert len(legs) > 10


def test_silvia_run_refuses_a_bad_record_path_before_anything_moves(tripod_file, tmp_path, capsys):
    rc = main(["run", str(tripod_file), "--emulate", "--lockstep", "--yes", "--record", str(tmp_path / "x.txt")])
    assert rc == 2 and "--record" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []
