"""Fixtures of the execution tests.

* one fresh parallel-wall plan (tripod sequence ``LF LR RM / LM RF RR``, about 1 s; the 3-3 plan
  ``silvia plan --min-support 3`` finds) and the robot, servo map and nominal stiffness it is
  executed with;
* ``bare_rig``: the executor on the bare emulator in lockstep (no robot body), with
  ``LinearTrajectory``, a test helper only (straight joint-space ramp, expected = goal), to test
  the loop, the monitors and the stop path;
* ``run_stack``: the whole stack (plan -> trajectories -> executor -> emulated servos -> robot
  body) in lockstep, as ``silvia run --emulate --lockstep`` wires it.
* ``plan_scenario`` (a bundled scenario planned by ``silvia plan``) and the checks the end-to-end
  runs share: no fall and every round completed, toes where the last round put them, the planned
  loads reached.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from drivers.servo_map import load_servo_map
from silvia.plan import load_plan
from silvia.robot import bundled_robot_path, load_robot
from tests.shared_solves import plan_file

ROBOT_YAML = Path(__file__).resolve().parents[2] / "silvia" / "robots" / "silvia.yaml"
WALL_SEQUENCE = "LF LR RM / LM RF RR"     # the parallel wall's 3-3 plan (what --min-support 3 finds)


@pytest.fixture(scope="session")
def wall_plan_file(tmp_path_factory) -> Path:
    return plan_file(tmp_path_factory.mktemp("plans"), "parallel-wall", "--sequence", WALL_SEQUENCE, "--workers", "1")


@pytest.fixture()
def wall_plan(wall_plan_file):
    """A fresh copy per test (tests mutate it to make it wrong); the file is verified by `silvia plan`."""
    return load_plan(wall_plan_file)


@pytest.fixture(scope="session")
def robot():
    return load_robot("silvia")


@pytest.fixture(scope="session")
def servo_map():
    return load_servo_map(bundled_robot_path("silvia"))


@pytest.fixture(scope="session")
def stiffness(servo_map):
    from silvia.execution import joint_stiffness

    return joint_stiffness(servo_map)


@pytest.fixture(scope="session")
def run_options():
    """The trajectory options ``silvia run`` builds with (executor.yaml's press; swing settings as the gate's)."""
    from silvia.execution.config import load_executor_config
    from silvia.execution.path import TrajectoryOptions

    return TrajectoryOptions(place_force_n=load_executor_config().swing.place_force_n)


@pytest.fixture(scope="session")
def wall_trajectories(wall_plan_file, stiffness, robot, servo_map, run_options):
    """The tripod plan's round trajectories, with the press of executor.yaml (as silvia run builds them)."""
    from silvia.execution import build_round_trajectories

    return build_round_trajectories(load_plan(wall_plan_file), stiffness, robot, servo_map, run_options)


ROBOT_YAML = Path(__file__).resolve().parents[2] / "silvia" / "robots" / "silvia.yaml"


@dataclass(frozen=True)
class LinPhase:
    name: str
    t_start: float
    t_end: float
    why_safe: str = "test ramp"


@dataclass(frozen=True)
class LinSample:
    goal_rad: np.ndarray
    expected_rad: np.ndarray
    expected_forces: dict
    phase: str
    phase_progress: float
    progress: float


class LinearTrajectory:
    """q0 -> q1 in duration_s (test helper, not a motion planner)."""

    def __init__(self, q0, q1, duration_s: float) -> None:
        self.q0, self.q1 = np.asarray(q0, float), np.asarray(q1, float)
        self.duration_s = float(duration_s)
        self.phases = (LinPhase("ramp", 0.0, self.duration_s),)

    def sample(self, t: float) -> LinSample:
        s = min(max(t / self.duration_s, 0.0), 1.0)
        q = self.q0 + s * (self.q1 - self.q0)
        return LinSample(q, q.copy(), {}, "ramp", s, s)

    def reverse(self, until_t: float) -> "LinearTrajectory":
        return LinearTrajectory(self.sample(until_t).goal_rad, self.q0, max(until_t, 1e-3))


@pytest.fixture
def config():
    from silvia.execution.config import load_executor_config

    return load_executor_config()


