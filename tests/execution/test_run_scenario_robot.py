"""``silvia run SCENARIO`` runs on the robot the scenario names; a ``--robot`` (or a daemon's robot)
that is another description is refused (exit 2) before anything is planned or sent. A plan file
keeps its own check (test_run_cli.py: the robot in use is what matters)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from silvia.cli import main
from silvia.scenario import load_scenario
from tests.execution.test_run_cli import _nothing_sent, recording  # noqa: F401  (fixture)

REPO = Path(__file__).resolve().parents[2]
BUNDLED = sorted(p.stem for p in (REPO / "silvia" / "scenarios").glob("*.yaml"))
OTHER_ROBOT = {"silvia": "silvia-bar-toes", "silvia-bar-toes": "silvia"}


@pytest.fixture
def no_planning(monkeypatch):
    import silvia.commands.run_cmd as run_cmd

    def refuse(*a, **kw):
        raise AssertionError("the scenario was planned")

    monkeypatch.setattr(run_cmd, "_plan_scenario", refuse)


@pytest.mark.parametrize("name", ["parallel-wall-bar-toes", "ground-walk-bar-toes"])
def test_the_bar_toe_scenario_runs_on_its_own_robot(name, tmp_path, capsys):
    """Before: exit 2, "made for another robot description" (planned for silvia-bar-toes, run on silvia).
    ground-walk-bar-toes then also needed the trajectory's bar check to use executor.yaml's
    contact_torque.tolerance_nm, as the gate does: its transfers ask a bar for 1 mN·m about its own
    axis (interpolated between two rounds that verify), which the 1e-3 N·m default refused."""
    rc = main(["run", name, "--emulate", "--lockstep", "--yes"])
    out = capsys.readouterr().out
    assert rc == 0, out[-2000:]
    assert "robot silvia-bar-toes" in out and "transition completed" in out


@pytest.mark.parametrize("name", BUNDLED)
def test_every_bundled_scenario_is_refused_on_another_robot(name, recording, no_planning, capsys):  # noqa: F811
    mine = load_scenario(name).robot.name
    other = OTHER_ROBOT[mine]
    rc = main(["run", name, "--emulate", "--lockstep", "--yes", "--robot", other])
    err = capsys.readouterr().err
    assert rc == 2
    assert f"is for robot {mine}" in err and f"--robot {other} is robot {other}" in err
    assert "leave out --robot" in err
    _nothing_sent(recording)


def test_a_scenario_file_with_a_robot_path_accepts_a_copy_of_that_robot(tmp_path, recording, monkeypatch,  # noqa: F811
                                                                        capsys):
    """The same description in another file is the same robot (canonical data, as the gate compares)."""
    from silvia.commands.run_cmd import prepare

    copy = tmp_path / "my-bar-toes.yaml"
    shutil.copy(REPO / "silvia" / "robots" / "silvia-bar-toes.yaml", copy)
    seen = []
    import silvia.commands.run_cmd as run_cmd

    def stop_after_robot(scenario, target, rounds=None):
        seen.append(scenario.robot.name)
        raise RuntimeError("stop here")

    monkeypatch.setattr(run_cmd, "_plan_scenario", stop_after_robot)
    with pytest.raises(RuntimeError, match="stop here"):
        prepare("parallel-wall-bar-toes", robot=str(copy))
    assert seen == ["silvia-bar-toes"]


def test_the_daemon_does_not_plan_a_scenario_for_another_robot(tmp_path):
    from silvia.daemon.plan_worker import solve_and_check

    out = tmp_path / "p.plan.yaml"
    report, blob = solve_and_check(["parallel-wall-bar-toes"], out, robot="silvia")
    assert blob is None and not report["ok"] and report["refused"] and not out.exists()
    assert "is for robot silvia-bar-toes" in report["reason"] and "this daemon drives (--robot silvia)" in report["reason"]