@pytest.fixture
def bare_rig(tmp_path, servo_map, config):
    """(emulator, joint bus, lockstep clock, event log path, make_executor) on the bare emulator."""
    from drivers.dynamixel.sdk_bus import DynamixelSdkBus
    from drivers.emulator import emulator_for_robot
    from drivers.joints import JointBus
    from silvia.execution.clock import LockstepClock
    from silvia.execution.eventlog import EventLog
    from silvia.execution.executor import Executor

    emu = emulator_for_robot(ROBOT_YAML, realtime=False)
    emu.start()
    clock = LockstepClock(emu.advance)
    bus = DynamixelSdkBus(emu.port, servo_map.bus.baud_rate, num_retry=1)
    bus.open()
    jb = JointBus(bus, servo_map, clock=clock.now)
    jb.bring_up()
    jb.enable_torque()
    log_path = tmp_path / "run.jsonl"
    logs = []

    def make_executor(**kw):
        log = EventLog(log_path)
        logs.append(log)
        kw.setdefault("torque_limit_nm", 15.0)
        return Executor(jb, kw.pop("config", config), clock, log=log, **kw)

    yield emu, jb, clock, log_path, make_executor
    for log in logs:
        log.close()
    bus.close()
    emu.stop()


# -- the full stack: plan -> trajectories -> executor -> emulated servos -> robot body ------------

@dataclass
class StackRun:
    result: object          # run_cmd.TransitionResult
    executor: object
    session: object
    states: dict            # label -> BodyState at the end of that motion (or abort)
    events: list            # the event log, in memory


def plan_scenario(tmp_dir: Path, scenario: str, *options: str):
    """``silvia plan SCENARIO OPTIONS -o TMP_DIR/SCENARIO.yaml --quiet`` (exit 0), loaded (solved once
    per session for the same scenario and options: tests/shared_solves.py)."""
    return load_plan(plan_file(tmp_dir, scenario, *options))


def assert_completed_without_a_fall(run, rounds: int) -> None:
    """No body state of the run fell, and every round 1..rounds completed."""
    for label, st in run.states.items():
        assert st.fall is None, f"the robot fell during {label}: {st.fall}"
    assert run.result.completed and [r.index for r in run.result.rounds] == list(range(1, rounds + 1))


def assert_toes_where_the_last_round_put_them(plan, state, tol_m: float = 0.005) -> None:
    for leg, lr in plan.rounds[-1].legs.items():
        assert np.linalg.norm(np.asarray(state.toes[leg]) - lr.p) < tol_m, leg


def assert_planned_loads_reached(run, rel_tol: float, min_force_n: float = 1.0) -> None:
    """Every leg planned to carry more than ``min_force_n`` reaches its commanded force within ``rel_tol`` of it
    (the planned one, with its share of the press of the toes the round put down, silvia.execution.press)."""
    for rep in run.result.rounds:
        for leg, fp in rep.commanded_forces.items():
            fp = np.asarray(fp)
            if np.linalg.norm(rep.planned_forces[leg]) <= min_force_n:
                continue
            if np.linalg.norm(fp) > min_force_n:
                assert np.linalg.norm(np.asarray(rep.reached_forces[leg]) - fp) < rel_tol * np.linalg.norm(fp), leg


def run_stack(plan, *, tmp_path, vjm=True, overrides=None, faults=None, on_tick=None, operator=None,
              rate_hz=None, telemetry_every=None, safety=None, hold_after_s=1.0, log_name="run.jsonl",
              session_hook=None, payload_kg=0.0, executor_out=None, robot="silvia"):
    """Run the transition on the emulated robot in lockstep; returns a StackRun (session closed)."""
    from silvia.commands.run_cmd import ScriptedOperator, execute_transition, open_emulated_session, prepare
    from silvia.execution.eventlog import EventLog, read_event_log
    from silvia.execution.executor import Executor

    prep = prepare(plan, vjm=vjm, rate_hz=rate_hz, telemetry_every=telemetry_every, robot=robot)
    session = open_emulated_session(plan, prep.servo_map, lockstep=True, faults=faults, payload_kg=payload_kg,
                                    emulator_kwargs={"overrides": overrides} if overrides else None)
    log_path = tmp_path / log_name
    log = EventLog(log_path)
    states = {}
    try:
        if session_hook is not None:
            session_hook(session)
        ex = Executor(session.joint_bus, prep.config, session.clock, torque_limit_nm=plan.parameters.tau_max /
                      plan.parameters.s_tau, log=log, safety=safety, rate_hz=prep.rate_hz,
                      telemetry_every=prep.telemetry_every, on_tick=(lambda k, t: on_tick(session, k, t)) if on_tick else None,
                      on_motion_end=lambda out: states.__setitem__(out.label, session.body_state()))
        if executor_out is not None:
            executor_out.append(ex)
        result = execute_transition(prep, session, ex, operator or ScriptedOperator())
        if hold_after_s:
            ex.hold_for(hold_after_s / 2)
            states["held half"] = session.body_state()
            ex.hold_for(hold_after_s / 2)
            states["after hold"] = session.body_state()
    finally:
        log.close()
        session.close()
    return StackRun(result, ex, session, states, list(read_event_log(log_path)))
